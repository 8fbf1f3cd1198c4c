#include "rtms/rt/supervisor.hpp"

#include <cinttypes>
#include <cstdio>
#include <stdexcept>

namespace rtms::rt {

const char* to_string(SupervisorState state) noexcept {
  switch (state) {
    case SupervisorState::kBoot:
      return "BOOT";
    case SupervisorState::kReady:
      return "READY";
    case SupervisorState::kRunning:
      return "RUNNING";
    case SupervisorState::kHold:
      return "HOLD";
    case SupervisorState::kFault:
      return "FAULT";
    case SupervisorState::kStopping:
      return "STOPPING";
  }
  return "?";
}

const char* to_string(Reason reason) noexcept {
  switch (reason) {
    case Reason::kNone:
      return "none";
    case Reason::kSetupComplete:
      return "set-up complete";
    case Reason::kStartRequested:
      return "start requested";
    case Reason::kNoInputYet:
      return "started without fresh master input";
    case Reason::kInputStale:
      return "master input stale";
    case Reason::kInputFresh:
      return "master input fresh";
    case Reason::kDriverFault:
      return "driver fault";
    case Reason::kOverrunConsecutive:
      return "consecutive overruns";
    case Reason::kOverrunRate:
      return "overruns per second";
    case Reason::kOverrunStormConsecutive:
      return "overrun storm, consecutive overruns";
    case Reason::kOverrunStormRate:
      return "overrun storm, overruns per second";
    case Reason::kOverrunsQuiet:
      return "overruns quiet";
    case Reason::kAwaitingPhaseLock:
      return "fresh master input, waiting for the phase lock";
    case Reason::kPhaseLockWaitOver:
      return "phase lock not reached in time: following unlocked";
    case Reason::kNonFinite:
      return "non-finite value";
    case Reason::kLimitViolation:
      return "limit violation";
    case Reason::kResetRequested:
      return "reset requested";
    case Reason::kStopRequested:
      return "stop requested";
  }
  return "?";
}

const char* to_string(OverrunAction action) noexcept {
  switch (action) {
    case OverrunAction::kFault:
      return "fault";
    case OverrunAction::kHold:
      return "hold";
  }
  return "?";
}

std::string to_string(const Transition& t) {
  char line[160];
  std::snprintf(line, sizeof line, "t=%.6f s %s -> %s: %s (detail %" PRId32 ")", ns_to_s(t.t_ns),
                to_string(t.from), to_string(t.to), to_string(t.reason), t.detail);
  return line;
}

void SupervisorConfig::validate() const {
  if (input_timeout_ns < kInputTimeoutMinNs || input_timeout_ns > kInputTimeoutMaxNs) {
    throw std::invalid_argument(
        "supervisor: input_timeout_ns must be in " + std::to_string(kInputTimeoutMinNs) + ".." +
        std::to_string(kInputTimeoutMaxNs) + ", got " + std::to_string(input_timeout_ns));
  }
  if (overrun_fault_consecutive == 0 || overrun_fault_consecutive > kMaxOverrunsConsecutive) {
    throw std::invalid_argument("supervisor: overrun_fault_consecutive must be in 1.." +
                                std::to_string(kMaxOverrunsConsecutive) + ", got " +
                                std::to_string(overrun_fault_consecutive));
  }
  if (overrun_fault_per_s == 0 || overrun_fault_per_s > kMaxOverrunsPerSecond) {
    throw std::invalid_argument("supervisor: overrun_fault_per_s must be in 1.." +
                                std::to_string(kMaxOverrunsPerSecond) + ", got " +
                                std::to_string(overrun_fault_per_s));
  }
  if (overrun_action != OverrunAction::kFault && overrun_action != OverrunAction::kHold) {
    throw std::invalid_argument("supervisor: overrun_action must be fault or hold, got " +
                                std::to_string(static_cast<int>(overrun_action)));
  }
  if (overrun_quiet_ns < kOverrunQuietMinNs || overrun_quiet_ns > kOverrunQuietMaxNs) {
    throw std::invalid_argument(
        "supervisor: overrun_quiet_ns must be in " + std::to_string(kOverrunQuietMinNs) + ".." +
        std::to_string(kOverrunQuietMaxNs) + ", got " + std::to_string(overrun_quiet_ns));
  }
  if (phase_lock_wait_ns < 0 || phase_lock_wait_ns > kPhaseLockWaitMaxNs) {
    throw std::invalid_argument("supervisor: phase_lock_wait_ns must be in 0.." +
                                std::to_string(kPhaseLockWaitMaxNs) + ", got " +
                                std::to_string(phase_lock_wait_ns));
  }
}

Supervisor::Supervisor(const SupervisorConfig& config) : config_(config) { config_.validate(); }

SupervisorActions Supervisor::actions_for(SupervisorState state) noexcept {
  switch (state) {
    case SupervisorState::kRunning:
      return {true, true, false};
    case SupervisorState::kHold:
      return {true, false, true};
    case SupervisorState::kBoot:
    case SupervisorState::kReady:
    case SupervisorState::kFault:
    case SupervisorState::kStopping:
      return {false, false, true};
  }
  return {};
}

void Supervisor::go(std::int64_t now_ns, SupervisorState to, Reason reason,
                    std::int32_t detail) noexcept {
  const SupervisorState from = state_.load(std::memory_order_relaxed);
  if (overrun_held_ && to != SupervisorState::kHold) {
    // The storm's HOLD ends here (quiet, or a fault, a stop): its time is final.
    overrun_held_ = false;
    overrun_hold_done_ns_ += now_ns - overrun_hold_start_ns_;
    overrun_hold_ns_.store(overrun_hold_done_ns_, std::memory_order_relaxed);
  }
  if (to != SupervisorState::kHold) fresh_since_ns_ = kNotFresh;
  state_.store(to, std::memory_order_release);
  reason_ = reason;
  // A full log drops (and counts) the record; the transition itself still happens.
  (void)log_.try_push(Transition{now_ns, from, to, reason, detail});
}

bool Supervisor::mark_ready(std::int64_t now_ns) noexcept {
  if (state() != SupervisorState::kBoot) return false;
  go(now_ns, SupervisorState::kReady, Reason::kSetupComplete, 0);
  return true;
}

bool Supervisor::start(std::int64_t now_ns) noexcept {
  if (state() != SupervisorState::kReady) return false;
  if (input_fresh(now_ns) && (config_.phase_lock_wait_ns == 0 || phase_locked_)) {
    go(now_ns, SupervisorState::kRunning, Reason::kStartRequested, 0);
  } else if (input_fresh(now_ns)) {
    go(now_ns, SupervisorState::kHold, Reason::kAwaitingPhaseLock, 0);
    fresh_since_ns_ = now_ns;  // the wait runs from the start
  } else {
    go(now_ns, SupervisorState::kHold, Reason::kNoInputYet, 0);
  }
  return true;
}

bool Supervisor::reset(std::int64_t now_ns) noexcept {
  if (state() != SupervisorState::kFault) return false;
  // The storm counters restart: the faults that led here are over.
  consecutive_overruns_ = 0;
  overrun_filled_ = 0;
  overrun_next_ = 0;
  go(now_ns, SupervisorState::kReady, Reason::kResetRequested, 0);
  return true;
}

bool Supervisor::stop(std::int64_t now_ns) noexcept {
  if (state() == SupervisorState::kStopping) return false;
  go(now_ns, SupervisorState::kStopping, Reason::kStopRequested, 0);
  return true;
}

bool Supervisor::fault(std::int64_t now_ns, Reason reason, std::int32_t detail) noexcept {
  const SupervisorState s = state();
  if (s == SupervisorState::kFault || s == SupervisorState::kStopping) return false;
  go(now_ns, SupervisorState::kFault, reason, detail);
  return true;
}

void Supervisor::note_input(std::int64_t sample_t_ns) noexcept {
  if (!has_input_ || sample_t_ns > last_input_ns_) last_input_ns_ = sample_t_ns;
  has_input_ = true;
}

bool Supervisor::input_fresh(std::int64_t now_ns) const noexcept {
  return has_input_ && now_ns - last_input_ns_ <= config_.input_timeout_ns;
}

void Supervisor::note_cycle(std::int64_t end_ns, std::uint32_t missed_cycles) noexcept {
  if (missed_cycles == 0) {
    consecutive_overruns_ = 0;
    return;
  }
  overruns_.store(overruns_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  last_overrun_ns_ = end_ns;  // a HOLD for a storm waits for quiet from here
  ++consecutive_overruns_;
  const std::uint32_t window = config_.overrun_fault_per_s;
  overrun_times_ns_[overrun_next_] = end_ns;
  overrun_next_ = overrun_next_ + 1 == window ? 0 : overrun_next_ + 1;
  ++overrun_filled_;
  // Once M overruns are on record, the slot after the newest holds the oldest of the
  // last M (for M = 1, the newest itself): M overruns within less than a second fault.
  const bool storm =
      overrun_filled_ >= window && end_ns - overrun_times_ns_[overrun_next_] < kNsPerS;

  if (consecutive_overruns_ >= config_.overrun_fault_consecutive) {
    on_storm(end_ns, Reason::kOverrunConsecutive, Reason::kOverrunStormConsecutive,
             static_cast<std::int32_t>(consecutive_overruns_));
  } else if (storm) {
    on_storm(end_ns, Reason::kOverrunRate, Reason::kOverrunStormRate,
             static_cast<std::int32_t>(window));
  }
}

void Supervisor::on_storm(std::int64_t now_ns, Reason fault_reason, Reason hold_reason,
                          std::int32_t detail) noexcept {
  if (config_.overrun_action == OverrunAction::kFault) {
    fault(now_ns, fault_reason, detail);
    return;
  }
  // A storm while already held for one extends that hold (the quiet time restarts from
  // each overrun); it is not a new episode. BOOT, READY, FAULT, STOPPING: servos off,
  // nothing to hold.
  const SupervisorState s = state();
  if (overrun_held_ || (s != SupervisorState::kRunning && s != SupervisorState::kHold)) return;
  go(now_ns, SupervisorState::kHold, hold_reason, detail);
  overrun_held_ = true;
  overrun_hold_start_ns_ = now_ns;
  overrun_storms_.store(overrun_storms_.load(std::memory_order_relaxed) + 1,
                        std::memory_order_relaxed);
}

void Supervisor::update(std::int64_t now_ns) noexcept {
  if (stop_requested_.exchange(false, std::memory_order_acq_rel)) stop(now_ns);
  if (reset_requested_.exchange(false, std::memory_order_acq_rel)) reset(now_ns);
  if (start_requested_.exchange(false, std::memory_order_acq_rel)) start(now_ns);

  const SupervisorState s = state();
  if (s == SupervisorState::kRunning && !input_fresh(now_ns)) {
    const std::int64_t age_ms = has_input_ ? (now_ns - last_input_ns_) / kNsPerMs : -1;
    go(now_ns, SupervisorState::kHold, Reason::kInputStale,
       static_cast<std::int32_t>(age_ms > INT32_MAX ? INT32_MAX : age_ms));
  } else if (s == SupervisorState::kHold && overrun_held_) {
    const std::int64_t held_ns = now_ns - overrun_hold_start_ns_;
    overrun_hold_ns_.store(overrun_hold_done_ns_ + held_ns, std::memory_order_relaxed);
    // Fresh input alone does not resume: the host must have been quiet too.
    if (now_ns - last_overrun_ns_ >= config_.overrun_quiet_ns && input_fresh(now_ns)) {
      const std::int64_t held_ms = held_ns / kNsPerMs;
      run_when_locked(now_ns, Reason::kOverrunsQuiet,
                      static_cast<std::int32_t>(held_ms > INT32_MAX ? INT32_MAX : held_ms));
    } else if (!input_fresh(now_ns)) {
      fresh_since_ns_ = kNotFresh;
    }
  } else if (s == SupervisorState::kHold && input_fresh(now_ns)) {
    run_when_locked(now_ns, Reason::kInputFresh, -1);
  } else if (s == SupervisorState::kHold) {
    fresh_since_ns_ = kNotFresh;  // the wait for the lock restarts with the input
  }
}

void Supervisor::run_when_locked(std::int64_t now_ns, Reason reason, std::int32_t detail) noexcept {
  if (fresh_since_ns_ == kNotFresh) fresh_since_ns_ = now_ns;
  const std::int64_t waited_ms = (now_ns - fresh_since_ns_) / kNsPerMs;
  const auto waited = static_cast<std::int32_t>(waited_ms > INT32_MAX ? INT32_MAX : waited_ms);
  if (config_.phase_lock_wait_ns == 0 || phase_locked_) {
    go(now_ns, SupervisorState::kRunning, reason, detail < 0 ? waited : detail);
  } else if (now_ns - fresh_since_ns_ >= config_.phase_lock_wait_ns) {
    phase_lock_waits_over_.store(phase_lock_waits_over_.load(std::memory_order_relaxed) + 1,
                                 std::memory_order_relaxed);
    go(now_ns, SupervisorState::kRunning, Reason::kPhaseLockWaitOver, waited);
  }
}

}  // namespace rtms::rt
