#pragma once
// A CAN frame as rtms carries it between transports, the CANopen layer and candump logs.
//
// One plain, trivially copyable struct for classic CAN, CAN FD and SocketCAN error
// frames, so it crosses rings and fills fixed arrays without allocation. The identifier
// and the frame's kind are kept apart (SocketCAN packs flags into can_id; the transport
// converts), which makes "is this an 11-bit frame" a flag test instead of a mask trick.

#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <span>

namespace rtms::drivers::can {

/// Payload limits (ISO 11898-1): 8 bytes classic, 64 bytes FD.
inline constexpr std::size_t kMaxClassicLen = 8;
inline constexpr std::size_t kMaxFdLen = 64;
/// Identifier ranges: 11-bit standard, 29-bit extended (also the width of an error
/// frame's error-class field).
inline constexpr std::uint32_t kStandardIdMask = 0x7FF;
inline constexpr std::uint32_t kExtendedIdMask = 0x1FFF'FFFF;

enum FrameFlag : std::uint8_t {
  kExtended = 0x01,  ///< 29-bit identifier
  kRtr = 0x02,       ///< remote transmission request (classic frames only)
  kError = 0x04,     ///< a SocketCAN error frame: `id` holds the error classes
  kFd = 0x08,        ///< CAN FD frame
  kBrs = 0x10,       ///< FD: bit rate switch
  kEsi = 0x20,       ///< FD: error state indicator of the sender
};

struct CanFrame {
  std::uint32_t id = 0;       ///< 11- or 29-bit identifier; error frames: error classes
  std::uint8_t len = 0;       ///< payload bytes (RTR: the requested length)
  std::uint8_t flags = 0;     ///< FrameFlag bits
  std::uint8_t len8_dlc = 0;  ///< classic frames of 8 bytes: the DLC 9…15 on the wire, else 0
  std::array<std::uint8_t, kMaxFdLen> data{};

  [[nodiscard]] constexpr bool extended() const noexcept { return (flags & kExtended) != 0; }
  [[nodiscard]] constexpr bool rtr() const noexcept { return (flags & kRtr) != 0; }
  [[nodiscard]] constexpr bool error() const noexcept { return (flags & kError) != 0; }
  [[nodiscard]] constexpr bool fd() const noexcept { return (flags & kFd) != 0; }
  /// The payload bytes that carry data (none for RTR).
  [[nodiscard]] std::span<const std::uint8_t> payload() const noexcept {
    return {data.data(), rtr() ? 0U : len};
  }
};

/// Frames are equal when everything that goes on the wire is; bytes past `len` are
/// not part of a frame.
bool operator==(const CanFrame& a, const CanFrame& b) noexcept;

/// A classic 11-bit data frame. Bytes past 8 are ignored.
CanFrame standard_frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) noexcept;
CanFrame standard_frame(std::uint32_t id, std::span<const std::uint8_t> bytes) noexcept;

/// Whether `len` is a length a CAN FD frame can have (0…8, 12, 16, 20, 24, 32, 48, 64).
[[nodiscard]] bool valid_fd_len(std::size_t len) noexcept;
/// Whether the frame could go on a bus: identifier in range, a length its kind allows,
/// no RTR on FD, a len8_dlc only on 8-byte classic frames.
[[nodiscard]] bool valid(const CanFrame& f) noexcept;

/// A received frame and when it arrived, in ns of the monotonic clock.
struct TimedFrame {
  CanFrame frame;
  std::int64_t t_ns = 0;
};

/// A receive filter with SocketCAN's meaning: a data frame of the same format
/// (standard/extended) passes when (frame.id & mask) == (id & mask). RTR frames do not
/// pass; error frames are governed by the transport's error reporting, not by filters.
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;
  bool extended = false;
};

/// True when no filter is set or one of `filters` passes `f` (error frames always pass).
[[nodiscard]] bool passes(std::span<const CanFilter> filters, const CanFrame& f) noexcept;

}  // namespace rtms::drivers::can
