#pragma once
// An in-process CAN bus for tests and simulation: endpoints are Transports whose frames
// go to every other endpoint's bounded receive ring, timestamped by one Clock (a
// virtual clock in tests, so runs are exactly repeatable). The bus injects the faults a
// real bus has: dropped and delayed frames, a full transmit queue, error frames and
// bus-off.
//
// What it leaves out, so a test against it proves nothing about these: bit errors and
// the retransmission they cause (an injected error frame destroys no frame in flight,
// bus-off aside); transmit and receive error counters moving by themselves (the bus state
// changes only by injection); a frame nobody acknowledges (it succeeds anyway); the
// controllers' own mailboxes and their priority inversion (each node has one FIFO, as a
// Linux txqueue); oscillator drift between nodes; CAN FD.
//
// Two modes, chosen at construction:
// - untimed (bitrate 0, the default): a send writes straight into the other endpoints'
//   rings, stamped with the send time. The CANopen tests and the golden candump log
//   (tests/data/can_session.log, all TPDOs of a cycle on one stamp) are built on this,
//   and a virtual clock that stands still within a cycle would otherwise hold every
//   answer back to the next cycle, so it stays the default.
// - bit-timed (bitrate > 0): a classic CAN bus. A send queues the frame in its
//   endpoint's bounded FIFO (a Linux CAN txqueue; full: kNoBuffers). Whenever the bus
//   is idle, the queue heads that are pending win arbitration by their arbitration
//   field (lowest identifier; a standard frame before an extended one with the same
//   base id, a data frame before a remote one), and the winner occupies the bus for
//   frame_time_ns() (bit_timing.hpp: its exact stuffed bits, intermission included).
//   The other endpoints receive it at its end-of-frame time, stamped with that time.
//   The bus is simulated lazily up to the clock's now_ns() on every send, receive and
//   pump(), so it runs on a real clock or a virtual one alike. Arbitration at an
//   instant is decided once the clock has moved past it, so all frames sent at one
//   instant of a virtual clock compete. CAN FD frames are refused (kDown): the model
//   is a classic bus.
//
// One thread drives the whole bus (every endpoint's send and receive, and the
// injections). Endpoints, rings and transmit queues are made at set-up; sending,
// receiving, the simulation and the load accounting never allocate.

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

/// Set-up of a bus: what it models.
struct InProcessBusConfig {
  /// Linux's default txqueuelen for a CAN interface (frames).
  static constexpr std::size_t kDefaultTxQueueFrames = 10;
  /// Bit/s of the timed bus; 0 = untimed, instant delivery.
  std::uint32_t bitrate_bps = 0;
  /// Per-endpoint transmit queue of the timed bus (frames, 1 … kMaxTxQueueFrames).
  std::size_t tx_queue_frames = kDefaultTxQueueFrames;
  /// Length of a load window (ns): the loop's cycle for per-cycle load.
  std::int64_t load_window_ns = rt::kNsPerMs;
};

/// Bus load over fixed windows of load_window_ns, aligned to the bus's start (or the
/// last reset_load()). Load of a window = busy ns in it / window ns.
struct BusLoadStats {
  std::uint64_t windows = 0;  ///< windows that have ended
  double mean = 0.0;          ///< busy ns over all ended windows / their ns
  double max = 0.0;           ///< the highest load of one window
  double last = 0.0;          ///< the load of the last window that ended
};

class InProcessEndpoint final : public Transport {
 public:
  static constexpr std::size_t kRxCapacity = 1024;
  static constexpr std::size_t kMaxFilters = 64;
  static constexpr std::size_t kMaxTxQueueFrames = 64;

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
  /// Whether this endpoint receives its own frames (SocketCAN's CAN_RAW_RECV_OWN_MSGS);
  /// on the timed bus, at the frame's end, like SocketCAN's echo after transmission.
  void set_receive_own(bool on) noexcept { receive_own_ = on; }
  /// Frames waiting in this endpoint's transmit queue (timed bus; 0 untimed).
  [[nodiscard]] std::size_t tx_queued() const noexcept { return tx_size_; }

 private:
  friend class InProcessBus;
  /// What an injection decided for a frame when it was sent.
  enum class Fate : std::uint8_t { kDeliver, kDrop, kDelay };
  struct Queued {
    CanFrame frame;
    std::int64_t enqueued_ns = 0;
    std::int64_t delay_ns = 0;
    Fate fate = Fate::kDeliver;
  };
  InProcessEndpoint(InProcessBus& bus, std::size_t index, std::string name, bool fd);
  void deliver(const TimedFrame& f) noexcept;
  [[nodiscard]] const Queued& tx_head() const noexcept { return tx_[tx_head_]; }
  void tx_pop() noexcept {
    tx_head_ = (tx_head_ + 1) % kMaxTxQueueFrames;
    --tx_size_;
  }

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
  std::array<Queued, kMaxTxQueueFrames> tx_{};
  std::size_t tx_head_ = 0;
  std::size_t tx_size_ = 0;
};

class InProcessBus {
 public:
  static constexpr std::size_t kMaxDelayed = 512;

  /// An untimed bus (instant delivery).
  explicit InProcessBus(const rt::Clock& clock) : InProcessBus(clock, InProcessBusConfig{}) {}
  /// A bus as `config` says (set-up; throws std::invalid_argument on a transmit queue
  /// outside 1 … kMaxTxQueueFrames or a load window ≤ 0).
  InProcessBus(const rt::Clock& clock, const InProcessBusConfig& config);
  InProcessBus(const InProcessBus&) = delete;
  InProcessBus& operator=(const InProcessBus&) = delete;

