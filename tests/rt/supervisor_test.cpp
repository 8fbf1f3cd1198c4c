// The supervisor's state machine on the virtual time axis: every transition, its
// reason, the latch of FAULT, the overrun storm thresholds.

#include "rtms/rt/supervisor.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <thread>
#include <vector>

namespace rtms::rt {
namespace {

using S = SupervisorState;

constexpr std::int64_t kMs = kNsPerMs;

std::vector<Transition> drain(Supervisor& s) {
  std::vector<Transition> out;
  Transition t;
  while (s.pop_transition(t)) out.push_back(t);
  return out;
}

void expect_transition(const Transition& t, std::int64_t t_ns, S from, S to, Reason reason,
                       std::int32_t detail = 0) {
  EXPECT_EQ(t.t_ns, t_ns);
  EXPECT_EQ(t.from, from) << to_string(t.from);
  EXPECT_EQ(t.to, to) << to_string(t.to);
  EXPECT_EQ(t.reason, reason) << to_string(t.reason);
  EXPECT_EQ(t.detail, detail);
}

SupervisorConfig config(std::uint32_t n = 5, std::uint32_t m = 20) {
  SupervisorConfig c;
  c.input_timeout_ns = 100 * kMs;
  c.overrun_fault_consecutive = n;
  c.overrun_fault_per_s = m;
  return c;
}

TEST(Supervisor, StartsInBootWithEverythingOff) {
  const Supervisor s(config());
  EXPECT_EQ(s.state(), S::kBoot);
  const SupervisorActions a = s.actions();
  EXPECT_FALSE(a.servos_enabled);
  EXPECT_FALSE(a.follow_master);
  EXPECT_TRUE(a.force_to_zero);
}

TEST(Supervisor, BootReadyRunningWithFreshInput) {
  Supervisor s(config());
  EXPECT_FALSE(s.start(0));  // not from BOOT
  EXPECT_TRUE(s.mark_ready(1 * kMs));
  EXPECT_FALSE(s.mark_ready(2 * kMs));  // only once
  s.note_input(3 * kMs);
  EXPECT_TRUE(s.start(4 * kMs));
  EXPECT_EQ(s.state(), S::kRunning);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 2u);
  expect_transition(log[0], 1 * kMs, S::kBoot, S::kReady, Reason::kSetupComplete);
  expect_transition(log[1], 4 * kMs, S::kReady, S::kRunning, Reason::kStartRequested);
}

TEST(Supervisor, StartWithoutInputHoldsUntilInputArrives) {
  Supervisor s(config());
  s.mark_ready(0);
  EXPECT_TRUE(s.start(10 * kMs));
  EXPECT_EQ(s.state(), S::kHold);
  s.update(20 * kMs);
  EXPECT_EQ(s.state(), S::kHold);
  s.note_input(25 * kMs);
  s.update(30 * kMs);
  EXPECT_EQ(s.state(), S::kRunning);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 3u);
  expect_transition(log[1], 10 * kMs, S::kReady, S::kHold, Reason::kNoInputYet);
  expect_transition(log[2], 30 * kMs, S::kHold, S::kRunning, Reason::kInputFresh);
}

TEST(Supervisor, StaleInputHoldsAndFreshInputResumes) {
  Supervisor s(config());
  s.mark_ready(0);
  s.note_input(0);
  s.start(0);
  s.update(100 * kMs);  // exactly the timeout old: still fresh
  EXPECT_EQ(s.state(), S::kRunning);
  s.update(100 * kMs + 1);
  EXPECT_EQ(s.state(), S::kHold);
  EXPECT_TRUE(s.actions().servos_enabled);  // HOLD: the arm holds under control
  EXPECT_FALSE(s.actions().follow_master);
  EXPECT_TRUE(s.actions().force_to_zero);
  s.note_input(50 * kMs);  // an old sample (reordered) does not make the input fresh
  s.update(200 * kMs);
  EXPECT_EQ(s.state(), S::kHold);
  s.note_input(205 * kMs);
  s.update(206 * kMs);
  EXPECT_EQ(s.state(), S::kRunning);
  EXPECT_TRUE(s.actions().follow_master);
  EXPECT_FALSE(s.actions().force_to_zero);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 4u);
  expect_transition(log[2], 100 * kMs + 1, S::kRunning, S::kHold, Reason::kInputStale, 100);
  expect_transition(log[3], 206 * kMs, S::kHold, S::kRunning, Reason::kInputFresh);
}

