// The real loop on the real clock, in the rt thread with the RT set-up applied: after
// warm-up, thousands of cycles of a workload that uses the rt pieces the executive uses
// (mailbox in, ring out, supervisor, telemetry) make no heap call and take no page
// fault. The twins below show the same harness catches an allocation and a fault.
// No timing is asserted: the machine is shared.

#include <gtest/gtest.h>
#include <sys/mman.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <thread>

#include "rtms/rt/alloc_guard.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/rt/cyclic_loop.hpp"
#include "rtms/rt/mailbox.hpp"
#include "rtms/rt/rt_setup.hpp"
#include "rtms/rt/spsc_ring.hpp"
#include "rtms/rt/supervisor.hpp"
#include "rtms/rt/telemetry.hpp"

namespace rtms::rt {
namespace {

// TSan keeps a per-thread trace of memory events and maps fresh trace pages as the
// thread runs, so under TSan the rt thread takes page faults that are the sanitizer's
// own; the zero-fault check is made in the plain and ASan builds.
#if defined(__SANITIZE_THREAD__)
constexpr bool kThreadSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
constexpr bool kThreadSanitizer = true;
#else
constexpr bool kThreadSanitizer = false;
#endif
#else
constexpr bool kThreadSanitizer = false;
#endif

constexpr std::uint64_t kWarmupCycles = 500;
constexpr std::uint64_t kMeasuredCycles = 5'000;

struct Command {
  std::uint64_t seq = 0;
  std::int64_t t_ns = 0;
  std::array<double, 6> q_rad{};
};

struct Feedback {
  std::uint64_t cycle = 0;
  std::array<double, 3> force_n{};
};

// What one cycle of the executive does with the rt pieces, with arithmetic standing in
// for the control step: take the newest command, compute, publish, account.
class ExecutiveLikeTask : public CycleTask {
 public:
  ExecutiveLikeTask(Clock& clock, Mailbox<Command>& in, SpscRing<Feedback, 1024>& out,
                    Supervisor& supervisor, Telemetry<CycleRecord>& telemetry)
      : clock_(clock), in_(in), out_(out), supervisor_(supervisor), telemetry_(telemetry) {}

  void on_cycle(const CycleInfo& info) noexcept override {
    Command c;
    if (in_.fetch(c)) {
      command_ = c;
      supervisor_.note_input(c.t_ns);
    }
    supervisor_.update(info.wake_ns);
    Feedback f;
    f.cycle = info.cycle;
    for (std::size_t i = 0; i < 3; ++i) {
      state_[i] = 0.99 * state_[i] + 0.01 * std::sin(command_.q_rad[i] + command_.q_rad[i + 3]);
      f.force_n[i] = std::clamp(3.0 * state_[i], -3.3, 3.3);
    }
    (void)out_.try_push(f);
    extra(info);
  }
  void after_cycle(const CycleTiming& t) noexcept override {
    (void)telemetry_.offer(CycleRecord::from(t, supervisor_.state()));
  }

 protected:
  virtual void extra(const CycleInfo&) noexcept {}
  Clock& clock_;

