# registry: the compiled-in driver table — the one place where the real drivers
# (drivers/) and the simulators (sim/) meet. A config names a driver; the registry opens
# it, and for the CANopen drivers picks the transport (SocketCAN, a candump replay, or
# the virtual rig).
add_library(rtms_registry
  src/registry.cpp
  src/can_factories.cpp)
add_library(rtms::registry ALIAS rtms_registry)
target_include_directories(rtms_registry PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(rtms_registry PUBLIC rtms::drivers rtms::sim)
rtms_set_warnings(rtms_registry)