TEST(Supervisor, AnOlderSampleDoesNotRewindTheInputAge) {
  Supervisor s(config());
  s.mark_ready(0);
  s.note_input(300 * kMs);
  s.note_input(250 * kMs);  // arrives late (reordered): the newest stays 300 ms
  s.start(300 * kMs);
  s.update(395 * kMs);  // 95 ms after the newest sample: fresh
  EXPECT_EQ(s.state(), S::kRunning);
  s.update(401 * kMs);
  EXPECT_EQ(s.state(), S::kHold);
}

TEST(Supervisor, FaultLatchesUntilResetThenStartsAgain) {
  Supervisor s(config());
  s.mark_ready(0);
  s.note_input(0);
  s.start(0);
  EXPECT_TRUE(s.fault(5 * kMs, Reason::kDriverFault, 3));
  EXPECT_EQ(s.state(), S::kFault);
  EXPECT_FALSE(s.actions().servos_enabled);
  EXPECT_TRUE(s.actions().force_to_zero);
  // Fresh input, updates, another fault, a start: all leave it in FAULT.
  s.note_input(6 * kMs);
  s.update(7 * kMs);
  EXPECT_FALSE(s.fault(8 * kMs, Reason::kNonFinite, 1));
  EXPECT_FALSE(s.start(9 * kMs));
  s.request_start();
  s.update(10 * kMs);
  EXPECT_EQ(s.state(), S::kFault);
  EXPECT_TRUE(s.reset(11 * kMs));
  EXPECT_EQ(s.state(), S::kReady);
  EXPECT_FALSE(s.reset(12 * kMs));  // only from FAULT
  s.note_input(12 * kMs);
  EXPECT_TRUE(s.start(13 * kMs));
  EXPECT_EQ(s.state(), S::kRunning);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 5u);
  expect_transition(log[2], 5 * kMs, S::kRunning, S::kFault, Reason::kDriverFault, 3);
  expect_transition(log[3], 11 * kMs, S::kFault, S::kReady, Reason::kResetRequested);
  expect_transition(log[4], 13 * kMs, S::kReady, S::kRunning, Reason::kStartRequested);
}

TEST(Supervisor, FaultsFromHoldReadyAndBootWithTheirReasons) {
  Supervisor hold(config());
  hold.mark_ready(0);
  hold.start(0);  // no input: HOLD
  EXPECT_TRUE(hold.fault(1, Reason::kLimitViolation, 2));
  auto log = drain(hold);
  expect_transition(log.back(), 1, S::kHold, S::kFault, Reason::kLimitViolation, 2);

  Supervisor ready(config());
  ready.mark_ready(0);
  EXPECT_TRUE(ready.fault(2, Reason::kNonFinite, 4));
  log = drain(ready);
  expect_transition(log.back(), 2, S::kReady, S::kFault, Reason::kNonFinite, 4);

  Supervisor boot(config());
  EXPECT_TRUE(boot.fault(3, Reason::kDriverFault, 0));
  log = drain(boot);
  expect_transition(log.back(), 3, S::kBoot, S::kFault, Reason::kDriverFault, 0);
}

TEST(Supervisor, StopFromEveryStateIsTerminal) {
  for (int variant = 0; variant < 5; ++variant) {
    Supervisor s(config());
    S before = S::kBoot;
    if (variant >= 1) s.mark_ready(0), before = S::kReady;
    if (variant == 2) s.note_input(0), s.start(0), before = S::kRunning;
    if (variant == 3) s.start(0), before = S::kHold;
    if (variant == 4) s.fault(0, Reason::kDriverFault), before = S::kFault;
    ASSERT_EQ(s.state(), before);
    drain(s);
    EXPECT_TRUE(s.stop(1 * kMs));
    EXPECT_EQ(s.state(), S::kStopping);
    EXPECT_FALSE(s.stop(2 * kMs));
    EXPECT_FALSE(s.fault(3 * kMs, Reason::kDriverFault));
    EXPECT_FALSE(s.reset(4 * kMs));
    s.note_input(5 * kMs);
    s.update(5 * kMs);
    EXPECT_EQ(s.state(), S::kStopping);
    EXPECT_FALSE(s.actions().servos_enabled);
    const auto log = drain(s);
    ASSERT_EQ(log.size(), 1u);
    expect_transition(log[0], 1 * kMs, before, S::kStopping, Reason::kStopRequested);
  }
}

