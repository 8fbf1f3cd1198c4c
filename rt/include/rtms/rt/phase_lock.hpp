#pragma once
// The slave's phase lock to the master: moves the cyclic loop's grid so that the slave
// wakes a guard time after the master's samples typically arrive, so that every cycle
// consumes exactly one fresh sample at a small, constant age.
//
// Two free-running 1 kHz loops have unrelated phases: the age of the sample the slave
// consumes is wherever the phases happen to put it in [0, P), and when the arrival falls
// close to the slave's wake-up, jitter makes some cycles find no new sample and the next
// find two. Locked, the arrival lies `guard` before the wake-up.
//
// Each cycle that consumed a new sample gives one measurement, its arrival a against the
// cycle's deadline D:  e = (D − a) − guard, wrapped into [−P/2, P/2). The estimate ê
// follows e on the circle (ê += α·wrap(e − ê), α = 1/16: it averages the master's send
// jitter out), and every shift the lock applies to the grid moves ê with it, so the
// estimate never lags behind the lock's own action. The shift asked of the loop for the
// next deadline is −ê/4, bounded by max_step (a positive shift wakes later):
// a bounded change of one period, so the grid never loses or doubles a cycle and stays
// absolute (CyclicLoop adds the shift to its grid, exactly, in integer ns).
//
// The step bound. On the rig the slave's cycle sends the CAN SYNC, so a shift changes
// the SYNC period the drives see. CiA 402 drives lock their own control loop to the
// SYNC and need its period to match 0x1006: Infranor's CD1-k manual asks for a SYNC
// period accurate to 0.3 % (its PLL corrects 1.5 µs per 500 µs tick) and tolerates a
// jitter up to T/2. The default bound, 0.1 % of the period (1 µs at 1 kHz, 2.5 µs at
// 400 Hz), is a third of that accuracy and far below the wake jitter any host adds.
// It also sets how fast the lock follows a clock-rate difference: 1000 ppm at most, well
// above the few hundred ppm between two PCs' crystals; and how long acquisition takes
// from the worst phase, P/2 away: (P/2) / max_step = 500 cycles, plus the settling.
//
// Locked: |ê| within the lock window (P/20, at least 25 µs) for kLockCycles updates in
// a row; unlocked again when |ê| leaves twice the window or no sample arrives for
// `lose_after_ns` (then the loop free-runs on its grid, shift 0, until samples return).
//
// Pure logic on the caller's time; rt-safe (no allocation, no system call).

#include <atomic>
#include <cstdint>

#include "rtms/rt/clock.hpp"

namespace rtms::rt {

enum class PhaseLockMode : std::uint8_t { kOff, kMaster };

/// The default guard: the master's samples on a quiet host arrive within tens of µs of
/// their typical time (its wake jitter plus the link thread's); 150 µs covers that and
/// keeps the consumed sample's age near 0.15 ms plus the slave's own wake latency.
inline constexpr std::int64_t kPhaseGuardDefaultNs = 150 * kNsPerUs;

struct PhaseLockConfig {
  PhaseLockMode mode = PhaseLockMode::kOff;
  /// The time from the master sample's typical arrival to the slave's deadline.
  std::int64_t guard_ns = kPhaseGuardDefaultNs;
  /// Bound of one cycle's shift; 0 = 0.1 % of the period (see the header).
  std::int64_t max_step_ns = 0;
  /// No sample for this long: unlocked, the grid free-runs.
  std::int64_t lose_after_ns = 100 * kNsPerMs;
  /// How long the slave waits for the lock before it follows the master, unlocked
  /// (loop.phase_lock_wait_ms; SupervisorConfig::phase_lock_wait_ns). Acquisition from
  /// the worst phase takes about 600 cycles (the header): 2 s covers it at 1 kHz with margin.
  std::int64_t wait_ns = 2 * kNsPerS;

  /// Throws std::invalid_argument naming the bad field; guard within [0, period).
  void validate(std::int64_t period_ns) const;
};

class PhaseLock {
 public:
  static constexpr std::uint32_t kLockCycles = 100;

  /// Throws std::invalid_argument on a bad config (set-up code).
  PhaseLock(const PhaseLockConfig& config, std::int64_t period_ns);

  /// Once per cycle on the rt thread, with the cycle's deadline and, when the cycle
  /// consumed a new sample, its arrival time. Returns the shift for the next deadline
  /// (0 when off or unlocked for lack of samples). rt-safe.
  std::int64_t update(std::int64_t deadline_ns, bool have_arrival,
                      std::int64_t arrival_ns) noexcept;

  // Any thread (the rt thread writes them each update).
  [[nodiscard]] bool enabled() const noexcept { return config_.mode != PhaseLockMode::kOff; }
  [[nodiscard]] bool locked() const noexcept { return locked_.load(std::memory_order_relaxed); }
  /// The estimate ê in ns (0 before the first measurement).
  [[nodiscard]] std::int64_t error_ns() const noexcept {
    return error_ns_.load(std::memory_order_relaxed);
  }
  /// |shift| summed: how far the grid has moved back and forth.
  [[nodiscard]] std::int64_t shift_abs_ns() const noexcept {
    return shift_abs_ns_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t measurements() const noexcept {
    return measurements_.load(std::memory_order_relaxed);
  }
  /// Updates made while locked.
  [[nodiscard]] std::uint64_t locked_cycles() const noexcept {
    return locked_cycles_.load(std::memory_order_relaxed);
  }
  /// Times it became locked.
  [[nodiscard]] std::uint64_t locks() const noexcept {
    return locks_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::int64_t max_step_ns() const noexcept { return max_step_ns_; }
  [[nodiscard]] std::int64_t lock_window_ns() const noexcept { return window_ns_; }
  [[nodiscard]] const PhaseLockConfig& config() const noexcept { return config_; }

 private:
  [[nodiscard]] double wrap(double x) const noexcept;
  template <typename T>
  static void put(std::atomic<T>& a, T v) noexcept {
    a.store(v, std::memory_order_relaxed);
  }

  PhaseLockConfig config_;
  std::int64_t period_ns_;
  std::int64_t max_step_ns_;
  std::int64_t window_ns_;
  // rt thread only.
  bool have_estimate_ = false;
  double estimate_ns_ = 0.0;
  std::int64_t last_arrival_ns_ = 0;
  std::uint32_t in_window_ = 0;
  // Written by the rt thread, read anywhere.
  std::atomic<bool> locked_{false};
  std::atomic<std::int64_t> error_ns_{0};
  std::atomic<std::int64_t> shift_abs_ns_{0};
  std::atomic<std::uint64_t> measurements_{0};
  std::atomic<std::uint64_t> locks_{0};
  std::atomic<std::uint64_t> locked_cycles_{0};
};

}  // namespace rtms::rt
