add_executable(rtms-kin kin/rtms_kin.cpp)
target_link_libraries(rtms-kin PRIVATE rtms::kinematics CLI11::CLI11)
rtms_set_warnings(rtms-kin)
