#pragma once
// The CANopen master's side of one bus, shared by every driver on it (DriverContext::
// shared): the CiA 402 servo and the CiA 406 encoder drivers attach their nodes, and
// each cycle call drains the transport through poll(), which hands every frame to the
// node it belongs to and tracks the controller's error state from error frames. The
// master's heartbeat producer and SYNC live here too, so two drivers on one bus send one
// heartbeat and one SYNC per cycle.
//
// Where the SYNC goes in the cycle (BusConfig::sync_placement):
// - kAfterRpdo: the servo sends it at the end of command(), after the six RPDOs (an
//   encoder alone on its bus: at the end of read()). The drives act on this cycle's
//   torques at once, but the SYNC leaves after the encoder read and the compute, so its
//   timing carries their jitter. The TPDOs it releases are read the next cycle.
// - kCycleStart: the driver sends it from cycle_start(), right after the loop's wake-up,
//   before the encoder read and the compute: SYNC timing is the wake-up's alone, and the
//   drives act on the RPDOs of the previous cycle (one cycle more latency). The TPDOs
//   this SYNC releases come during this cycle, after the read that needed them: they are
//   this cycle's news only for the next one (syncs_due(), answers_current_sync()).
//
// Single-threaded by design: every driver on a bus runs its cycle calls on the rt
// thread, so poll(), send() and the sinks never race (no locks needed, none taken).

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "rtms/drivers/can/error_frame.hpp"
#include "rtms/drivers/can/transport.hpp"
#include "rtms/drivers/canopen/canopen.hpp"
#include "rtms/drivers/context.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/rt/timing_histogram.hpp"

namespace rtms::drivers::canopen {

/// DriverContext keys: the bus of an interface, and the clock every CAN driver times
/// itself with (a RealClock unless a test or the replay put another there first).
inline std::string bus_context_key(std::string_view interface) {
  return "canopen-bus:" + std::string(interface);
}
inline constexpr const char* kClockContextKey = DriverContext::kClockKey;

/// What a driver implements to receive its nodes' frames (called inside poll()).
class NodeSink {
 public:
  virtual void on_frame(const can::TimedFrame& f) noexcept = 0;

 protected:
  ~NodeSink() = default;
};

/// Where the SYNC goes in the cycle (see the header).
enum class SyncPlacement : std::uint8_t {
  kAfterRpdo,   ///< at the end of the servo's command() (encoder alone: of read())
  kCycleStart,  ///< from cycle_start(), right after the wake-up
};
std::string_view to_string(SyncPlacement p) noexcept;

struct BusConfig {
  std::uint8_t master_node_id = 127;  ///< the id of the master's own heartbeat
  /// The master's heartbeat period (0: no heartbeat). The drives' consumer (0x1016)
  /// watches it, so a dead master stops the drives: at 10 ms and the drives' 30 ms
  /// (Cia402Config::drive_master_timeout_ms), within 30 ms of its last heartbeat.
  std::int64_t master_heartbeat_ns = 10 * rt::kNsPerMs;
  /// SYNC counter overflow value (object 0x1019): 0 = SYNC without counter, or 2…240.
  std::uint8_t sync_counter_overflow = 0;
  /// Where the SYNC goes in the cycle; every driver on the bus follows it.
  SyncPlacement sync_placement = SyncPlacement::kAfterRpdo;
  /// Most frames one poll() takes, so a babbling node cannot stretch a cycle.
  std::uint32_t max_frames_per_poll = 512;
};

struct BusHealth {
  can::BusState state = can::BusState::kErrorActive;
  bool transport_down = false;  ///< the last send found the interface down
  std::uint64_t error_frames = 0;
  std::uint64_t bus_off_events = 0;    ///< entries into bus-off
  std::uint64_t restarts = 0;          ///< bus-off → error active
  std::uint64_t passive_events = 0;    ///< entries into error passive
  std::uint64_t warning_events = 0;    ///< entries into error warning
  std::uint64_t tx_failures = 0;       ///< sends refused for a full queue or buffer
  std::uint64_t tx_down = 0;           ///< sends refused because the bus was down
  std::uint64_t unhandled_frames = 0;  ///< frames for no attached node
  std::uint64_t truncated_polls = 0;   ///< polls that stopped at max_frames_per_poll
  /// TPDOs that never came: not within TpdoAccount::kLateSyncs SYNCs of the one they
  /// answer (the drivers count them, summed over their started nodes).
  std::uint64_t tpdo_missing = 0;
  /// Cycles in which a started node's TPDO for the last SYNC had not come yet, so its
  /// last value was held: a TPDO missing or late (e.g. behind the master's own late
  /// cycle, which shortens the next).
  std::uint64_t tpdo_late = 0;
  /// EMCYs with code 0x8250 (RPDO timeout): a drive's RPDO deadline ran out.
  std::uint64_t rpdo_timeout_emcys = 0;
  /// No frame can go out: bus-off or interface down.
  [[nodiscard]] bool off() const noexcept {
    return state == can::BusState::kBusOff || transport_down;
  }
};

/// One node's TPDOs against the SYNCs that asked for them. A TPDO may come up to
/// kLateSyncs SYNCs after the one it answers — when the master's cycle was late, the next
/// one is short and the answer lands a cycle later — and is missing when it has not come
/// by then. The driver calls on_tpdo() for every TPDO it takes (in poll(), before the
/// cycle's accounting) and on_sync_due() once per SYNC that was due.
class TpdoAccount {
 public:
  static constexpr int kLateSyncs = 2;
  /// After the node's start-up: nothing owed.
  void restart() noexcept { owed_ = 0; }
  void on_tpdo() noexcept { owed_ = owed_ > -1 ? owed_ - 1 : -1; }
  /// True when this SYNC made the oldest unanswered one missing.
  [[nodiscard]] bool on_sync_due() noexcept {
    if (++owed_ <= kLateSyncs) return false;
    owed_ = kLateSyncs;
    return true;
  }
  [[nodiscard]] int owed() const noexcept { return owed_; }

