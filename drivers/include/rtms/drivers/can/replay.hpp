#pragma once
// Recording a bus and replaying it in lock-step.
//
// RecordingTransport wraps the transport a driver uses and copies every frame that
// went out (stamped with the clock at send) and every frame that came in (with its
// receive stamp) into a bounded ring; a non-rt thread pops them and writes a candump
// log. That log is exactly the driver's view of the bus.
//
// ReplayTransport plays such a log (or a rig's candump log) back to a driver: frames
// the other nodes sent are received when the clock reaches their time; frames the
// driver itself sent in the log are not fed back but compared, in order, with what the
// driver sends now, so a replay proves both that the driver decodes the same inputs to
// the same results and that it answers with the same frames.

#include <cstdint>
#include <memory>
#include <vector>

#include "rtms/drivers/can/candump.hpp"
#include "rtms/drivers/can/transport.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/rt/spsc_ring.hpp"

namespace rtms::drivers::can {

struct RecordedFrame {
  std::int64_t t_ns = 0;
  CanFrame frame;
  Direction direction = Direction::kUnknown;
};

class RecordingTransport final : public Transport {
 public:
  static constexpr std::size_t kRingCapacity = 16384;

  /// Records the traffic through `inner` (which must outlive this). Set-up.
  RecordingTransport(Transport& inner, const rt::Clock& clock);

  SendResult send(const CanFrame& frame) noexcept override;
  bool receive(TimedFrame& out) noexcept override;
  void set_filters(std::span<const CanFilter> filters) override { inner_.set_filters(filters); }
  [[nodiscard]] TransportCounters counters() const noexcept override { return inner_.counters(); }
  [[nodiscard]] bool fd_capable() const noexcept override { return inner_.fd_capable(); }
  [[nodiscard]] std::string_view name() const noexcept override { return inner_.name(); }

  /// The writer's side: the oldest recorded frame. Any one other thread.
  bool pop(RecordedFrame& out) noexcept { return ring_->try_pop(out); }
  /// Records lost because the writer fell behind.
  [[nodiscard]] std::uint64_t dropped() const noexcept { return ring_->drops(); }

 private:
  Transport& inner_;
  const rt::Clock& clock_;
  std::unique_ptr<rt::SpscRing<RecordedFrame, kRingCapacity>> ring_;
};

/// Writes everything `rec` holds as candump lines on `interface`. Not rt-safe.
std::size_t drain_to_candump(RecordingTransport& rec, CandumpWriter& out);

/// Decides which log frames the replayed driver sent itself (those are compared, not
/// fed back). A plain function pointer with a context, called at set-up only.
struct OwnFrames {
  bool (*is_own)(const CanFrame& f, const void* ctx) = nullptr;
  const void* ctx = nullptr;
};

struct ReplayMismatch {
  std::size_t record_index = 0;  ///< the log record the driver's send was compared with
  CanFrame expected;
  CanFrame actual;
  bool missing = false;  ///< the driver sent a frame the log no longer has
};

class ReplayTransport final : public Transport {
 public:
  /// `records` in log order; a record's time + `offset_ns` is when it is received on
  /// `clock`. Set-up (classifies every record once).
  ReplayTransport(std::vector<LogRecord> records, const rt::Clock& clock, std::int64_t offset_ns,
                  OwnFrames own, std::string name = "replay");

  /// Compares with the next own frame of the log; always kOk (the log says it went out).
  SendResult send(const CanFrame& frame) noexcept override;
  bool receive(TimedFrame& out) noexcept override;
  void set_filters(std::span<const CanFilter> filters) override;
  [[nodiscard]] TransportCounters counters() const noexcept override { return counters_; }
  [[nodiscard]] bool fd_capable() const noexcept override { return true; }
  [[nodiscard]] std::string_view name() const noexcept override { return name_; }

  /// Every received record has been delivered.
  [[nodiscard]] bool finished() const noexcept;
  [[nodiscard]] std::uint64_t sends_matched() const noexcept { return matched_; }
  [[nodiscard]] std::uint64_t sends_mismatched() const noexcept { return mismatched_; }
  /// Own frames of the log the driver never sent (checked up to the last received one).
  [[nodiscard]] std::size_t own_frames_left() const noexcept;
  /// The first mismatch, if any (sends_mismatched() > 0).
  [[nodiscard]] const ReplayMismatch& first_mismatch() const noexcept { return first_; }

 private:
  std::size_t next_own(std::size_t from) const noexcept;
  std::vector<LogRecord> records_;
  std::vector<bool> own_;
  const rt::Clock& clock_;
  std::int64_t offset_ns_;
  std::string name_;
  std::vector<CanFilter> filters_;
  std::size_t rx_next_ = 0;  // next record to consider for receive
  std::size_t tx_next_ = 0;  // next record to compare a send with
  std::uint64_t matched_ = 0;
  std::uint64_t mismatched_ = 0;
  ReplayMismatch first_{};
  TransportCounters counters_{};
};

}  // namespace rtms::drivers::can
