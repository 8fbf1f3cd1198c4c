#pragma once
// Independent little-endian readers for the layout tests: byte arithmetic, not the
// codec's own helpers, so a wrong byte order in the codec cannot pass its own test.

#include <bit>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace rtms::net::test {

inline std::uint64_t le_u64(const std::vector<std::uint8_t>& p, std::size_t at) {
  std::uint64_t v = 0;
  for (std::size_t i = 8; i-- > 0;) v = v * 256 + p[at + i];
  return v;
}
inline std::uint16_t le_u16(const std::vector<std::uint8_t>& p, std::size_t at) {
  return static_cast<std::uint16_t>(p[at] + 256 * p[at + 1]);
}
inline double le_f64(const std::vector<std::uint8_t>& p, std::size_t at) {
  return std::bit_cast<double>(le_u64(p, at));
}
inline void set_le_u16(std::vector<std::uint8_t>& p, std::size_t at, std::uint16_t v) {
  p[at] = static_cast<std::uint8_t>(v & 0xFF);
  p[at + 1] = static_cast<std::uint8_t>(v >> 8);
}

}  // namespace rtms::net::test
