add_executable(rtms-bench
  kinematics_bench.cpp
  control_bench.cpp
  ring_bench.cpp)
target_link_libraries(rtms-bench PRIVATE rtms::kinematics rtms::control rtms_kdl_reference
  benchmark::benchmark_main)
rtms_set_warnings(rtms-bench)
# boost::lockfree::spsc_queue is the named peer of rtms's ring (benchmark only).
find_package(Boost 1.74 REQUIRED)
target_link_libraries(rtms-bench PRIVATE rtms::rt Boost::headers)

add_executable(rtms-leak leak.cpp)
target_link_libraries(rtms-leak PRIVATE rtms::control CLI11::CLI11)
rtms_set_warnings(rtms-leak)

# rtms-jitter: the real cyclic loop measured like cyclictest (see bench/compare-cyclictest).
add_executable(rtms-jitter jitter/rtms_jitter.cpp jitter/workload.cpp)
target_include_directories(rtms-jitter PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/jitter)
target_link_libraries(rtms-jitter PRIVATE rtms::rt rtms::control CLI11::CLI11)
rtms_set_warnings(rtms-jitter)

# net: the codec per packet in rtms-bench, and rtms-netbench for round trips on loopback.
target_sources(rtms-bench PRIVATE net_bench.cpp)
target_link_libraries(rtms-bench PRIVATE rtms::net PkgConfig::rtms_sodium)
add_executable(rtms-netbench netbench.cpp)
target_link_libraries(rtms-netbench PRIVATE rtms::net CLI11::CLI11)
rtms_set_warnings(rtms-netbench)

# live: publish() with no subscriber and with one reading client on 127.0.0.1.
target_sources(rtms-bench PRIVATE live_bench.cpp)
target_link_libraries(rtms-bench PRIVATE rtms::live)

# rtms-phase-control: bench/phase-lock's control, an exactly phase-locked pair of threads
# with nothing of rtms between them.
add_executable(rtms-phase-control phase_control.cpp)
target_link_libraries(rtms-phase-control PRIVATE CLI11::CLI11 Threads::Threads)
rtms_set_warnings(rtms-phase-control)
