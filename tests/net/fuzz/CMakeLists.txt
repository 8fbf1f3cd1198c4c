# libFuzzer targets for the two decoders: a small project of its own, because they need
# clang (-fsanitize=fuzzer) while the main build uses g++. bench/fuzz-net configures it:
#
#   cmake -S tests/net/fuzz -B build-net-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++-14
#
# It builds rt and net from the same sources with ASan + UBSan and fuzzer coverage.
cmake_minimum_required(VERSION 3.25)
project(rtms_net_fuzz LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): configure with "
                      "-DCMAKE_CXX_COMPILER=clang++-14, not ${CMAKE_CXX_COMPILER_ID}")
endif()

get_filename_component(RTMS_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../../.." ABSOLUTE)
option(RTMS_WERROR "Treat compiler warnings as errors" ON)
include(${RTMS_ROOT}/cmake/warnings.cmake)

# Every object gets fuzzer coverage and the sanitizers; only the targets link libFuzzer's
# main. RTMS_SANITIZED tells rt's allocation guard that the sanitizer owns malloc.
add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
                    -fno-omit-frame-pointer)
add_link_options(-fsanitize=address,undefined)
add_compile_definitions(RTMS_SANITIZED=1)

add_subdirectory(${RTMS_ROOT}/rt rt)
add_subdirectory(${RTMS_ROOT}/net net)

foreach(target fuzz_binary_decoder fuzz_text_decoder)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE rtms::net)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  rtms_set_warnings(${target})
endforeach()