 private:
  int owed_ =
      0;  ///< SYNCs due − TPDOs taken (−1: this cycle's TPDO came before its SYNC was counted)
};

class CanopenBus {
 public:
  /// Owns `transport`; `clock` must outlive the bus, or be kept alive by `keep_alive`.
  CanopenBus(std::unique_ptr<can::Transport> transport, const rt::Clock& clock, BusConfig config,
             std::shared_ptr<const void> keep_alive = {});
  CanopenBus(const CanopenBus&) = delete;
  CanopenBus& operator=(const CanopenBus&) = delete;

  /// Routes node `node`'s frames to `sink` and updates the transport's filters.
  /// Throws std::invalid_argument for an id outside 1…127, the master's own id, or a
  /// node already attached (naming its owner). Set-up.
  void attach(std::uint8_t node, NodeSink& sink, const std::string& owner);
  void detach(std::uint8_t node) noexcept;
  /// The driver that sends the SYNC each cycle (the servo: after its RPDOs, or at the
  /// cycle's start). Throws if another owner has it. Set-up.
  void claim_sync(const std::string& owner);
  void release_sync() noexcept { sync_owner_.clear(); }
  [[nodiscard]] bool sync_claimed() const noexcept { return !sync_owner_.empty(); }

  /// Drains the transport (at most max_frames_per_poll frames), dispatches, updates
  /// the bus state, and sends the master heartbeat when due. rt-safe.
  void poll() noexcept;
  /// Sends one frame, counting refusals. rt-safe.
  can::SendResult send(const can::CanFrame& f) noexcept;
  /// Sends the SYNC. Counts the attempt whether or not it went out: a cycle whose SYNC
  /// could not be sent is still a cycle without fresh PDOs. rt-safe.
  can::SendResult send_sync() noexcept;
  /// SYNC attempts so far; a driver compares it between cycles to know a SYNC was due.
  [[nodiscard]] std::uint64_t sync_cycles() const noexcept { return sync_cycles_; }
  /// When the last SYNC was sent (the sampling instant of the PDOs that answer it).
  [[nodiscard]] std::int64_t last_sync_ns() const noexcept { return last_sync_ns_; }
  [[nodiscard]] SyncPlacement sync_placement() const noexcept { return config_.sync_placement; }
  /// The SYNCs whose TPDOs this cycle's accounting may ask for. After the RPDOs: every
  /// SYNC sent (the last one left at the end of the previous cycle). At the cycle's
  /// start: all but the one sent this cycle, whose TPDOs are still on their way when the
  /// drivers read; they count the next cycle. A driver compares it between cycles.
  [[nodiscard]] std::uint64_t syncs_due() const noexcept {
    return config_.sync_placement == SyncPlacement::kCycleStart && sync_cycles_ > 0
               ? sync_cycles_ - 1
               : sync_cycles_;
  }
  /// At the cycle's start, a TPDO received after this cycle's SYNC answers it (the
  /// accounting counts it the next cycle); false after the RPDOs, where a cycle's polls
  /// all come before its SYNC.
  [[nodiscard]] bool answers_current_sync(std::int64_t rx_ns) const noexcept {
    return config_.sync_placement == SyncPlacement::kCycleStart && sync_cycles_ > 0 &&
           rx_ns >= last_sync_ns_;
  }
  /// The sampling instant of a PDO received at `rx_ns`: the last SYNC sent before it.
  [[nodiscard]] std::int64_t sync_before_ns(std::int64_t rx_ns) const noexcept {
    return rx_ns >= last_sync_ns_ ? last_sync_ns_ : prev_sync_ns_;
  }

  [[nodiscard]] const BusHealth& health() const noexcept { return health_; }
  /// A driver gave a started node's TPDO up (TpdoAccount). rt-safe.
  void note_tpdo_missing() noexcept { ++health_.tpdo_missing; }
  /// A driver held a started node's last TPDO for a cycle. rt-safe.
  void note_tpdo_late() noexcept { ++health_.tpdo_late; }
  /// When each TPDO1 arrived after the SYNC it answers (its receive stamp − the send
  /// time of the last SYNC before it), 1 µs bins up to 20 ms.
  [[nodiscard]] const rt::TimingHistogram& tpdo_after_sync() const noexcept {
    return tpdo_after_sync_;
  }
  [[nodiscard]] const rt::Clock& clock() const noexcept { return clock_; }
  [[nodiscard]] const BusConfig& config() const noexcept { return config_; }
  [[nodiscard]] can::Transport& transport() noexcept { return *transport_; }
  [[nodiscard]] const can::Transport& transport() const noexcept { return *transport_; }

 private:
  void apply_filters();
  void on_error_frame(const can::CanFrame& f) noexcept;

  std::unique_ptr<can::Transport> transport_;
  const rt::Clock& clock_;
  std::shared_ptr<const void> keep_alive_;
  BusConfig config_;
  std::array<NodeSink*, kMaxNodeId + 1> sinks_{};
  std::array<std::string, kMaxNodeId + 1> owners_{};
  std::string sync_owner_;
  SyncProducer sync_;
  HeartbeatProducer heartbeat_;
  std::uint64_t sync_cycles_ = 0;
  std::int64_t last_sync_ns_ = 0;
  std::int64_t prev_sync_ns_ = 0;  ///< the SYNC before the last
  BusHealth health_{};
  rt::TimingHistogram tpdo_after_sync_{20 * rt::kNsPerMs, rt::kNsPerUs};
};

}  // namespace rtms::drivers::canopen
