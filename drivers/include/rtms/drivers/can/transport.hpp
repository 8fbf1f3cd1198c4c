#pragma once
// A CAN transport: puts frames on a bus and takes the frames that arrived, never
// waiting for either. SocketCAN on rigs, the in-process bus in tests, a candump log in
// replay; the CANopen layer above never knows which.

#include <cstdint>
#include <span>
#include <string_view>

#include "rtms/drivers/can/frame.hpp"

namespace rtms::drivers::can {

enum class SendResult : std::uint8_t {
  kOk,          ///< queued for transmission
  kWouldBlock,  ///< the socket's send buffer is full (EAGAIN); the frame was not sent
  kNoBuffers,   ///< the interface's transmit queue is full (ENOBUFS); not sent
  kDown,        ///< the bus is off or the interface is down, or it cannot carry the frame
};
std::string_view to_string(SendResult r) noexcept;

struct TransportCounters {
  std::uint64_t tx_frames = 0;  ///< frames accepted for transmission
  std::uint64_t tx_would_block = 0;
  std::uint64_t tx_no_buffers = 0;
  std::uint64_t tx_down = 0;
  std::uint64_t rx_frames = 0;  ///< data frames taken by receive()
  std::uint64_t rx_error_frames = 0;
  std::uint64_t rx_dropped = 0;    ///< lost before receive() took them (ring/socket overflow)
  std::uint64_t rx_malformed = 0;  ///< reads that were not a CAN frame, or failed reads
};

class Transport {
 public:
  virtual ~Transport() = default;
  /// Queues one frame; never blocks, never retries. rt-safe.
  virtual SendResult send(const CanFrame& frame) noexcept = 0;
  /// Takes the oldest received frame into `out`; false when none is waiting. Never
  /// blocks: a caller drains with `while (t.receive(f))`, bounded by its own budget.
  /// rt-safe.
  virtual bool receive(TimedFrame& out) noexcept = 0;
  /// Replaces the receive filters (empty: accept every frame). Set-up; may throw.
  virtual void set_filters(std::span<const CanFilter> filters) = 0;
  [[nodiscard]] virtual TransportCounters counters() const noexcept = 0;
  /// Whether the transport carries CAN FD frames.
  [[nodiscard]] virtual bool fd_capable() const noexcept = 0;
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
};

}  // namespace rtms::drivers::can
