# tools: the programs' mains (each a thin door into its library) and the scripts.
add_executable(rtms-kin kin/rtms_kin.cpp)
target_link_libraries(rtms-kin PRIVATE rtms::kinematics CLI11::CLI11)
rtms_set_warnings(rtms-kin)

# rtms-keygen: the link's key file (net's create_key_file()).
add_executable(rtms-keygen keygen/rtms_keygen.cpp)
target_link_libraries(rtms-keygen PRIVATE rtms::net CLI11::CLI11)
rtms_set_warnings(rtms-keygen)

# The executive's programs (executive/).
foreach(program slave master replay)
  add_executable(rtms-${program} ${program}/rtms_${program}.cpp)
  target_link_libraries(rtms-${program} PRIVATE rtms::executive CLI11::CLI11)
  rtms_set_warnings(rtms-${program})
endforeach()

# rtms-check: the real-time PC's readiness checklist (check/).
add_executable(rtms-check check/rtms_check.cpp)
target_link_libraries(rtms-check PRIVATE rtms::check CLI11::CLI11)
rtms_set_warnings(rtms-check)
