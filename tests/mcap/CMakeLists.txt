rtms_add_test(mcap_tests
  SOURCES mcap_test.cpp
  LIBS rtms::mcap
  TEST_PREFIX mcap.)
