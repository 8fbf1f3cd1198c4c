include(${CMAKE_CURRENT_SOURCE_DIR}/page.cmake)

# The live server (live/): real sockets on 127.0.0.1, the io thread and a pump thread, so
# the TSan run takes them (label "threaded").
find_package(Boost 1.74 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
rtms_add_test(live_tests
  SOURCES server_test.cpp
  LIBS rtms::live Boost::headers nlohmann_json::nlohmann_json
  LABELS threaded)
target_compile_definitions(live_tests PRIVATE
  RTMS_LIVE_PAGE_PATH="${PROJECT_SOURCE_DIR}/live/page/index.html")
