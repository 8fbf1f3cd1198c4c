cmake_minimum_required(VERSION 3.25)
project(rtms VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(RTMS_WERROR "Treat compiler warnings as errors" OFF)
set(RTMS_SANITIZE "" CACHE STRING "Sanitizers to build with: '', 'address,undefined' or 'thread'")
option(RTMS_BUILD_TESTS "Build the GoogleTest suites" ON)
option(RTMS_BUILD_BENCH "Build the benchmarks" ON)

include(cmake/warnings.cmake)
include(cmake/sanitizers.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CLI11 REQUIRED)

# Dependency direction (docs/architecture.md): kinematics <- control; rt <- net, drivers;
# drivers <- sim (the simulators build on the real drivers' interfaces); drivers, sim <-
# registry (the only room that uses both); config uses the Config structs of all; mcap
# (the recording format) and live (the live server) stand alone; executive (the cycle of
# both programs) and check (the host checklist) use them; tools, bench and tests use
# everything.
foreach(module kinematics control rt net drivers sim registry config mcap live executive check)
  add_subdirectory(${module})
endforeach()

add_subdirectory(tools)

if(RTMS_BUILD_TESTS OR RTMS_BUILD_BENCH)
  add_subdirectory(tests/support)
endif()

if(RTMS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

if(RTMS_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

include(cmake/install.cmake)
