add_executable(rtms-kin kin/rtms_kin.cpp)
target_link_libraries(rtms-kin PRIVATE rtms::kinematics CLI11::CLI11)
rtms_set_warnings(rtms-kin)

# rtms-keygen: the link's key file (net's create_key_file()).
add_executable(rtms-keygen keygen/rtms_keygen.cpp)
target_link_libraries(rtms-keygen PRIVATE rtms::net CLI11::CLI11)
rtms_set_warnings(rtms-keygen)

# The executive: the cycle that the programs, the replay tool and the tests share.
add_library(rtms_executive
  executive/src/executive_core.cpp
  executive/src/slave_executive.cpp
  executive/src/master_executive.cpp
  executive/src/telemetry_channel.cpp
  executive/src/mcap_track.cpp)
add_library(rtms::executive ALIAS rtms_executive)
target_include_directories(rtms_executive PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/executive/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/executive/src)
target_link_libraries(rtms_executive PUBLIC rtms::config rtms::control rtms::rt rtms::net rtms::drivers
  PRIVATE rtms::live rtms::mcap)
find_package(nlohmann_json 3.11 REQUIRED)
target_link_libraries(rtms_executive PUBLIC nlohmann_json::nlohmann_json)
rtms_set_warnings(rtms_executive)
target_sources(rtms_executive PRIVATE executive/src/program.cpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
target_link_libraries(rtms_executive PRIVATE PkgConfig::SYSTEMD)

foreach(program slave master replay)
  add_executable(rtms-${program} ${program}/rtms_${program}.cpp)
  target_link_libraries(rtms-${program} PRIVATE rtms::executive CLI11::CLI11)
  rtms_set_warnings(rtms-${program})
endforeach()

# rtms-check: the real-time PC's readiness checklist; the library holds the checks so the
# tests run them on fake /proc, /sys and /etc trees.
add_library(rtms_check check/src/host.cpp check/src/checks.cpp)
add_library(rtms::check ALIAS rtms_check)
target_include_directories(rtms_check PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/check/include)
target_link_libraries(rtms_check PUBLIC rtms::config rtms::rt)
rtms_set_warnings(rtms_check)
add_executable(rtms-check check/rtms_check.cpp)
target_link_libraries(rtms-check PRIVATE rtms::check CLI11::CLI11)
rtms_set_warnings(rtms-check)