TEST(Supervisor, ConsecutiveOverrunsFaultAtN) {
  Supervisor s(config(3, 1000));
  s.mark_ready(0);
  s.note_input(0);
  s.start(0);
  // Two overruns, a clean cycle, two more: never three in a row.
  s.note_cycle(1 * kMs, 1);
  s.note_cycle(2 * kMs, 2);
  s.note_cycle(3 * kMs, 0);
  s.note_cycle(4 * kMs, 1);
  s.note_cycle(5 * kMs, 1);
  EXPECT_EQ(s.state(), S::kRunning);
  s.note_cycle(6 * kMs, 1);
  EXPECT_EQ(s.state(), S::kFault);
  EXPECT_EQ(s.overruns(), 5u);
  const auto log = drain(s);
  expect_transition(log.back(), 6 * kMs, S::kRunning, S::kFault, Reason::kOverrunConsecutive, 3);
}

TEST(Supervisor, OverrunsPerSecondFaultAtM) {
  Supervisor s(config(1000, 4));
  s.mark_ready(0);
  s.note_input(0);
  s.start(0);
  // Four isolated overruns spread over more than a second: no storm.
  for (std::int64_t t_ms : {0, 400, 800, 1001}) {
    s.note_cycle(t_ms * kMs, 1);
    s.note_cycle(t_ms * kMs + 1, 0);
  }
  EXPECT_EQ(s.state(), S::kRunning);
  // A fifth at 1.3 s: the last four (0.4, 0.8, 1.001, 1.3 s) lie within one second.
  s.note_cycle(1300 * kMs, 1);
  EXPECT_EQ(s.state(), S::kFault);
  const auto log = drain(s);
  expect_transition(log.back(), 1300 * kMs, S::kRunning, S::kFault, Reason::kOverrunRate, 4);
}

TEST(Supervisor, ResetClearsTheOverrunHistory) {
  Supervisor s(config(2, 1000));
  s.mark_ready(0);
  s.note_cycle(1, 1);
  s.note_cycle(2, 1);
  ASSERT_EQ(s.state(), S::kFault);
  s.reset(3);
  s.note_cycle(4, 1);  // one overrun after the reset is not "two in a row"
  EXPECT_EQ(s.state(), S::kReady);
}

// ---- overrun_action: hold ------------------------------------------------------------

SupervisorConfig hold_config(std::uint32_t n = 3, std::uint32_t m = 1000) {
  SupervisorConfig c = config(n, m);
  c.overrun_action = OverrunAction::kHold;
  c.overrun_quiet_ns = 2000 * kMs;
  return c;
}

/// RUNNING at t = 0 with input that the caller keeps fresh.
void run_from_zero(Supervisor& s) {
  s.mark_ready(0);
  s.note_input(0);
  s.start(0);
  ASSERT_EQ(s.state(), S::kRunning);
}

/// One cycle ending at t_ms, fresh input, the supervisor's update.
void cycle(Supervisor& s, std::int64_t t_ms, std::uint32_t missed) {
  s.note_input(t_ms * kMs);
  s.note_cycle(t_ms * kMs, missed);
  s.update(t_ms * kMs);
}

TEST(Supervisor, HoldActionAConsecutiveStormHoldsWithTheCountAsDetail) {
  Supervisor s(hold_config(3));
  run_from_zero(s);
  for (std::int64_t t : {1, 2}) cycle(s, t, 1);
  EXPECT_EQ(s.state(), S::kRunning);
  cycle(s, 3, 2);
  EXPECT_EQ(s.state(), S::kHold);
  EXPECT_TRUE(s.held_for_overruns());
  // The existing HOLD's actions: servos on, target frozen, force fading.
  EXPECT_TRUE(s.actions().servos_enabled);
  EXPECT_FALSE(s.actions().follow_master);
  EXPECT_TRUE(s.actions().force_to_zero);
  EXPECT_EQ(s.overrun_storms(), 1u);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 3u);
  expect_transition(log[2], 3 * kMs, S::kRunning, S::kHold, Reason::kOverrunStormConsecutive, 3);
}

