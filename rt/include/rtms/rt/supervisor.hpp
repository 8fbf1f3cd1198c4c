#pragma once
// The supervisor: the executive's explicit state machine and the one place that decides
// whether the arm may follow the master.
//
//   BOOT ──ready──▶ READY ──start──▶ RUNNING ⇄ HOLD      (stale / fresh master input;
//                     ▲                 │        │         overrun storm / overruns quiet
//                     └────reset──── FAULT ◀─────┘         with overrun_action: hold)
//   any state ──stop──▶ STOPPING (terminal)   (driver fault, overrun storm with
//                                              overrun_action: fault, non-finite, limit)
//
// FAULT latches: nothing but an explicit reset() leaves it (or stop()). A HOLD for an
// overrun storm ends only once no cycle overran for overrun_quiet_ns and the master input
// is fresh: fresh input alone does not end it. With phase_lock_wait_ns > 0 (the slave's
// phase lock on) every entry into RUNNING also waits for the lock (note_phase_lock), as
// an EtherCAT master waits for distributed-clock sync before OP: the arm follows only at
// the constant sample age the lock gives. The wait is bounded: once the input has been
// fresh for phase_lock_wait_ns without a lock, RUNNING follows unlocked (its own reason,
// counted), so a host where the lock cannot hold still runs. Every transition
// is recorded with its time, its reason and a detail number into a ring that a non-rt
// thread drains to log it (pop_transition), so the rt thread never formats or writes.
//
// All time comes from the caller (a Clock's now_ns()), so the machine is pure logic,
// tested on a virtual clock. The rt thread drives it: note_input() and note_cycle() for
// the facts, fault() for the checks the control step makes, update() once per cycle.
// Other threads ask for start/reset/stop with the request_*() calls, which update()
// applies on the rt thread; state() may be read from any thread.

#include <array>
#include <atomic>
#include <cstdint>
#include <string>

#include "rtms/rt/clock.hpp"
#include "rtms/rt/spsc_ring.hpp"

