#pragma once
// Allocation guard: counts the heap calls a thread makes while a guard is armed on it.
//
// Linking rtms::rt interposes the process's malloc family and the replaceable
// operator new/delete (in sanitizer builds it installs the sanitizer's malloc/free
// hooks instead, since the sanitizer owns malloc there). Every heap call checks one
// thread-local pointer; a thread with no armed guard pays that check and nothing else.
//
//   AllocGuard guard;      // owned by whoever reads the counts
//   guard.arm();           // on the thread to watch (e.g. the rt thread, after warm-up)
//   ...                    // cycles
//   guard.disarm();
//   guard.counts().allocations() == 0
//
// The counters are relaxed atomics written only by the armed thread, so another thread
// may read them while it runs.
//
// Page faults: arm() also samples the thread's minor/major fault counters
// (getrusage(RUSAGE_THREAD)); checkpoint() and disarm(), called on the armed thread,
// sample them again, and page_faults() is the difference: the faults the thread took in
// the window since arm(). Sampling is one system call, so the rt loop does it at window
// edges (after warm-up, once a second, at the end), never per cycle.

#include <atomic>
#include <cstdint>

namespace rtms::rt {

struct AllocCounts {
  std::uint64_t malloc_calls = 0;  ///< malloc, and the aligned variants
  std::uint64_t calloc_calls = 0;
  std::uint64_t realloc_calls = 0;
  std::uint64_t free_calls = 0;
  std::uint64_t new_calls = 0;     ///< every replaceable operator new
  std::uint64_t delete_calls = 0;  ///< every replaceable operator delete

  /// Calls that may take memory from the heap.
  [[nodiscard]] std::uint64_t allocations() const noexcept {
    return malloc_calls + calloc_calls + realloc_calls + new_calls;
  }
  /// Every counted heap call, allocations and releases.
  [[nodiscard]] std::uint64_t total() const noexcept {
    return allocations() + free_calls + delete_calls;
  }
};

struct PageFaults {
  std::uint64_t minor = 0;  ///< served without I/O (first touch, copy-on-write, ...)
  std::uint64_t major = 0;  ///< needed I/O (swap, a file page not in the page cache)
  [[nodiscard]] std::uint64_t total() const noexcept { return minor + major; }
};

/// The calling thread's page faults since it started (getrusage(RUSAGE_THREAD)).
/// One system call; no allocation.
[[nodiscard]] PageFaults thread_page_faults() noexcept;

enum class AllocKind : int { kMalloc, kCalloc, kRealloc, kFree, kNew, kDelete };

class AllocGuard {
 public:
  AllocGuard() noexcept = default;
  ~AllocGuard();
  AllocGuard(const AllocGuard&) = delete;
  AllocGuard& operator=(const AllocGuard&) = delete;

  /// Starts counting the calling thread's heap calls into this guard and opens its
  /// page-fault window. rt-safe (one getrusage call).
  void arm() noexcept;
  /// Stops counting on the calling thread (it must be the armed thread) and closes the
  /// page-fault window. rt-safe (one getrusage call).
  void disarm() noexcept;
  /// On the armed thread: brings page_faults() up to date without closing the window.
  /// rt-safe (one getrusage call).
  void checkpoint() noexcept;
  /// With `abort_on_alloc`, the first counted allocation writes a line to stderr and
  /// aborts the process, so a debugger or core dump shows the offending call stack.
  void set_abort_on_alloc(bool abort_on_alloc) noexcept {
    abort_on_alloc_.store(abort_on_alloc, std::memory_order_relaxed);
  }
  /// Zeroes the heap and page-fault counts. Call it while the guard is disarmed.
  void reset() noexcept;
  [[nodiscard]] AllocCounts counts() const noexcept;
  /// Page faults of the armed thread between arm() and the last checkpoint()/disarm().
  [[nodiscard]] PageFaults page_faults() const noexcept;

  /// Whether the interposed hooks are active in this process (false would mean a
  /// count of zero proves nothing). A self-test allocates once on an armed guard.
  [[nodiscard]] static bool hooks_active() noexcept;

  /// Called by the hooks; not for direct use.
  void note(AllocKind kind) noexcept;

 private:
  void sample_faults() noexcept;

  std::atomic<std::uint64_t> counts_[6]{};
  std::atomic<bool> abort_on_alloc_{false};
  // Written by the armed thread only: the counters at arm() and the faults since.
  PageFaults fault_base_{};
  std::atomic<std::uint64_t> minor_faults_{0};
  std::atomic<std::uint64_t> major_faults_{0};
  std::atomic<std::uint64_t> minor_before_{0};  // faults of earlier windows since reset()
  std::atomic<std::uint64_t> major_before_{0};
};

}  // namespace rtms::rt
