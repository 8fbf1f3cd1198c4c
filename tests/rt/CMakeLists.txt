# Pure logic and single-threaded suites (virtual clock).
rtms_add_test(rt_tests
  SOURCES
    alloc_guard_test.cpp
    timing_histogram_test.cpp
  LIBS rtms::rt)
