add_executable(rtms-bench
  kinematics_bench.cpp
  control_bench.cpp)
target_link_libraries(rtms-bench PRIVATE rtms::kinematics rtms::control rtms_kdl_reference
  benchmark::benchmark_main)
rtms_set_warnings(rtms-bench)

add_executable(rtms-leak leak.cpp)
target_link_libraries(rtms-leak PRIVATE rtms::control CLI11::CLI11)
rtms_set_warnings(rtms-leak)
