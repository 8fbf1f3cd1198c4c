# live: the live server (a read-only Foxglove WebSocket server and the operator page) for
# the executive's non-rt threads. It stands alone (docs/architecture.md). Boost.Beast/Asio and
# nlohmann_json stay PRIVATE: the public header uses only the standard library.
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

# The operator page, built in as a byte array (live/cmake/embed_page.cmake).
set(rtms_live_page ${CMAKE_CURRENT_SOURCE_DIR}/page/index.html)
set(rtms_live_page_cpp ${CMAKE_CURRENT_BINARY_DIR}/embedded_page.cpp)
add_custom_command(OUTPUT ${rtms_live_page_cpp}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${rtms_live_page} -DOUTPUT=${rtms_live_page_cpp}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_page.cmake
  DEPENDS ${rtms_live_page} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_page.cmake
  COMMENT "Embedding the operator page (live/page/index.html)"
  VERBATIM)

add_library(rtms_live
  src/admission.cpp
  src/protocol.cpp
  src/server.cpp
  ${rtms_live_page_cpp})
add_library(rtms::live ALIAS rtms_live)
target_include_directories(rtms_live PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(rtms_live PRIVATE Boost::headers nlohmann_json::nlohmann_json
  Threads::Threads)
target_compile_features(rtms_live PUBLIC cxx_std_20)
rtms_set_warnings(rtms_live)
# Asio 1.74 marks handler completion with std::atomic_thread_fence, which GCC 12 warns
# TSan does not model (-Wtsan). The io thread's hand-offs go through Asio's scheduler
# mutex, which TSan does see, so the warning is noise here; PUBLIC because the tests and
# benchmarks that link this library drive Asio too.
if(RTMS_SANITIZE STREQUAL "thread")
  target_compile_options(rtms_live PUBLIC -Wno-tsan)
endif()
# Under ASan GCC 12 sees Beast's boost::optional<std::size_t> content length (returned as
# boost::none) as maybe uninitialized, inside Boost's own headers: a known false positive
# of that pairing. It is silenced only where Beast is compiled, and only then.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND RTMS_SANITIZE MATCHES "address")
  target_compile_options(rtms_live PRIVATE -Wno-maybe-uninitialized)
endif()
