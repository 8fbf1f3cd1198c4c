# cmake -DINPUT=<file> -DOUTPUT=<file.cpp> -P embed_page.cmake
# Writes a C++ source that holds INPUT's bytes, so the library serves the page with no
# file on disk. Run at build time (add_custom_command), so an edited page is rebuilt in.
file(READ "${INPUT}" hex HEX)
string(LENGTH "${hex}" hex_length)
math(EXPR size "${hex_length} / 2")
# 0xNN, per byte; a line break every 32 bytes keeps the generated file readable.
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
string(REGEX REPLACE "((0x[0-9a-f][0-9a-f],){32})" "\\1\n" bytes "${bytes}")
file(WRITE "${OUTPUT}.tmp"
"// Generated from ${INPUT} by live/cmake/embed_page.cmake; do not edit.
#include <cstddef>
#include <string_view>

#include \"rtms/live/server.hpp\"

namespace rtms::live {
namespace {
// One trailing zero so the array is never empty; it is not part of the page.
constexpr unsigned char kPage[${size} + 1] = {
${bytes}0};
}  // namespace

std::string_view embedded_page() noexcept {
  return {reinterpret_cast<const char*>(kPage), std::size_t{${size}}};
}

}  // namespace rtms::live
")
# Only a changed page touches the output, so an unchanged one recompiles nothing.
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
