include(${CMAKE_CURRENT_SOURCE_DIR}/page.cmake)