 private:
  Mailbox<Command>& in_;
  SpscRing<Feedback, 1024>& out_;
  Supervisor& supervisor_;
  Telemetry<CycleRecord>& telemetry_;
  Command command_{};
  std::array<double, 3> state_{};
};

struct Outcome {
  std::uint64_t cycles = 0;
  AllocCounts allocs;
  PageFaults faults;
  std::uint64_t overruns = 0;
  RtReport rt;
};

// Runs `Task` (an ExecutiveLikeTask) with the whole set-up: RT process and thread, a
// feeder thread publishing commands, a consumer draining feedback, the telemetry writer.
template <typename Task, typename... Extra>
Outcome run_real_loop(Extra&&... extra) {
  RtConfig rc;
  rc.priority = 80;
  rc.prefault_heap_bytes = 16 << 20;
  rc.require_rt = false;  // CI without privileges still proves the counts
  const RtProcess process(rc);

  RealClock clock;
  LoopConfig lc;
  lc.period_ns = 250 * kNsPerUs;  // 4 kHz keeps the test short; the code path is the same
  lc.guard_warmup_cycles = kWarmupCycles;
  CyclicLoop loop(clock, lc);
  Supervisor supervisor;
  supervisor.mark_ready(clock.now_ns());
  supervisor.note_input(clock.now_ns());
  supervisor.start(clock.now_ns());
  loop.attach_supervisor(&supervisor);
  AllocGuard guard;
  loop.attach_guard(&guard);

  auto in = std::make_unique<Mailbox<Command>>();
  auto out = std::make_unique<SpscRing<Feedback, 1024>>();
  Telemetry<CycleRecord> telemetry;
  std::FILE* sink = std::tmpfile();
  telemetry.start(sink, true);

  std::atomic<bool> stop{false};
  std::thread feeder([&] {
    Command c;
    while (!stop.load(std::memory_order_relaxed)) {
      ++c.seq;
      c.t_ns = clock.now_ns();
      for (std::size_t i = 0; i < 6; ++i) c.q_rad[i] = 0.001 * static_cast<double>(c.seq + i);
      in->publish(c);
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  });
  std::thread consumer([&] {
    Feedback f;
    while (!stop.load(std::memory_order_relaxed)) {
      while (out->try_pop(f)) {
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });

  Task task(clock, *in, *out, supervisor, telemetry, std::forward<Extra>(extra)...);
  RtThread rt;
  rt.start(rc, [&] { loop.run(task, kWarmupCycles + kMeasuredCycles); });
  rt.join();
  stop = true;
  feeder.join();
  consumer.join();
  telemetry.stop();

  Outcome o;
  o.cycles = loop.cycles();
  o.allocs = guard.counts();
  o.faults = guard.page_faults();
  o.overruns = loop.overruns();
  o.rt = process.report();
  o.rt.append(rt.report());
  return o;
}

TEST(RealLoop, NoAllocationAndNoPageFaultAfterWarmUp) {
  const Outcome o = run_real_loop<ExecutiveLikeTask>();
  RecordProperty("rt_setup", o.rt.to_string());
  RecordProperty("overruns", std::to_string(o.overruns));
  ASSERT_TRUE(AllocGuard::hooks_active());
  EXPECT_EQ(o.cycles, kWarmupCycles + kMeasuredCycles);
  EXPECT_EQ(o.allocs.total(), 0u);
  RecordProperty("minor_faults", std::to_string(o.faults.minor));
  if (!kThreadSanitizer) {
    EXPECT_EQ(o.faults.minor, 0u) << o.rt.to_string();
    EXPECT_EQ(o.faults.major, 0u);
  }
}

// Allocates once, in the first measured cycle.
class AllocatingTask final : public ExecutiveLikeTask {
 public:
  using ExecutiveLikeTask::ExecutiveLikeTask;

 private:
  void extra(const CycleInfo& info) noexcept override {
    if (info.cycle == kWarmupCycles) {
      void* (*volatile do_malloc)(std::size_t) = std::malloc;
      std::free(do_malloc(128));
    }
  }
};

TEST(RealLoop, TheGuardCatchesAnAllocationInTheLoop) {
  const Outcome o = run_real_loop<AllocatingTask>();
  EXPECT_EQ(o.allocs.allocations(), 1u);
}

// Touches pages that are not resident, in the first measured cycle.
class FaultingTask final : public ExecutiveLikeTask {
 public:
  FaultingTask(Clock& clock, Mailbox<Command>& in, SpscRing<Feedback, 1024>& out,
               Supervisor& supervisor, Telemetry<CycleRecord>& telemetry)
      : ExecutiveLikeTask(clock, in, out, supervisor, telemetry),
        page_(static_cast<std::size_t>(::sysconf(_SC_PAGESIZE))) {
    area_ =
        ::mmap(nullptr, kPages * page_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    // Under mlockall(MCL_FUTURE) the mapping arrives locked and populated: unlock it and
    // drop its pages so the first touch faults.
    ::munlock(area_, kPages * page_);
    ::madvise(area_, kPages * page_, MADV_DONTNEED);
  }
  ~FaultingTask() override { ::munmap(area_, kPages * page_); }
  FaultingTask(const FaultingTask&) = delete;
  FaultingTask& operator=(const FaultingTask&) = delete;

  static constexpr std::size_t kPages = 16;

 private:
  void extra(const CycleInfo& info) noexcept override {
    if (info.cycle != kWarmupCycles) return;
    auto* bytes = static_cast<volatile unsigned char*>(area_);
    for (std::size_t i = 0; i < kPages; ++i) bytes[i * page_] = 1;
  }
  std::size_t page_;
  void* area_ = nullptr;
};

TEST(RealLoop, TheGuardCatchesPageFaultsInTheLoop) {
  const Outcome o = run_real_loop<FaultingTask>();
  ASSERT_NE(o.faults.minor, 0u);
  EXPECT_GE(o.faults.minor, FaultingTask::kPages);
  EXPECT_EQ(o.allocs.total(), 0u);
}

}  // namespace
}  // namespace rtms::rt