  /// A new endpoint, alive as long as the bus (set-up). `fd`: it carries CAN FD frames.
  InProcessEndpoint& add_endpoint(std::string name, bool fd = false);

  /// The next `count` frames matching `m` vanish (counted in dropped_by_injection()).
  /// On the timed bus they still take their time on the bus: the frame went out and
  /// nobody received it.
  void drop_next(FrameMatch m, std::uint32_t count) noexcept;
  /// The next `count` frames matching `m` arrive `delay_ns` late (timed bus: `delay_ns`
  /// after their end of frame).
  void delay_next(FrameMatch m, std::uint32_t count, std::int64_t delay_ns) noexcept;
  /// Every endpoint receives the error frame a controller reports for `info`, and the
  /// bus takes the state it implies (bus-off stops all traffic, restarted resumes it).
  /// Error frames are events at now_ns(), not timed. On the timed bus, bus-off also
  /// discards every transmit queue and the frame on the wire, as a controller does.
  void inject_error(const BusErrorInfo& info) noexcept;
  /// Shorthands: bus-off (every send returns kDown until restart), restart after
  /// bus-off, and the error-passive / warning reports.
  void set_bus_off() noexcept;
  void restart() noexcept;
  void set_error_passive() noexcept;
  void set_error_warning() noexcept;
  [[nodiscard]] BusState state() const noexcept { return state_; }

  /// Brings the bus up to the clock: runs the timed bus's arbitration and frames up to
  /// now_ns() and delivers the frames (and delayed frames) that are due. Every send and
  /// receive calls it; a test may call it to move frames at a time of its choosing.
  /// rt-safe.
  void pump() noexcept;
  /// The earliest time at which pump() would change something (timed bus): a frame on
  /// the wire ends, a queued frame starts (once the clock has passed the instant it
  /// arbitrates at), or a delayed frame falls due; INT64_MAX if nothing is pending (and
  /// always on the untimed bus, whose sends deliver at once, delayed frames aside).
  /// A co-simulation steps its clock from one such event to the next. rt-safe.
  [[nodiscard]] std::int64_t next_event_ns() const noexcept;

  [[nodiscard]] const rt::Clock& clock() const noexcept { return clock_; }
  [[nodiscard]] std::uint32_t bitrate_bps() const noexcept { return config_.bitrate_bps; }
  [[nodiscard]] bool timed() const noexcept { return config_.bitrate_bps != 0; }
  /// Frames put on the bus (untimed: at send; timed: frames that have ended, dropped
  /// ones included, since they took their time on the wire).
  [[nodiscard]] std::uint64_t frames_on_bus() const noexcept { return frames_on_bus_; }
  /// ns the bus was busy with frames that have ended (timed bus; 0 untimed).
  [[nodiscard]] std::int64_t busy_ns() const noexcept { return busy_ns_; }
  /// Sends refused because the endpoint's transmit queue was full (timed bus).
  [[nodiscard]] std::uint64_t tx_queue_full() const noexcept { return tx_queue_full_; }
  /// The load per window up to now (pumps first). rt-safe.
  [[nodiscard]] BusLoadStats load() noexcept;
  /// Starts the load windows afresh at now_ns() (e.g. after the start-up). rt-safe.
  void reset_load() noexcept;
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
  struct OnWire {
    InProcessEndpoint::Queued q;
    std::size_t sender = 0;
    std::int64_t start_ns = 0;
    std::int64_t end_ns = 0;
  };
  SendResult transmit(std::size_t sender, const CanFrame& f) noexcept;
  SendResult enqueue(InProcessEndpoint& e, const CanFrame& f) noexcept;
  void broadcast(std::size_t sender, const TimedFrame& f) noexcept;
  void deliver_delayed_until(std::int64_t t_ns) noexcept;
  void run_until(std::int64_t now_ns) noexcept;
  bool start_next_frame(std::int64_t now_ns) noexcept;
  void finish_frame() noexcept;
  void discard_pending(std::int64_t now_ns) noexcept;
  void account_busy(std::int64_t start_ns, std::int64_t end_ns) noexcept;
  void close_windows_until(std::int64_t t_ns) noexcept;

  const rt::Clock& clock_;
  InProcessBusConfig config_;
  std::vector<std::unique_ptr<InProcessEndpoint>> endpoints_;
  Injection drop_{};
  Injection delay_{};
  std::array<Delayed, kMaxDelayed> delayed_frames_{};
  std::size_t delayed_count_ = 0;
  BusState state_ = BusState::kErrorActive;
  std::uint64_t frames_on_bus_ = 0;
  std::uint64_t dropped_ = 0;
  std::uint64_t delayed_ = 0;
  std::uint64_t tx_queue_full_ = 0;
  // Timed bus: the frame on the wire, when the bus is free again, the frames marked
  // for delay that are still queued (they have a place reserved in delayed_frames_).
  OnWire wire_{};
  bool on_wire_ = false;
  std::int64_t bus_free_ns_ = 0;
  std::size_t delay_reserved_ = 0;
  std::int64_t busy_ns_ = 0;
  // Load windows: the open one [window_start_ns_, + load_window_ns) and the ended ones.
  std::int64_t window_start_ns_ = 0;
  std::int64_t window_busy_ns_ = 0;
  std::uint64_t windows_ = 0;
  std::int64_t windows_busy_ns_ = 0;
  std::int64_t window_max_busy_ns_ = 0;
  std::int64_t window_last_busy_ns_ = 0;
};

}  // namespace rtms::drivers::can
