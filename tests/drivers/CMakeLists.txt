rtms_add_test(drivers_tests
  SOURCES sim_arm_test.cpp
  LIBS rtms::drivers rtms::rt rtms_kdl_reference)
target_compile_definitions(drivers_tests PRIVATE RTMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