TEST(Supervisor, HoldActionAPerSecondStormHoldsWithMAsDetail) {
  Supervisor s(hold_config(1000, 4));
  run_from_zero(s);
  for (std::int64_t t : {100, 300, 500}) {
    cycle(s, t, 1);
    cycle(s, t + 1, 0);
  }
  EXPECT_EQ(s.state(), S::kRunning);
  cycle(s, 700, 1);
  EXPECT_EQ(s.state(), S::kHold);
  const auto log = drain(s);
  expect_transition(log.back(), 700 * kMs, S::kRunning, S::kHold, Reason::kOverrunStormRate, 4);
}

TEST(Supervisor, HoldActionFreshInputAloneDoesNotResumeOnlyTheQuietTimeDoes) {
  Supervisor s(hold_config(3));
  run_from_zero(s);
  for (std::int64_t t : {1, 2, 3}) cycle(s, t, 1);
  ASSERT_EQ(s.state(), S::kHold);
  // Fresh input every cycle, no overrun: held until 2 s after the last overrun (3 ms).
  for (std::int64_t t = 4; t < 2003; ++t) {
    cycle(s, t, 0);
    ASSERT_EQ(s.state(), S::kHold) << "resumed at " << t << " ms";
  }
  EXPECT_EQ(s.overrun_hold_ns(), 1999 * kMs);  // 3 ms → 2002 ms, as of the last update
  cycle(s, 2003, 0);
  EXPECT_EQ(s.state(), S::kRunning);
  EXPECT_FALSE(s.held_for_overruns());
  EXPECT_EQ(s.overrun_hold_ns(), 2000 * kMs);
  EXPECT_EQ(s.overrun_storms(), 1u);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 4u);
  expect_transition(log[3], 2003 * kMs, S::kHold, S::kRunning, Reason::kOverrunsQuiet, 2000);
}

TEST(Supervisor, HoldActionAnOverrunDuringTheQuietTimeRestartsIt) {
  Supervisor s(hold_config(3));
  run_from_zero(s);
  for (std::int64_t t : {1, 2, 3}) cycle(s, t, 1);
  for (std::int64_t t = 4; t < 1500; ++t) cycle(s, t, 0);
  cycle(s, 1500, 1);  // one overrun, no storm: the quiet time starts again from here
  for (std::int64_t t = 1501; t < 3500; ++t) {
    cycle(s, t, 0);
    ASSERT_EQ(s.state(), S::kHold) << "resumed at " << t << " ms";
  }
  cycle(s, 3500, 0);
  EXPECT_EQ(s.state(), S::kRunning);
  EXPECT_EQ(s.overrun_storms(), 1u);  // one episode, however many overruns it saw
  EXPECT_EQ(s.overrun_hold_ns(), 3497 * kMs);
}

TEST(Supervisor, HoldActionQuietButStaleInputWaitsForFreshInput) {
  Supervisor s(hold_config(3));
  run_from_zero(s);
  for (std::int64_t t : {1, 2, 3}) cycle(s, t, 1);
  // The master goes quiet too: no input after 3 ms.
  for (std::int64_t t = 4; t <= 3000; ++t) {
    s.note_cycle(t * kMs, 0);
    s.update(t * kMs);
  }
  EXPECT_EQ(s.state(), S::kHold);
  cycle(s, 3001, 0);  // a fresh sample, the overruns long quiet
  EXPECT_EQ(s.state(), S::kRunning);
  const auto log = drain(s);
  expect_transition(log.back(), 3001 * kMs, S::kHold, S::kRunning, Reason::kOverrunsQuiet, 2998);
}