namespace rtms::rt {

enum class SupervisorState : std::uint8_t { kBoot, kReady, kRunning, kHold, kFault, kStopping };

enum class Reason : std::uint8_t {
  kNone,
  kSetupComplete,       ///< BOOT → READY
  kStartRequested,      ///< READY → RUNNING
  kNoInputYet,          ///< READY → HOLD: started before any fresh master sample
  kInputStale,          ///< RUNNING → HOLD; detail: input age in ms (−1: never had one)
  kInputFresh,          ///< HOLD → RUNNING; detail: ms waited for the phase lock (0: none)
  kDriverFault,         ///< → FAULT; detail: the caller's driver or axis number
  kOverrunConsecutive,  ///< → FAULT; detail: consecutive overrunning cycles
  kOverrunRate,         ///< → FAULT; detail: overrunning cycles within one second
  /// RUNNING/HOLD → HOLD (overrun_action: hold); detail: the consecutive overrunning
  /// cycles that made the storm (overrun_fault_consecutive)
  kOverrunStormConsecutive,
  /// RUNNING/HOLD → HOLD (overrun_action: hold); detail: the overrunning cycles within one
  /// second that made the storm (overrun_fault_per_s)
  kOverrunStormRate,
  /// HOLD → RUNNING after an overrun storm; detail: how long the hold lasted, in ms
  kOverrunsQuiet,
  /// READY → HOLD: started with fresh master input, but the phase lock has not locked
  /// yet (phase_lock_wait_ns > 0)
  kAwaitingPhaseLock,
  /// HOLD → RUNNING unlocked: fresh input for phase_lock_wait_ns and still no lock;
  /// detail: the ms waited
  kPhaseLockWaitOver,
  kNonFinite,       ///< → FAULT; detail: the caller's channel (e.g. joint) number
  kLimitViolation,  ///< → FAULT; detail: the caller's channel number
  kResetRequested,  ///< FAULT → READY
  kStopRequested,   ///< → STOPPING
};

[[nodiscard]] const char* to_string(SupervisorState state) noexcept;
[[nodiscard]] const char* to_string(Reason reason) noexcept;

struct Transition {
  std::int64_t t_ns = 0;
  SupervisorState from = SupervisorState::kBoot;
  SupervisorState to = SupervisorState::kBoot;
  Reason reason = Reason::kNone;
  std::int32_t detail = 0;
};
/// One log line, e.g. "t=1.250000 s RUNNING -> HOLD: master input stale (detail 101)".
/// Not rt-safe (allocates): for the thread that drains the transitions.
[[nodiscard]] std::string to_string(const Transition& t);

/// Upper bound of overrun_fault_per_s (the sliding window keeps that many timestamps).
inline constexpr std::uint32_t kMaxOverrunsPerSecond = 1000;
/// Upper bound of overrun_fault_consecutive: a second of missed deadlines at 1 kHz; a
/// loop that late is not being supervised.
inline constexpr std::uint32_t kMaxOverrunsConsecutive = 1000;
/// Bounds of input_timeout_ns (supervisor.input_timeout_ms): one 1 kHz cycle at least
/// (a shorter timeout holds on every sample), 10 s at most (the master is gone).
inline constexpr std::int64_t kInputTimeoutMinNs = kNsPerMs;
inline constexpr std::int64_t kInputTimeoutMaxNs = 10 * kNsPerS;
/// Bounds of overrun_quiet_ns (supervisor.overrun_quiet_s). At least 100 ms, a hundred
/// 1 kHz cycles without an overrun. Below the per-second rule's one-second window the
/// hold can end while that window still holds the storm; the next overrun then holds
/// again, as a new storm — which is what a host still stalling should get. At most 60 s:
/// a host that stalls less often than that is not what this rule is for.
inline constexpr std::int64_t kOverrunQuietMinNs = 100 * kNsPerMs;
inline constexpr std::int64_t kOverrunQuietMaxNs = 60 * kNsPerS;
/// Upper bound of phase_lock_wait_ns: a lock from the worst phase takes under a second
/// (phase_lock.hpp); one that has not come in 10 s will not.
inline constexpr std::int64_t kPhaseLockWaitMaxNs = 10 * kNsPerS;

/// What an overrun storm does (supervisor.overrun_action).
enum class OverrunAction : std::uint8_t {
  kFault,  ///< latch FAULT, servos off: the real rig, where a storm means a broken loop
  kHold,   ///< HOLD until the overruns are quiet: a simulation on a shared, non-RT host
};
[[nodiscard]] const char* to_string(OverrunAction action) noexcept;

struct SupervisorConfig {
  /// Newest master sample older than this: RUNNING → HOLD. 100 ms = 100 cycles at 1 kHz.
  std::int64_t input_timeout_ns = 100 * kNsPerMs;
  /// N: this many overrunning cycles in a row fault.
  std::uint32_t overrun_fault_consecutive = 5;
  /// M: this many overrunning cycles within any one second fault (1…kMaxOverrunsPerSecond).
  std::uint32_t overrun_fault_per_s = 20;
  /// What a storm (N or M above) does; kFault keeps the arm's safety rule of the rig.
  OverrunAction overrun_action = OverrunAction::kFault;
  /// kHold: no overrun for this long (and fresh master input) ends the storm's HOLD.
  /// 2 s: the per-second window has emptied, and a second more lets a host's burst of
  /// stalls (a build's link step, a hypervisor's steal) end before the arm follows again.
  std::int64_t overrun_quiet_ns = 2 * kNsPerS;
  /// > 0: entering RUNNING also waits for the phase lock, at most this long after the
  /// input became fresh (0…kPhaseLockWaitMaxNs; 0: no wait, the lock off).
  std::int64_t phase_lock_wait_ns = 0;

  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

/// What the rest of the cycle must do in the current state.
struct SupervisorActions {
  /// FAULT, BOOT, READY, STOPPING: disabled — once the executive's stop sequence
  /// (drivers::ServoStop) has brought enabled servos to a held stop.
  bool servos_enabled = false;
  bool follow_master = false;  ///< only RUNNING; otherwise the arm holds its position
  bool force_to_zero = true;   ///< the reaction force fades to 0 through the slew limiter
};

class Supervisor {
 public:
  /// Throws std::invalid_argument if the config is invalid (set-up code).
  explicit Supervisor(const SupervisorConfig& config = {});
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  // Commands; each returns whether it made a transition. rt-safe.
  bool mark_ready(std::int64_t now_ns) noexcept;  ///< BOOT → READY
  /// READY → RUNNING with fresh input, else READY → HOLD (it runs once input arrives).
  bool start(std::int64_t now_ns) noexcept;
  bool reset(std::int64_t now_ns) noexcept;  ///< FAULT → READY
  bool stop(std::int64_t now_ns) noexcept;   ///< any state but STOPPING → STOPPING
  /// → FAULT from any state but FAULT and STOPPING. rt-safe.
  bool fault(std::int64_t now_ns, Reason reason, std::int32_t detail = 0) noexcept;

  // Facts, per cycle, on the rt thread. rt-safe.
  /// The newest master sample was taken (or received) at sample_t_ns.
  void note_input(std::int64_t sample_t_ns) noexcept;
  /// A cycle ended at end_ns; missed_cycles > 0 means it overran and that many cycles
  /// were skipped. Counts overruns; a storm (config N and M) faults, or with
  /// overrun_action kHold holds from RUNNING or HOLD (in BOOT and READY, with the servos
  /// off, there is nothing to hold: it is only counted).
  void note_cycle(std::int64_t end_ns, std::uint32_t missed_cycles) noexcept;
  /// Whether the phase lock holds this cycle (only read with phase_lock_wait_ns > 0).
  void note_phase_lock(bool locked) noexcept { phase_locked_ = locked; }
  /// Applies requests from other threads, then the input timeout. Call once per cycle.
  void update(std::int64_t now_ns) noexcept;

