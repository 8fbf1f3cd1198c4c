rtms_add_test(rt_tests
  SOURCES alloc_guard_test.cpp
  LIBS rtms::rt)
