// The cyclic loop on the virtual clock: deadlines on the grid, the timing of every
// cycle, overrun detection, the skip policy, the supervisor and guard hooks, and the
// rate-limited overrun warnings.

#include "rtms/rt/cyclic_loop.hpp"

#include <gtest/gtest.h>

#include <sys/mman.h>
#include <unistd.h>

#include <cstdlib>
#include <stdexcept>
#include <vector>

#include "rtms/rt/clock.hpp"
#include "rtms/rt/supervisor.hpp"

namespace rtms::rt {
namespace {

constexpr std::int64_t kUs = kNsPerUs;
constexpr std::int64_t kMs = kNsPerMs;
constexpr std::int64_t kT0 = 5 * kNsPerS;  // an arbitrary origin

// Computes for a scripted time per cycle (by advancing the virtual clock) and records
// what the loop told it. Test-only: it allocates in its vectors, reserved up front.
class ScriptedTask final : public CycleTask {
 public:
  ScriptedTask(VirtualClock& clock, std::vector<std::int64_t> compute_ns)
      : clock_(clock), compute_ns_(std::move(compute_ns)) {
    infos.reserve(64);
    timings.reserve(64);
  }
  void on_cycle(const CycleInfo& info) noexcept override {
    infos.push_back(info);
    const std::size_t i = infos.size() - 1;
    clock_.advance_ns(compute_ns_[i < compute_ns_.size() ? i : compute_ns_.size() - 1]);
  }
  void after_cycle(const CycleTiming& timing) noexcept override { timings.push_back(timing); }

  std::vector<CycleInfo> infos;
  std::vector<CycleTiming> timings;

