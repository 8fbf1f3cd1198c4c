#pragma once
// Little-endian stores and loads for the wire format. Written with shifts so they are
// right on any host; on a little-endian one the compiler turns each into one move.

#include <bit>
#include <cstdint>

namespace rtms::net::le {

inline void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}

inline void put_u64(std::uint8_t* p, std::uint64_t v) noexcept {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

inline void put_i64(std::uint8_t* p, std::int64_t v) noexcept {
  put_u64(p, static_cast<std::uint64_t>(v));
}

/// IEEE 754 binary64, its bit pattern little-endian (NaN payloads and −0 survive).
inline void put_f64(std::uint8_t* p, double v) noexcept {
  put_u64(p, std::bit_cast<std::uint64_t>(v));
}

inline std::uint16_t get_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}

inline std::uint64_t get_u64(const std::uint8_t* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

inline std::int64_t get_i64(const std::uint8_t* p) noexcept {
  return static_cast<std::int64_t>(get_u64(p));
}

inline double get_f64(const std::uint8_t* p) noexcept { return std::bit_cast<double>(get_u64(p)); }

}  // namespace rtms::net::le
