// The allocation guard catches heap calls on the armed thread and only there.

#include "rtms/rt/alloc_guard.hpp"

#include <gtest/gtest.h>
#include <sys/mman.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace rtms::rt {
namespace {

TEST(AllocGuard, HooksAreActive) { EXPECT_TRUE(AllocGuard::hooks_active()); }

TEST(AllocGuard, CountsAllocationsOnTheArmedThread) {
  AllocGuard guard;
  guard.arm();
  auto v = std::make_unique<std::vector<int>>(100, 1);  // new for the vector, new for its buffer
  void* p = std::malloc(32);
  p = std::realloc(p, 64);
  std::free(p);
  v.reset();
  guard.disarm();
  const AllocCounts c = guard.counts();
  EXPECT_GE(c.allocations(), 4u);
  EXPECT_GE(c.total(), 7u);
#if !defined(RTMS_SANITIZED)
  EXPECT_EQ(c.new_calls, 2u);
  EXPECT_EQ(c.delete_calls, 2u);
  EXPECT_EQ(c.malloc_calls, 1u);
  EXPECT_EQ(c.realloc_calls, 1u);
  EXPECT_EQ(c.free_calls, 1u);
#endif
}

TEST(AllocGuard, DoesNotCountWhenDisarmedOrOnOtherThreads) {
  AllocGuard guard;
  std::atomic<bool> go{false};
  std::atomic<bool> done{false};
  std::thread other([&] {
    while (!go.load()) std::this_thread::yield();
    std::vector<std::string> junk(64, std::string(100, 'x'));  // another thread's heap calls
    done.store(true);
  });
  guard.arm();
  go.store(true);
  while (!done.load()) std::this_thread::yield();
  guard.disarm();
  std::vector<int> after(1000);  // disarmed: not counted
  other.join();
  EXPECT_EQ(guard.counts().total(), 0u);
}

TEST(AllocGuard, ZeroWhenTheArmedCodeDoesNotAllocate) {
  std::vector<double> buffer(1024, 0.0);
  AllocGuard guard;
  guard.arm();
  double sum = 0.0;
  for (int k = 0; k < 100'000; ++k) {
    buffer[static_cast<std::size_t>(k) & 1023u] += 1.0;
    sum += buffer[static_cast<std::size_t>(k * 7) & 1023u];
  }
  guard.disarm();
  EXPECT_GT(sum, 0.0);
  EXPECT_EQ(guard.counts().total(), 0u);
}

TEST(AllocGuard, PageFaultWindowCountsFirstTouches) {
  const auto page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  constexpr std::size_t kPages = 64;
  // A process locked with MCL_FUTURE would populate the mapping at mmap time; this test
  // needs pages that fault on first touch.
  ::munlockall();
  void* area =
      ::mmap(nullptr, kPages * page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  ASSERT_NE(area, MAP_FAILED);
  AllocGuard guard;
  guard.arm();
  auto* bytes = static_cast<volatile unsigned char*>(area);
  for (std::size_t i = 0; i < kPages; ++i) bytes[i * page] = 1;
  guard.checkpoint();
  const PageFaults mid = guard.page_faults();
  for (std::size_t i = 0; i < kPages; ++i) bytes[i * page] = 2;  // resident now: no fault
  guard.disarm();
  ::munmap(area, kPages * page);
  EXPECT_GE(mid.minor, kPages);
  EXPECT_EQ(guard.page_faults().major, 0u);
  // Re-touching resident pages adds (almost) nothing; the window keeps the first count.
  EXPECT_LT(guard.page_faults().minor, mid.minor + kPages / 2);
  guard.reset();
  EXPECT_EQ(guard.page_faults().total(), 0u);
}

TEST(AllocGuard, ThreadPageFaultsOnlyGrow) {
  const PageFaults a = thread_page_faults();
  std::vector<char> touch(1 << 20, 1);
  const PageFaults b = thread_page_faults();
  EXPECT_GE(b.minor, a.minor);
  EXPECT_GE(b.major, a.major);
  EXPECT_EQ(touch[12345], 1);
}

TEST(AllocGuardDeathTest, AbortsOnFirstAllocationWhenAsked) {
  EXPECT_DEATH(
      {
        AllocGuard guard;
        guard.set_abort_on_alloc(true);
        guard.arm();
        auto* leak = new int(3);
        (void)leak;
      },
      "heap allocation on a thread with an armed allocation guard");
}

}  // namespace
}  // namespace rtms::rt
