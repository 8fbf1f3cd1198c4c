#pragma once
// One interface of the virtual rig: a bit-timed in-process bus (inproc_bus.hpp) with
// simulated CANopen devices on it (sim_cia402.hpp, sim_cia406.hpp), co-simulated on a
// clock of its own that follows the loop's clock. The CANopen master (CanopenBus and the
// cia402/cia406 drivers) gets master_transport(), a Transport like SocketCAN's, and
// never knows the rig is simulated.
//
// Co-simulation. Every call of the master's transport (send, receive) first brings the
// rig up to the loop clock's now_ns(): event by event, the bus's next event (a frame
// ends or starts, inproc_bus.hpp next_event_ns()) or the devices' next wake-up, the rig
// clock moves there, the bus runs, and the devices step `response_ns` after every frame
// that ended (a real device's reaction time) or when their own timers are due
// (heartbeats, monitors). So a SYNC the master sends at t is on the wire until t + 47
// bit times, the devices answer it from then + response_ns, their TPDOs arbitrate by
// identifier and queue behind each other, and the master receives each at its end of
// frame — as on the rig, including the TPDOs that have not arrived by the next cycle
// when the bus is too slow for the cycle. After each step in which a SYNC was handled,
// the SyncListener (the virtual rig's arm) runs: the drives' torques act for one period.
//
// The rig keeps a listening endpoint (a candump on the wire): it sees every frame at its
// end of frame, from which it measures the load per cycle — the busy time of one cycle's
// frames (its RPDOs and SYNC, the TPDOs answering that SYNC, and what else ended in the
// interval) over the nominal cycle period: the budget's figure, bus_budget.hpp — and,
// when asked, records every frame for --record-can.
//
// What it does not model beyond the bus's own limits (inproc_bus.hpp): a device's
// reaction time varying (it is one constant), several controllers' clocks drifting,
// frames lost to electrical noise. The load figures start with the first SYNC after every
// device on the bus is NMT operational (the start-up's SDO burst is not cyclic traffic).
//
// Threads: the rt thread drives everything through the master's transport; the
// recording ring is popped by one other thread; report() is read once the rt thread has
// stopped. All storage is made at set-up.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "rtms/drivers/can/replay.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/rt/spsc_ring.hpp"
#include "rtms/sim/inproc_bus.hpp"
#include "rtms/sim/sim_node.hpp"

namespace rtms::drivers::can {

struct VirtualBusConfig {
  std::string interface = "can0";
  std::uint32_t bitrate_bps = 1'000'000;
  std::size_t tx_queue_frames = InProcessBusConfig::kDefaultTxQueueFrames;
  std::int64_t cycle_ns = rt::kNsPerMs;          ///< the loop period: the load figure's base
  std::int64_t response_ns = 50 * rt::kNsPerUs;  ///< a device's reaction to a frame
  bool record = false;                           ///< keep every frame for --record-can
  /// Fault injection: the bus goes off this long after the first SYNC (0: never) …
  std::int64_t bus_off_after_ns = 0;
  /// … and the controller restarts it this long after (the kernel's restart-ms; 0: never).
  std::int64_t bus_restart_ns = 100 * rt::kNsPerMs;
};

/// Runs after the devices handled a SYNC (the virtual rig steps its arm). rt-safe.
class SyncListener {
 public:
  virtual void after_sync() noexcept = 0;

 protected:
  ~SyncListener() = default;
};

/// The cyclic load of the bus, per cycle, from the first SYNC after start-up.
struct VirtualLoad {
  std::uint64_t cycles = 0;  ///< SYNC-to-SYNC intervals measured
  double mean = 0.0;         ///< mean busy time per cycle / cycle_ns
  double max = 0.0;          ///< the busiest cycle's busy time / cycle_ns
  std::uint64_t frames = 0;  ///< frames that ended on the wire (every phase)
  std::uint64_t tx_queue_full = 0;
  std::uint64_t recording_dropped = 0;
  /// The longest time between two RPDOs to one node on the wire (ns), while measuring:
  /// what a drive's RPDO deadline (0x1400:5) is up against.
  std::int64_t rpdo_gap_max_ns = 0;
};

class VirtualBus {
 public:
  static constexpr std::size_t kRecordCapacity = 16384;
  /// Most events one advance may run; past it the rig clock jumps to the target (a
  /// debugger stop, not a cycle): the devices then see the time gap, as a rig would.
  static constexpr int kMaxEventsPerAdvance = 200'000;

