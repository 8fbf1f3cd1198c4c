find_package(yaml-cpp REQUIRED)
add_library(rtms_config
  src/schema.cpp
  src/yaml_io.cpp)
add_library(rtms::config ALIAS rtms_config)
target_include_directories(rtms_config PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(rtms_config PUBLIC rtms::control rtms::rt rtms::net rtms::drivers rtms::registry PRIVATE yaml-cpp)
rtms_set_warnings(rtms_config)