 private:
  VirtualClock& clock_;
  std::vector<std::int64_t> compute_ns_;
};

LoopConfig config_1ms() {
  LoopConfig c;
  c.period_ns = 1 * kMs;
  c.guard_warmup_cycles = 0;
  return c;
}

TEST(CyclicLoop, DeadlinesLieOnTheGridAndEachCycleIsTimed) {
  VirtualClock clock(kT0);
  CyclicLoop loop(clock, config_1ms());
  ScriptedTask task(clock, {100 * kUs});
  EXPECT_EQ(loop.run(task, 5), 5u);
  ASSERT_EQ(task.infos.size(), 5u);
  for (std::size_t k = 0; k < 5; ++k) {
    const CycleInfo& i = task.infos[k];
    EXPECT_EQ(i.cycle, k);
    EXPECT_EQ(i.deadline_ns, kT0 + static_cast<std::int64_t>(k + 1) * kMs);
    EXPECT_EQ(i.wake_ns, i.deadline_ns);
    EXPECT_EQ(i.wake_latency_ns, 0);
    EXPECT_EQ(i.period_ns, k == 0 ? 0 : kMs);
    EXPECT_EQ(i.missed_before, 0u);
    EXPECT_EQ(task.timings[k].compute_ns, 100 * kUs);
    EXPECT_EQ(task.timings[k].end_ns, i.deadline_ns + 100 * kUs);
    EXPECT_EQ(task.timings[k].missed, 0u);
    EXPECT_EQ(task.timings[k].next_deadline_ns, i.deadline_ns + kMs);
  }
  EXPECT_EQ(clock.now_ns(), kT0 + 5 * kMs + 100 * kUs);
  EXPECT_EQ(loop.cycles(), 5u);
  EXPECT_EQ(loop.overruns(), 0u);
  EXPECT_EQ(loop.wake_latency().count(), 5u);
  EXPECT_EQ(loop.compute().count(), 5u);
  EXPECT_EQ(loop.compute().max_ns(), 100 * kUs);
  EXPECT_EQ(loop.period().count(), 4u);  // no period before the first wake
  EXPECT_EQ(loop.period().min_ns(), kMs);
}

TEST(CyclicLoop, WakeLatencyIsMeasuredAndDoesNotShiftTheGrid) {
  VirtualClock clock(kT0);
  clock.set_wake_latency_ns(37 * kUs);
  CyclicLoop loop(clock, config_1ms());
  ScriptedTask task(clock, {200 * kUs});
  loop.run(task, 4);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(task.infos[k].deadline_ns, kT0 + static_cast<std::int64_t>(k + 1) * kMs);
    EXPECT_EQ(task.infos[k].wake_latency_ns, 37 * kUs);
    EXPECT_EQ(task.timings[k].compute_ns, 200 * kUs);
  }
  EXPECT_EQ(loop.wake_latency().min_ns(), 37 * kUs);
  EXPECT_EQ(loop.wake_latency().max_ns(), 37 * kUs);
  EXPECT_EQ(loop.wake_latency().percentile_ns(0.99), 37 * kUs);
}

TEST(CyclicLoop, OverrunSkipsMissedDeadlinesAndKeepsThePhase) {
  VirtualClock clock(kT0);
  CyclicLoop loop(clock, config_1ms());
  // Cycle 2, due at +3 ms, computes 2.5 periods and ends at +5.5 ms: the deadlines at +4
  // and +5 ms are skipped and cycle 3 waits for +6 ms, still on the grid.
  ScriptedTask task(clock, {100 * kUs, 100 * kUs, 2500 * kUs, 100 * kUs});
  loop.run(task, 5);
  ASSERT_EQ(task.infos.size(), 5u);
  EXPECT_EQ(task.timings[2].missed, 2u);
  EXPECT_EQ(task.timings[2].next_deadline_ns, kT0 + 6 * kMs);
  EXPECT_EQ(task.infos[3].deadline_ns, kT0 + 6 * kMs);
  EXPECT_EQ(task.infos[3].missed_before, 2u);
  EXPECT_EQ(task.infos[3].wake_latency_ns, 0);
  EXPECT_EQ(task.infos[3].period_ns, 3 * kMs);
  EXPECT_EQ(task.infos[4].deadline_ns, kT0 + 7 * kMs);
  EXPECT_EQ(task.infos[4].missed_before, 0u);
  EXPECT_EQ(loop.overruns(), 1u);
  EXPECT_EQ(loop.missed_cycles(), 2u);
  EXPECT_EQ(loop.compute().max_ns(), 2500 * kUs);

  OverrunEvent e;
  ASSERT_TRUE(loop.pop_overrun(e));
  EXPECT_EQ(e.cycle, 2u);
  EXPECT_EQ(e.deadline_ns, kT0 + 3 * kMs);
  EXPECT_EQ(e.end_ns, kT0 + 3 * kMs + 2500 * kUs);
  EXPECT_EQ(e.compute_ns, 2500 * kUs);
  EXPECT_EQ(e.missed, 2u);
  EXPECT_FALSE(loop.pop_overrun(e));
}

TEST(CyclicLoop, EndingExactlyAtTheNextDeadlineIsNotAnOverrun) {
  VirtualClock clock(kT0);
  CyclicLoop loop(clock, config_1ms());
  ScriptedTask task(clock, {1 * kMs, 1 * kMs + 1, 100 * kUs});
  loop.run(task, 3);
  EXPECT_EQ(task.timings[0].missed, 0u);
  EXPECT_EQ(task.infos[1].deadline_ns, kT0 + 2 * kMs);
  EXPECT_EQ(task.timings[1].missed, 1u);  // one nanosecond late
  EXPECT_EQ(task.infos[2].deadline_ns, kT0 + 4 * kMs);
  EXPECT_EQ(loop.overruns(), 1u);
  EXPECT_EQ(loop.missed_cycles(), 1u);
}

TEST(CyclicLoop, LateWakeUpPastTheNextDeadlineIsAnOverrun) {
  VirtualClock clock(kT0);
  clock.set_wake_latency_ns(1500 * kUs);  // the scheduler woke us 1.5 periods late
  CyclicLoop loop(clock, config_1ms());
  ScriptedTask task(clock, {10 * kUs});
  loop.run(task, 2);
  EXPECT_EQ(task.infos[0].wake_latency_ns, 1500 * kUs);
  EXPECT_EQ(task.timings[0].missed, 1u);
  EXPECT_EQ(task.infos[1].deadline_ns, kT0 + 3 * kMs);
}

TEST(CyclicLoop, TellsTheSupervisorWhichFaultsOnConsecutiveOverruns) {
  VirtualClock clock(kT0);
  CyclicLoop loop(clock, config_1ms());
  SupervisorConfig sc;
  sc.overrun_fault_consecutive = 3;
  Supervisor supervisor(sc);
  supervisor.mark_ready(clock.now_ns());
  loop.attach_supervisor(&supervisor);
  ScriptedTask task(clock, {100 * kUs, 1500 * kUs, 1500 * kUs, 100 * kUs, 1500 * kUs, 1500 * kUs,
                            1500 * kUs, 100 * kUs});
  loop.run(task, 4);
  EXPECT_EQ(supervisor.overruns(), 2u);
  EXPECT_EQ(supervisor.state(), SupervisorState::kReady);
  loop.run(task, 4);
  EXPECT_EQ(supervisor.overruns(), 5u);
  EXPECT_EQ(supervisor.state(), SupervisorState::kFault);
  Transition t;
  ASSERT_TRUE(supervisor.pop_transition(t));  // READY
  ASSERT_TRUE(supervisor.pop_transition(t));
  EXPECT_EQ(t.reason, Reason::kOverrunConsecutive);
  EXPECT_EQ(t.detail, 3);
}

TEST(CyclicLoop, StopRequestEndsTheRunAfterTheCurrentCycle) {
  VirtualClock clock(kT0);
  CyclicLoop loop(clock, config_1ms());
  struct StopAtThree final : CycleTask {
    CyclicLoop* loop = nullptr;
    int seen = 0;
    void on_cycle(const CycleInfo& info) noexcept override {
      ++seen;
      if (info.cycle == 2) loop->request_stop();
    }
  } task;
  task.loop = &loop;
  EXPECT_EQ(loop.run(task), 3u);  // no cycle limit: only the stop ends it
  EXPECT_EQ(task.seen, 3);
}

TEST(CyclicLoop, ArmsTheGuardAfterWarmUpOnTheLoopThread) {
  VirtualClock clock(kT0);
  LoopConfig c = config_1ms();
  c.guard_warmup_cycles = 3;
  CyclicLoop loop(clock, c);
  AllocGuard guard;
  loop.attach_guard(&guard);
  struct AllocatesInCycles1And5 final : CycleTask {
    void on_cycle(const CycleInfo& info) noexcept override {
      if (info.cycle == 1 || info.cycle == 5) {
        void* (*volatile do_malloc)(std::size_t) = std::malloc;
        std::free(do_malloc(64));
      }
    }
  } task;
  loop.run(task, 8);
  // Cycle 1 is warm-up (not counted); cycle 5 is caught.
  EXPECT_EQ(guard.counts().allocations(), 1u);
  // Disarmed when run() returned.
  void* (*volatile do_malloc)(std::size_t) = std::malloc;
  std::free(do_malloc(64));
  EXPECT_EQ(guard.counts().allocations(), 1u);
}

TEST(CyclicLoop, SamplesPageFaultsWhileRunning) {
  VirtualClock clock(kT0);
  LoopConfig c = config_1ms();
  c.guard_warmup_cycles = 2;
  c.guard_checkpoint_ns = 2 * kMs;
  CyclicLoop loop(clock, c);
  AllocGuard guard;
  loop.attach_guard(&guard);
  struct TouchesFreshPages final : CycleTask {
    AllocGuard* guard = nullptr;
    std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
    void* area = nullptr;
    std::uint64_t seen_at_cycle_8 = 0;
    void on_cycle(const CycleInfo& info) noexcept override {
      if (info.cycle == 3) {
        auto* bytes = static_cast<volatile unsigned char*>(area);
        for (std::size_t i = 0; i < 32; ++i) bytes[i * page] = 1;
      }
      if (info.cycle == 8) seen_at_cycle_8 = guard->page_faults().minor;
    }
  } task;
  task.guard = &guard;
  ::munlockall();  // fresh pages must fault on first touch
  task.area =
      ::mmap(nullptr, 32 * task.page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  ASSERT_NE(task.area, MAP_FAILED);
  loop.run(task, 10);
  ::munmap(task.area, 32 * task.page);
  // Known before the run ended: a checkpoint at a cycle's end brought the count up.
  EXPECT_GE(task.seen_at_cycle_8, 32u);
}

TEST(CyclicLoop, RejectsBadConfig) {
  VirtualClock clock;
  LoopConfig c;
  c.period_ns = 0;
  EXPECT_THROW(CyclicLoop(clock, c), std::invalid_argument);
  c = LoopConfig{};
  c.compute_bin_ns = -1;
  EXPECT_THROW(CyclicLoop(clock, c), std::invalid_argument);
}

TEST(OverrunReporter, FirstAtOnceThenAtMostOneSummaryPerInterval) {
  OverrunReporter r(1 * kNsPerS);
  EXPECT_FALSE(r.take_line(0).has_value());  // nothing to say
  r.add({10, 0, 0, 1200 * kUs, 1});
  auto line = r.take_line(0);
  ASSERT_TRUE(line.has_value());
  EXPECT_EQ(*line, "rtms: overrun at cycle 10: compute 1200.0 us, 1 cycle(s) skipped");
  r.add({20, 0, 0, 1500 * kUs, 1});
  r.add({21, 0, 0, 3100 * kUs, 3});
  EXPECT_FALSE(r.take_line(500 * kMs).has_value());  // rate-limited
  EXPECT_FALSE(r.take_line(999 * kMs).has_value());
  line = r.take_line(1000 * kMs);
  ASSERT_TRUE(line.has_value());
  EXPECT_EQ(*line, "rtms: 2 overruns since cycle 20: worst compute 3100.0 us, 4 cycle(s) skipped");
  EXPECT_FALSE(r.take_line(5000 * kMs).has_value());  // all reported
  EXPECT_EQ(r.lines(), 2u);
  EXPECT_EQ(r.events(), 3u);
}

TEST(OverrunReporter, PollDrainsTheLoop) {
  VirtualClock clock(kT0);
  CyclicLoop loop(clock, config_1ms());
  ScriptedTask task(clock, {1500 * kUs, 1500 * kUs, 100 * kUs});
  loop.run(task, 3);
  OverrunReporter r;
  const auto line = r.poll(loop, clock.now_ns());
  ASSERT_TRUE(line.has_value());
  EXPECT_EQ(*line, "rtms: 2 overruns since cycle 0: worst compute 1500.0 us, 2 cycle(s) skipped");
}

}  // namespace
}  // namespace rtms::rt
