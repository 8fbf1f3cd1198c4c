rtms_add_test(drivers_tests
  SOURCES sim_arm_test.cpp
    can_frame_test.cpp
    bit_timing_test.cpp
    bus_budget_test.cpp
    inproc_bus_test.cpp
    candump_test.cpp
    socketcan_test.cpp
    canopen_test.cpp
    canopen_startup_test.cpp
    sdo_test.cpp
    can_replay_test.cpp
    cia402_servo_test.cpp
    cia406_encoder_test.cpp
    can_registry_test.cpp
    can_golden_test.cpp
    virtual_rig_test.cpp
  LIBS rtms::registry rtms::rt rtms_kdl_reference)
target_compile_definitions(drivers_tests PRIVATE RTMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The openhaptics driver compiled against the fake HD library, whose servo thread runs
# the driver's callback at 1 kHz beside the test's rtms thread: "threaded" (TSan).
add_library(rtms_openhaptics_fake STATIC
  ${PROJECT_SOURCE_DIR}/drivers/src/touch/openhaptics.cpp
  ${PROJECT_SOURCE_DIR}/tests/fake_openhaptics/fake_hd.cpp)
target_include_directories(rtms_openhaptics_fake
  PUBLIC ${PROJECT_SOURCE_DIR}/tests/fake_openhaptics)
target_include_directories(rtms_openhaptics_fake SYSTEM
  PUBLIC ${PROJECT_SOURCE_DIR}/tests/fake_openhaptics/include)
find_package(Threads REQUIRED)
target_link_libraries(rtms_openhaptics_fake PUBLIC rtms::drivers rtms::rt Threads::Threads)
rtms_set_warnings(rtms_openhaptics_fake)

rtms_add_test(touch_drivers_tests
  SOURCES touch_drivers_test.cpp
  LIBS rtms::registry rtms::rt rtms_openhaptics_fake
  LABELS threaded)
