find_package(mujoco REQUIRED)
add_library(rtms_drivers
  src/params.cpp
  src/registry.cpp
  src/sim_arm.cpp)
add_library(rtms::drivers ALIAS rtms_drivers)
target_include_directories(rtms_drivers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_include_directories(rtms_drivers PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(rtms_drivers PUBLIC rtms::rt rtms::kinematics PRIVATE mujoco::mujoco)
rtms_set_warnings(rtms_drivers)
