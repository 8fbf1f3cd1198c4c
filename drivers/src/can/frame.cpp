#include "rtms/drivers/can/frame.hpp"

#include <algorithm>

#include "rtms/drivers/can/transport.hpp"

namespace rtms::drivers::can {

bool operator==(const CanFrame& a, const CanFrame& b) noexcept {
  if (a.id != b.id || a.len != b.len || a.flags != b.flags || a.len8_dlc != b.len8_dlc)
    return false;
  const auto pa = a.payload();
  const auto pb = b.payload();
  return std::equal(pa.begin(), pa.end(), pb.begin(), pb.end());
}

CanFrame standard_frame(std::uint32_t id, std::span<const std::uint8_t> bytes) noexcept {
  CanFrame f;
  f.id = id & kStandardIdMask;
  const std::size_t n = std::min(bytes.size(), kMaxClassicLen);
  f.len = static_cast<std::uint8_t>(n);
  std::copy_n(bytes.begin(), n, f.data.begin());
  return f;
}

CanFrame standard_frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) noexcept {
  return standard_frame(id, std::span<const std::uint8_t>(bytes.begin(), bytes.size()));
}

bool valid_fd_len(std::size_t len) noexcept {
  if (len <= 8) return true;
  switch (len) {
    case 12:
    case 16:
    case 20:
    case 24:
    case 32:
    case 48:
    case 64:
      return true;
    default:
      return false;
  }
}

bool valid(const CanFrame& f) noexcept {
  const std::uint32_t id_mask = (f.extended() || f.error()) ? kExtendedIdMask : kStandardIdMask;
  if ((f.id & ~id_mask) != 0) return false;
  if (f.fd()) {
    if (f.rtr() || f.error() || f.len8_dlc != 0) return false;
    return valid_fd_len(f.len);
  }
  if ((f.flags & (kBrs | kEsi)) != 0) return false;
  if (f.len > kMaxClassicLen) return false;
  if (f.len8_dlc != 0 && (f.len != 8 || f.len8_dlc < 9 || f.len8_dlc > 15)) return false;
  return true;
}

bool passes(std::span<const CanFilter> filters, const CanFrame& f) noexcept {
  if (filters.empty() || f.error()) return true;
  if (f.rtr()) return false;
  for (const CanFilter& c : filters)
    if (c.extended == f.extended() && (f.id & c.mask) == (c.id & c.mask)) return true;
  return false;
}

std::string_view to_string(SendResult r) noexcept {
  switch (r) {
    case SendResult::kOk:
      return "ok";
    case SendResult::kWouldBlock:
      return "would-block";
    case SendResult::kNoBuffers:
      return "no-buffers";
    case SendResult::kDown:
      return "down";
  }
  return "?";
}

}  // namespace rtms::drivers::can