TEST(Supervisor, HoldActionAStormDuringAStaleInputHoldHoldsForOverrunsToo) {
  Supervisor s(hold_config(3));
  run_from_zero(s);
  s.update(101 * kMs);  // stale
  ASSERT_EQ(s.state(), S::kHold);
  for (std::int64_t t : {102, 103, 104}) {
    s.note_cycle(t * kMs, 1);
    s.update(t * kMs);
  }
  EXPECT_TRUE(s.held_for_overruns());
  cycle(s, 105, 0);  // fresh input is back, but the overruns are not quiet yet
  EXPECT_EQ(s.state(), S::kHold);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 4u);
  expect_transition(log[3], 104 * kMs, S::kHold, S::kHold, Reason::kOverrunStormConsecutive, 3);
  cycle(s, 2104, 0);
  EXPECT_EQ(s.state(), S::kRunning);
}

TEST(Supervisor, HoldActionAStormInBootOrReadyIsOnlyCounted) {
  Supervisor s(hold_config(3));
  for (std::int64_t t : {1, 2, 3}) s.note_cycle(t * kMs, 1);
  EXPECT_EQ(s.state(), S::kBoot);
  s.mark_ready(4 * kMs);
  for (std::int64_t t : {5, 6, 7}) s.note_cycle(t * kMs, 1);
  EXPECT_EQ(s.state(), S::kReady);
  EXPECT_FALSE(s.held_for_overruns());
  EXPECT_EQ(s.overruns(), 6u);
  EXPECT_EQ(s.overrun_storms(), 0u);
  EXPECT_EQ(drain(s).size(), 1u);  // BOOT → READY only
}

TEST(Supervisor, HoldActionAFaultOrAStopEndsTheOverrunHold) {
  for (const bool stop : {false, true}) {
    Supervisor s(hold_config(3));
    run_from_zero(s);
    for (std::int64_t t : {1, 2, 3}) cycle(s, t, 1);
    cycle(s, 500, 0);
    if (stop) {
      EXPECT_TRUE(s.stop(600 * kMs));
      EXPECT_EQ(s.state(), S::kStopping);
    } else {
      EXPECT_TRUE(s.fault(600 * kMs, Reason::kDriverFault, 7));
      EXPECT_EQ(s.state(), S::kFault);
    }
    EXPECT_FALSE(s.held_for_overruns());
    EXPECT_EQ(s.overrun_hold_ns(), 597 * kMs);
    cycle(s, 5000, 0);  // neither the quiet time nor fresh input leaves them
    EXPECT_EQ(s.state(), stop ? S::kStopping : S::kFault);
    EXPECT_EQ(s.overrun_hold_ns(), 597 * kMs);
    if (!stop) {
      // A reset goes to READY; a start with fresh input runs, not held for overruns.
      EXPECT_TRUE(s.reset(5001 * kMs));
      s.note_input(5002 * kMs);
      EXPECT_TRUE(s.start(5002 * kMs));
      EXPECT_EQ(s.state(), S::kRunning);
      cycle(s, 5003, 1);
      EXPECT_EQ(s.state(), S::kRunning);  // one overrun after it is no storm
    }
  }
}

TEST(Supervisor, FaultActionIsTheDefaultAndAStormStillFaults) {
  EXPECT_EQ(SupervisorConfig{}.overrun_action, OverrunAction::kFault);
  Supervisor s(config(3, 1000));
  run_from_zero(s);
  for (std::int64_t t : {1, 2, 3}) cycle(s, t, 1);
  EXPECT_EQ(s.state(), S::kFault);
  EXPECT_EQ(s.overrun_storms(), 0u);
  cycle(s, 3000, 0);  // latched: no quiet time for a fault
  EXPECT_EQ(s.state(), S::kFault);
  EXPECT_EQ(s.overrun_hold_ns(), 0);
}

TEST(Supervisor, RequestsFromAnotherThreadApplyAtTheNextUpdate) {
  Supervisor s(config());
  s.mark_ready(0);
  s.note_input(0);
  std::thread([&] { s.request_start(); }).join();
  EXPECT_EQ(s.state(), S::kReady);  // not before update()
  s.update(1);
  EXPECT_EQ(s.state(), S::kRunning);
  s.fault(2, Reason::kDriverFault);
  std::thread([&] { s.request_reset(); }).join();
  s.update(3);
  EXPECT_EQ(s.state(), S::kReady);
  std::thread([&] { s.request_stop(); }).join();
  s.update(4);
  EXPECT_EQ(s.state(), S::kStopping);
}

