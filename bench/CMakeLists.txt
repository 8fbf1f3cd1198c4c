add_executable(rtms-bench
  kinematics_bench.cpp
  control_bench.cpp)
target_link_libraries(rtms-bench PRIVATE rtms::kinematics rtms::control rtms_kdl_reference
  benchmark::benchmark_main)
rtms_set_warnings(rtms-bench)
