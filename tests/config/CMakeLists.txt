# yaml-cpp walks the effective config in ReferenceListsEveryKey.
find_package(yaml-cpp REQUIRED)
rtms_add_test(config_tests
  SOURCES config_test.cpp bounds_test.cpp extends_test.cpp
  LIBS rtms::config yaml-cpp)
