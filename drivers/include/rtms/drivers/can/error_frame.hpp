#pragma once
// SocketCAN error frames: what the controller tells about the bus, decoded.
//
// The kernel reports controller state changes (warning, passive, bus-off, restarted)
// and bus errors as frames with CAN_ERR_FLAG set; rtms keeps them as CanFrames with the
// kError flag, the error classes in `id` and the details in data[] exactly as
// linux/can/error.h lays them out (the values below are that header's, checked against
// it at compile time in error_frame.cpp), so a candump log of a rig's errors replays.

#include <cstdint>
#include <string_view>

#include "rtms/drivers/can/frame.hpp"

namespace rtms::drivers::can {

/// Error classes (the `id` of an error frame).
namespace err {
inline constexpr std::uint32_t kTxTimeout = 0x001;
inline constexpr std::uint32_t kLostArbitration = 0x002;
inline constexpr std::uint32_t kController = 0x004;  ///< details in data[1]
inline constexpr std::uint32_t kProtocol = 0x008;    ///< details in data[2], data[3]
inline constexpr std::uint32_t kTransceiver = 0x010;
inline constexpr std::uint32_t kNoAck = 0x020;
inline constexpr std::uint32_t kBusOff = 0x040;
inline constexpr std::uint32_t kBusError = 0x080;
inline constexpr std::uint32_t kRestarted = 0x100;
inline constexpr std::uint32_t kCounters = 0x200;  ///< data[6], data[7] hold the counters

/// data[1] bits of a controller-problem frame.
inline constexpr std::uint8_t kCtrlRxOverflow = 0x01;
inline constexpr std::uint8_t kCtrlTxOverflow = 0x02;
inline constexpr std::uint8_t kCtrlRxWarning = 0x04;
inline constexpr std::uint8_t kCtrlTxWarning = 0x08;
inline constexpr std::uint8_t kCtrlRxPassive = 0x10;
inline constexpr std::uint8_t kCtrlTxPassive = 0x20;
inline constexpr std::uint8_t kCtrlActive = 0x40;  ///< back to error active
/// data[2] bit of a protocol-violation frame: back to error active.
inline constexpr std::uint8_t kProtActive = 0x40;
/// Error frames carry 8 data bytes.
inline constexpr std::uint8_t kErrorFrameLen = 8;
}  // namespace err

/// The fault confinement state of our controller (ISO 11898-1).
enum class BusState : std::uint8_t { kErrorActive, kErrorWarning, kErrorPassive, kBusOff };
std::string_view to_string(BusState s) noexcept;

struct BusErrorInfo {
  bool tx_timeout = false;
  bool lost_arbitration = false;
  bool controller = false;
  bool protocol = false;
  bool transceiver = false;
  bool no_ack = false;
  bool bus_off = false;
  bool bus_error = false;
  bool restarted = false;
  bool rx_overflow = false;
  bool tx_overflow = false;
  bool rx_warning = false;
  bool tx_warning = false;
  bool rx_passive = false;
  bool tx_passive = false;
  bool back_to_active = false;  ///< controller or protocol "error active again"
  bool counters_valid = false;
  std::uint8_t tx_error_count = 0;
  std::uint8_t rx_error_count = 0;
};

/// Decodes an error frame (a frame without kError decodes to all-false). rt-safe.
[[nodiscard]] BusErrorInfo decode_error_frame(const CanFrame& f) noexcept;
/// The error frame a controller would report for `info` (the in-process bus and the
/// tests inject these). rt-safe.
[[nodiscard]] CanFrame make_error_frame(const BusErrorInfo& info) noexcept;
/// The controller state after an error frame with `info`, starting from `s`. rt-safe.
[[nodiscard]] BusState next_bus_state(BusState s, const BusErrorInfo& info) noexcept;

}  // namespace rtms::drivers::can
