#pragma once
// An in-process CAN bus for tests and simulation: endpoints are Transports whose frames
// go to every other endpoint's bounded receive ring, timestamped by one Clock (a
// virtual clock in tests, so runs are exactly repeatable). The bus injects the faults a
// real bus has: dropped and delayed frames, a full transmit queue, error frames and
// bus-off.
//
// One thread drives the whole bus (every endpoint's send and receive, and the
// injections): a send writes straight into the other endpoints' rings. Endpoints and
// rings are made at set-up; sending, receiving and delivering never allocate.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rtms/drivers/can/error_frame.hpp"
#include "rtms/drivers/can/transport.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/rt/spsc_ring.hpp"

namespace rtms::drivers::can {

/// Which frames an injection applies to: data frames with (id & mask) == (match & mask)
/// of the given format.
struct FrameMatch {
  std::uint32_t id = 0;
  std::uint32_t mask = kStandardIdMask;
  bool extended = false;
  [[nodiscard]] bool matches(const CanFrame& f) const noexcept {
    return !f.error() && f.extended() == extended && (f.id & mask) == (id & mask);
  }
};

class InProcessBus;

class InProcessEndpoint final : public Transport {
 public:
  static constexpr std::size_t kRxCapacity = 1024;
  static constexpr std::size_t kMaxFilters = 64;

  SendResult send(const CanFrame& frame) noexcept override;
  bool receive(TimedFrame& out) noexcept override;
  void set_filters(std::span<const CanFilter> filters) override;
  [[nodiscard]] TransportCounters counters() const noexcept override { return counters_; }
  [[nodiscard]] bool fd_capable() const noexcept override { return fd_; }
  [[nodiscard]] std::string_view name() const noexcept override { return name_; }

  /// Every later send fails with `r` and sends nothing (kOk restores normal sending):
  /// a full socket buffer (kWouldBlock) or transmit queue (kNoBuffers).
  void set_tx_result(SendResult r) noexcept { tx_result_ = r; }
  /// Sends attempted, whatever their outcome (a test's proof that nothing retries).
  [[nodiscard]] std::uint64_t send_attempts() const noexcept { return send_attempts_; }
  /// Whether this endpoint receives its own frames (SocketCAN's CAN_RAW_RECV_OWN_MSGS).
  void set_receive_own(bool on) noexcept { receive_own_ = on; }

 private:
  friend class InProcessBus;
  InProcessEndpoint(InProcessBus& bus, std::size_t index, std::string name, bool fd);
  void deliver(const TimedFrame& f) noexcept;

  InProcessBus& bus_;
  std::size_t index_;
  std::string name_;
  bool fd_;
  bool receive_own_ = false;
  SendResult tx_result_ = SendResult::kOk;
  std::uint64_t send_attempts_ = 0;
  std::array<CanFilter, kMaxFilters> filters_{};
  std::size_t filter_count_ = 0;
  TransportCounters counters_{};
  std::unique_ptr<rt::SpscRing<TimedFrame, kRxCapacity>> rx_;
};

class InProcessBus {
 public:
  static constexpr std::size_t kMaxDelayed = 512;

  explicit InProcessBus(const rt::Clock& clock) : clock_(clock) {}
  InProcessBus(const InProcessBus&) = delete;
  InProcessBus& operator=(const InProcessBus&) = delete;

  /// A new endpoint, alive as long as the bus (set-up). `fd`: it carries CAN FD frames.
  InProcessEndpoint& add_endpoint(std::string name, bool fd = false);

  /// The next `count` frames matching `m` vanish (counted in dropped_by_injection()).
  void drop_next(FrameMatch m, std::uint32_t count) noexcept;
  /// The next `count` frames matching `m` arrive `delay_ns` late.
  void delay_next(FrameMatch m, std::uint32_t count, std::int64_t delay_ns) noexcept;
  /// Every endpoint receives the error frame a controller reports for `info`, and the
  /// bus takes the state it implies (bus-off stops all traffic, restarted resumes it).
  void inject_error(const BusErrorInfo& info) noexcept;
  /// Shorthands: bus-off (every send returns kDown until restart), restart after
  /// bus-off, and the error-passive / warning reports.
  void set_bus_off() noexcept;
  void restart() noexcept;
  void set_error_passive() noexcept;
  void set_error_warning() noexcept;
  [[nodiscard]] BusState state() const noexcept { return state_; }

  /// Delivers the delayed frames that are due. Every send and receive calls it; a test
  /// may call it to move frames at a time of its choosing.
  void pump() noexcept;

  [[nodiscard]] const rt::Clock& clock() const noexcept { return clock_; }
  [[nodiscard]] std::uint64_t frames_on_bus() const noexcept { return frames_on_bus_; }
  [[nodiscard]] std::uint64_t dropped_by_injection() const noexcept { return dropped_; }
  [[nodiscard]] std::uint64_t delayed_by_injection() const noexcept { return delayed_; }

 private:
  friend class InProcessEndpoint;
  struct Injection {
    FrameMatch match;
    std::uint32_t remaining = 0;
    std::int64_t delay_ns = 0;
  };
  struct Delayed {
    TimedFrame frame;
    std::size_t sender = 0;
  };
  SendResult transmit(std::size_t sender, const CanFrame& f) noexcept;
  void broadcast(std::size_t sender, const TimedFrame& f) noexcept;

  const rt::Clock& clock_;
  std::vector<std::unique_ptr<InProcessEndpoint>> endpoints_;
  Injection drop_{};
  Injection delay_{};
  std::array<Delayed, kMaxDelayed> delayed_frames_{};
  std::size_t delayed_count_ = 0;
  BusState state_ = BusState::kErrorActive;
  std::uint64_t frames_on_bus_ = 0;
  std::uint64_t dropped_ = 0;
  std::uint64_t delayed_ = 0;
};

}  // namespace rtms::drivers::can
