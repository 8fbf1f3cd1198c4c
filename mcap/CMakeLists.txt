# The recording format: MCAP files written and read to the published specification. Stands
# alone (no other rtms library); compression and CRC libraries stay private, out of the headers.
find_package(PkgConfig REQUIRED)
pkg_check_modules(rtms_zstd REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(rtms_lz4 REQUIRED IMPORTED_TARGET liblz4)
find_package(ZLIB REQUIRED)

add_library(rtms_mcap
  src/compression.cpp
  src/reader.cpp
  src/writer.cpp)
add_library(rtms::mcap ALIAS rtms_mcap)
target_include_directories(rtms_mcap PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(rtms_mcap PRIVATE PkgConfig::rtms_zstd PkgConfig::rtms_lz4 ZLIB::ZLIB)
target_compile_features(rtms_mcap PUBLIC cxx_std_20)
rtms_set_warnings(rtms_mcap)
