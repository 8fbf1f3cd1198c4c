# drivers: what talks to real devices — the driver interfaces and their parameters, CAN
# (frames, bit timing, error frames, SocketCAN, candump logs and their replay), the
# CANopen master (NMT, SDO, PDO, the start-up, the CiA 402 servo and CiA 406 encoder
# drivers, the bus budget) and the Touch through OpenHaptics. No simulator lives here
# (sim/), and nothing here includes one; the registry (registry/) wires the two together.
add_library(rtms_drivers
  src/context.cpp
  src/driver_log.cpp
  src/params.cpp
  src/servo_stop.cpp
  src/can/frame.cpp
  src/can/bit_timing.cpp
  src/can/error_frame.cpp
  src/can/candump.cpp
  src/can/socketcan.cpp
  src/can/replay.cpp
  src/canopen/canopen.cpp
  src/canopen/sdo.cpp
  src/canopen/pdo.cpp
  src/canopen/device_setup.cpp
  src/canopen/bus.cpp
  src/canopen/startup.cpp
  src/canopen/cia402.cpp
  src/canopen/cia406.cpp
  src/canopen/commissioning.cpp
  src/canopen/bus_budget.cpp
  src/canopen/eds.cpp
  src/canopen/plan_check.cpp)
add_library(rtms::drivers ALIAS rtms_drivers)
target_include_directories(rtms_drivers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
find_package(PkgConfig REQUIRED)
# EDS files (CiA 306) are INI: inih (Debian's libinih-dev) parses them.
pkg_check_modules(rtms_inih REQUIRED IMPORTED_TARGET inih)
target_link_libraries(rtms_drivers PUBLIC rtms::rt rtms::kinematics PRIVATE PkgConfig::rtms_inih)
rtms_set_warnings(rtms_drivers)

# OpenHaptics is not packaged for Debian: the driver is built when its HD API is found
# (set OPENHAPTICS_ROOT to where it is installed). Its tests build the same source
# against a fake HD library under tests/fake_openhaptics.
find_path(OPENHAPTICS_INCLUDE_DIR HD/hd.h HINTS $ENV{OPENHAPTICS_ROOT}/include ${OPENHAPTICS_ROOT}/include)
find_library(OPENHAPTICS_HD_LIBRARY HD HINTS $ENV{OPENHAPTICS_ROOT}/lib ${OPENHAPTICS_ROOT}/lib)
if(OPENHAPTICS_INCLUDE_DIR AND OPENHAPTICS_HD_LIBRARY)
  message(STATUS "OpenHaptics found: ${OPENHAPTICS_HD_LIBRARY}; building the openhaptics driver")
  target_sources(rtms_drivers PRIVATE src/touch/openhaptics.cpp src/touch/thermal_guard.cpp)
  # The SDK's HD/hdExport.h defines its calling-convention macros only under WIN32, linux
  # or __APPLE__; a strict C++20 build defines none of them, so the driver's TU defines
  # `linux` as the SDK's example Makefiles do (-Dlinux). Its stdcall attribute means
  # nothing on x86-64, and GCC says so (-Wattributes) where the driver's callback uses it.
  set_source_files_properties(src/touch/openhaptics.cpp PROPERTIES
    COMPILE_DEFINITIONS linux=1
    COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU>:-Wno-attributes>;$<$<CXX_COMPILER_ID:Clang>:-Wno-ignored-attributes>")
  target_include_directories(rtms_drivers SYSTEM PRIVATE ${OPENHAPTICS_INCLUDE_DIR})
  target_link_libraries(rtms_drivers PRIVATE ${OPENHAPTICS_HD_LIBRARY})
  target_compile_definitions(rtms_drivers PUBLIC RTMS_HAVE_OPENHAPTICS=1)
else()
  message(STATUS "OpenHaptics not found: the openhaptics driver is built for its tests only")
endif()
