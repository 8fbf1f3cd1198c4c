# rtms_set_warnings(<target>): the project's warning set.
function(rtms_set_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow
    -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
    -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
  # GCC 12's -Wrestrict misfires inside std::string's own operator+ and replace at -O2
  # and above (GCC bug 105329, fixed in GCC 13), and its -Wnull-dereference inside
  # std::string and CLI11 in RelWithDebInfo builds; neither is about our code.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-restrict -Wno-null-dereference)
  endif()
  if(RTMS_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