  // Requests from any thread, applied by the next update().
  void request_start() noexcept { start_requested_.store(true, std::memory_order_release); }
  void request_reset() noexcept { reset_requested_.store(true, std::memory_order_release); }
  void request_stop() noexcept { stop_requested_.store(true, std::memory_order_release); }

  /// Any thread.
  [[nodiscard]] SupervisorState state() const noexcept {
    return state_.load(std::memory_order_acquire);
  }
  [[nodiscard]] SupervisorActions actions() const noexcept { return actions_for(state()); }
  /// The reason of the last transition (rt thread).
  [[nodiscard]] Reason reason() const noexcept { return reason_; }
  [[nodiscard]] static SupervisorActions actions_for(SupervisorState state) noexcept;
  [[nodiscard]] bool input_fresh(std::int64_t now_ns) const noexcept;

  /// Non-rt side: the next recorded transition, oldest first.
  bool pop_transition(Transition& out) noexcept { return log_.try_pop(out); }
  /// Transitions made so far / lost because nobody drained the log.
  [[nodiscard]] std::uint64_t transitions() const noexcept { return log_.pushed() + log_.drops(); }
  [[nodiscard]] std::uint64_t transitions_dropped() const noexcept { return log_.drops(); }
  /// Overrunning cycles seen (any state).
  [[nodiscard]] std::uint64_t overruns() const noexcept {
    return overruns_.load(std::memory_order_relaxed);
  }
  /// Overrun storms that held the arm (overrun_action kHold): one per HOLD episode,
  /// however many storms it saw. Any thread.
  [[nodiscard]] std::uint64_t overrun_storms() const noexcept {
    return overrun_storms_.load(std::memory_order_relaxed);
  }
  /// Time held for overrun storms, from each storm to the return to RUNNING (or the fault
  /// or stop that ended the hold), the current hold up to the last update(). Any thread.
  [[nodiscard]] std::int64_t overrun_hold_ns() const noexcept {
    return overrun_hold_ns_.load(std::memory_order_relaxed);
  }
  /// Entries into RUNNING that stopped waiting for the phase lock (kPhaseLockWaitOver).
  [[nodiscard]] std::uint64_t phase_lock_waits_over() const noexcept {
    return phase_lock_waits_over_.load(std::memory_order_relaxed);
  }
  /// In HOLD for an overrun storm (rt thread, or a test's).
  [[nodiscard]] bool held_for_overruns() const noexcept { return overrun_held_; }
  [[nodiscard]] const SupervisorConfig& config() const noexcept { return config_; }

 private:
  void go(std::int64_t now_ns, SupervisorState to, Reason reason, std::int32_t detail) noexcept;
  /// HOLD → RUNNING with `reason` once the phase lock allows it (at once without the
  /// wait); the input is fresh.
  void run_when_locked(std::int64_t now_ns, Reason reason, std::int32_t detail) noexcept;
  /// A storm: FAULT, or HOLD with overrun_action kHold.
  void on_storm(std::int64_t now_ns, Reason fault_reason, Reason hold_reason,
                std::int32_t detail) noexcept;

  SupervisorConfig config_;
  std::atomic<SupervisorState> state_{SupervisorState::kBoot};
  Reason reason_ = Reason::kNone;
  bool has_input_ = false;
  std::int64_t last_input_ns_ = 0;
  bool phase_locked_ = false;
  static constexpr std::int64_t kNotFresh = -1;
  std::int64_t fresh_since_ns_ = kNotFresh;  ///< HOLD: since when the input is fresh
  std::atomic<std::uint64_t> phase_lock_waits_over_{0};
  std::uint32_t consecutive_overruns_ = 0;
  // Sliding one-second window: the end times of the last M overrunning cycles.
  std::array<std::int64_t, kMaxOverrunsPerSecond> overrun_times_ns_{};
  std::uint32_t overrun_next_ = 0;
  std::uint64_t overrun_filled_ = 0;
  std::atomic<std::uint64_t> overruns_{0};
  std::int64_t last_overrun_ns_ = 0;  ///< end of the newest overrunning cycle
  bool overrun_held_ = false;         ///< in HOLD for a storm, until the overruns are quiet
  std::int64_t overrun_hold_start_ns_ = 0;
  std::int64_t overrun_hold_done_ns_ = 0;  ///< the episodes before the current one
  std::atomic<std::uint64_t> overrun_storms_{0};
  std::atomic<std::int64_t> overrun_hold_ns_{0};
  std::atomic<bool> start_requested_{false};
  std::atomic<bool> reset_requested_{false};
  std::atomic<bool> stop_requested_{false};
  SpscRing<Transition, 256> log_;
};

}  // namespace rtms::rt