TEST(Supervisor, LogOverflowIsCountedAndTransitionsStillHappen) {
  Supervisor s(config());
  s.mark_ready(0);
  s.start(0);  // HOLD, no input
  std::int64_t t = 1;
  for (int i = 0; i < 200; ++i) {  // 400 transitions, the log holds 256
    s.note_input(t);
    s.update(t);
    t += 200 * kMs;
    s.update(t);
  }
  EXPECT_EQ(s.state(), S::kHold);
  EXPECT_EQ(s.transitions(), 402u);
  EXPECT_EQ(s.transitions_dropped(), 402u - 256u);
  EXPECT_EQ(drain(s).size(), 256u);
}

TEST(Supervisor, TransitionLineNamesStatesAndReason) {
  const Transition t{1'250'000'000, S::kRunning, S::kHold, Reason::kInputStale, 101};
  EXPECT_EQ(to_string(t), "t=1.250000 s RUNNING -> HOLD: master input stale (detail 101)");
}

TEST(Supervisor, RejectsBadConfig) {
  EXPECT_THROW(Supervisor(config(0, 5)), std::invalid_argument);
  EXPECT_THROW(Supervisor(config(5, 0)), std::invalid_argument);
  EXPECT_THROW(Supervisor(config(5, kMaxOverrunsPerSecond + 1)), std::invalid_argument);
  SupervisorConfig c = config();
  c.input_timeout_ns = 0;
  EXPECT_THROW(Supervisor{c}, std::invalid_argument);
  c = config();
  c.overrun_quiet_ns = kOverrunQuietMinNs - 1;
  EXPECT_THROW(Supervisor{c}, std::invalid_argument);
  c.overrun_quiet_ns = kOverrunQuietMaxNs + 1;
  EXPECT_THROW(Supervisor{c}, std::invalid_argument);
  c.overrun_quiet_ns = kOverrunQuietMaxNs;
  EXPECT_NO_THROW(Supervisor{c});
  c.overrun_action = static_cast<OverrunAction>(7);
  EXPECT_THROW(Supervisor{c}, std::invalid_argument);
  c = config();
  c.phase_lock_wait_ns = -1;
  EXPECT_THROW(Supervisor{c}, std::invalid_argument);
  c.phase_lock_wait_ns = kPhaseLockWaitMaxNs + 1;
  EXPECT_THROW(Supervisor{c}, std::invalid_argument);
  c.phase_lock_wait_ns = kPhaseLockWaitMaxNs;
  EXPECT_NO_THROW(Supervisor{c});
}

// ---- the wait for the phase lock (phase_lock_wait_ns > 0) ----------------------------

SupervisorConfig lock_config(std::int64_t wait_ms = 500) {
  SupervisorConfig c = config();
  c.phase_lock_wait_ns = wait_ms * kMs;
  return c;
}

/// One 1 ms cycle at t ms: fresh input, the lock's state, the update.
void lock_cycle(Supervisor& s, std::int64_t t_ms, bool locked) {
  s.note_input(t_ms * kMs);
  s.note_phase_lock(locked);
  s.update(t_ms * kMs);
}

TEST(Supervisor, PhaseLockWaitAStartWithFreshInputHoldsUntilTheLockThenRuns) {
  Supervisor s(lock_config());
  s.mark_ready(0);
  s.note_input(1 * kMs);
  s.note_phase_lock(false);
  EXPECT_TRUE(s.start(1 * kMs));
  EXPECT_EQ(s.state(), S::kHold);
  for (std::int64_t t = 2; t < 300; ++t) {
    lock_cycle(s, t, false);
    ASSERT_EQ(s.state(), S::kHold) << "followed unlocked at " << t << " ms";
  }
  lock_cycle(s, 300, true);
  EXPECT_EQ(s.state(), S::kRunning);
  EXPECT_EQ(s.phase_lock_waits_over(), 0u);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 3u);
  expect_transition(log[1], 1 * kMs, S::kReady, S::kHold, Reason::kAwaitingPhaseLock);
  expect_transition(log[2], 300 * kMs, S::kHold, S::kRunning, Reason::kInputFresh, 299);
}