  /// `loop_clock` must outlive the bus. Throws std::invalid_argument for a bitrate of 0
  /// or a cycle or response time ≤ 0. Set-up.
  VirtualBus(const rt::Clock& loop_clock, VirtualBusConfig config);
  VirtualBus(const VirtualBus&) = delete;
  VirtualBus& operator=(const VirtualBus&) = delete;

  /// Makes a device `D(endpoint, rig clock, args...)` on an endpoint of its own. Set-up.
  template <typename D, typename... Args>
  D& add_device(std::string name, Args&&... args) {
    auto& ep = bus_.add_endpoint(std::move(name));
    auto d = std::make_unique<D>(ep, clock_, std::forward<Args>(args)...);
    D& ref = *d;
    devices_.push_back(std::move(d));
    return ref;
  }
  /// The master's transport (one per bus; it keeps the bus alive). Set-up.
  static std::unique_ptr<Transport> master_transport(std::shared_ptr<VirtualBus> bus);
  void set_sync_listener(SyncListener* l) noexcept { listener_ = l; }
  /// Keeps `thing` (e.g. the listener, or what the devices' loads point into) alive as
  /// long as the bus. Set-up.
  void keep_alive(std::shared_ptr<void> thing) { kept_.push_back(std::move(thing)); }

  /// Brings the rig up to `t_ns` (see the header). rt-safe.
  void advance_to(std::int64_t t_ns) noexcept;
  /// Brings the rig up to the loop clock's now. rt-safe.
  void advance() noexcept { advance_to(loop_clock_.now_ns()); }

  /// At rig time `at_ns` the bus goes off (every queue and the frame on the wire
  /// discarded, sends refused, the error frame to every node); `off_for_ns` later the
  /// controller restarts it (the kernel's restart-ms; ≤ 0: it stays off). rt-safe.
  void schedule_bus_off(std::int64_t at_ns, std::int64_t off_for_ns) noexcept;

  /// The oldest recorded frame (record on). One non-rt thread.
  bool pop_recorded(RecordedFrame& out) noexcept { return record_->try_pop(out); }
  [[nodiscard]] VirtualLoad load() const noexcept;
  [[nodiscard]] const VirtualBusConfig& config() const noexcept { return config_; }
  [[nodiscard]] InProcessBus& bus() noexcept { return bus_; }
  [[nodiscard]] const rt::Clock& clock() const noexcept { return clock_; }
  [[nodiscard]] std::size_t devices() const noexcept { return devices_.size(); }
  [[nodiscard]] canopen::SimCanopenNode& device(std::size_t i) noexcept { return *devices_[i]; }

 private:
  void pump_and_listen() noexcept;
  void account(const CanFrame& f, std::int64_t t_ns, std::int64_t bits_ns) noexcept;
  void on_sync_seen() noexcept;
  void run_bus_events() noexcept;
  void step_devices() noexcept;
  [[nodiscard]] bool all_operational() const noexcept;

  const rt::Clock& loop_clock_;
  VirtualBusConfig config_;
  rt::VirtualClock clock_;
  InProcessBus bus_;
  InProcessEndpoint& master_;
  InProcessEndpoint& listener_ep_;
  std::vector<std::unique_ptr<canopen::SimCanopenNode>> devices_;
  SyncListener* listener_ = nullptr;
  std::vector<std::shared_ptr<void>> kept_;
  std::unique_ptr<rt::SpscRing<RecordedFrame, kRecordCapacity>> record_;
  std::int64_t device_wake_ns_ = 0;
  std::int64_t bus_off_at_ns_;
  std::int64_t restart_at_ns_;
  std::int64_t off_for_ns_ = 0;
  bool sync_pending_ = false;
  // The load per cycle: the busy time of the frames of the last few cycles, each in its
  // own slot (account()), a cycle final kLateSyncs SYNCs after its own.
  static constexpr std::uint64_t kLateSyncs = 2;
  static constexpr std::size_t kCycleSlots = 8;
  bool measuring_ = false;
  std::uint64_t syncs_seen_ = 0;
  std::uint64_t first_measured_ = 0;
  std::array<std::int64_t, kCycleSlots> cycle_busy_ns_{};
  std::array<std::uint64_t, canopen::kMaxNodeId + 1> answered_{};
  std::array<std::int64_t, canopen::kMaxNodeId + 1> last_rpdo_ns_{};  // 0: none yet
  std::int64_t rpdo_gap_max_ns_ = 0;
  std::int64_t busy_sum_ns_ = 0;
  std::int64_t busy_max_ns_ = 0;
  std::uint64_t cycles_ = 0;
  std::uint64_t frames_ = 0;
};

}  // namespace rtms::drivers::can
