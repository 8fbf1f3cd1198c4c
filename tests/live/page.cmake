# The operator page (live/page/index.html): its numbers against the code.
add_test(NAME live_page_constants
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/page_constants_test.py ${PROJECT_SOURCE_DIR})