TEST(Supervisor, PhaseLockWaitIsBoundedThenItFollowsUnlockedAndCountsIt) {
  Supervisor s(lock_config(500));
  s.mark_ready(0);
  s.start(0);  // no input yet
  for (std::int64_t t = 10; t < 510; ++t) {
    lock_cycle(s, t, false);  // fresh from 10 ms on
    ASSERT_EQ(s.state(), S::kHold) << t;
  }
  lock_cycle(s, 510, false);
  EXPECT_EQ(s.state(), S::kRunning);
  EXPECT_EQ(s.phase_lock_waits_over(), 1u);
  // Running, losing the lock changes nothing: only entries into RUNNING wait.
  for (std::int64_t t = 511; t < 600; ++t) lock_cycle(s, t, t % 2 == 0);
  EXPECT_EQ(s.state(), S::kRunning);
  const auto log = drain(s);
  ASSERT_EQ(log.size(), 3u);
  expect_transition(log[1], 0, S::kReady, S::kHold, Reason::kNoInputYet);
  expect_transition(log[2], 510 * kMs, S::kHold, S::kRunning, Reason::kPhaseLockWaitOver, 500);
}

TEST(Supervisor, PhaseLockWaitRestartsWhenTheInputGoesStale) {
  Supervisor s(lock_config(500));
  s.mark_ready(0);
  s.start(0);
  for (std::int64_t t = 1; t <= 400; ++t) lock_cycle(s, t, false);
  // 150 ms without input: stale at 501 ms, the wait starts again with the next sample.
  s.update(550 * kMs);
  ASSERT_EQ(s.state(), S::kHold);
  for (std::int64_t t = 551; t < 1051; ++t) {
    lock_cycle(s, t, false);
    ASSERT_EQ(s.state(), S::kHold) << t;
  }
  lock_cycle(s, 1051, false);
  EXPECT_EQ(s.state(), S::kRunning);
  EXPECT_EQ(s.phase_lock_waits_over(), 1u);
}

TEST(Supervisor, PhaseLockWaitAlsoGatesTheReturnsFromStaleInputAndFromAnOverrunHold) {
  SupervisorConfig c = lock_config(500);
  c.overrun_action = OverrunAction::kHold;
  c.overrun_fault_consecutive = 3;
  c.overrun_quiet_ns = 100 * kMs;
  Supervisor s(c);
  s.mark_ready(0);
  lock_cycle(s, 0, true);
  s.start(0);
  ASSERT_EQ(s.state(), S::kRunning);
  // Stale input: HOLD; the master returns, the lock is lost with it and comes back.
  s.update(101 * kMs + 1);
  ASSERT_EQ(s.state(), S::kHold);
  for (std::int64_t t = 200; t < 260; ++t) lock_cycle(s, t, false);
  EXPECT_EQ(s.state(), S::kHold);
  lock_cycle(s, 260, true);
  EXPECT_EQ(s.state(), S::kRunning);
  // An overrun storm: quiet after 100 ms, then it waits for the lock too.
  for (std::int64_t t = 261; t <= 263; ++t) {
    lock_cycle(s, t, true);
    s.note_cycle(t * kMs, 1);
  }
  ASSERT_EQ(s.state(), S::kHold);
  for (std::int64_t t = 264; t < 400; ++t) lock_cycle(s, t, false);
  EXPECT_EQ(s.state(), S::kHold);
  lock_cycle(s, 400, true);
  EXPECT_EQ(s.state(), S::kRunning);
  const auto log = drain(s);
  ASSERT_GE(log.size(), 2u);
  EXPECT_EQ(log[log.size() - 3].reason, Reason::kInputFresh);
  EXPECT_EQ(log[log.size() - 3].detail, 60);  // waited 200 → 260 ms for the lock
  EXPECT_EQ(log.back().reason, Reason::kOverrunsQuiet);
}

TEST(Supervisor, WithoutTheWaitTheLockIsIgnored) {
  Supervisor s(config());
  s.mark_ready(0);
  s.note_input(0);
  s.note_phase_lock(false);
  s.start(0);
  EXPECT_EQ(s.state(), S::kRunning);
}

}  // namespace
}  // namespace rtms::rt
