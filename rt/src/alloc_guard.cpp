#include "rtms/rt/alloc_guard.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <new>

namespace rtms::rt {
namespace {

// Initial-exec TLS in the executable's static block: reading it never allocates, so
// the hooks cannot recurse into malloc.
thread_local AllocGuard* t_guard __attribute__((tls_model("initial-exec"))) = nullptr;

}  // namespace

AllocGuard::~AllocGuard() {
  if (t_guard == this) t_guard = nullptr;
}

PageFaults thread_page_faults() noexcept {
  rusage usage{};
  if (::getrusage(RUSAGE_THREAD, &usage) != 0) return {};
  return {static_cast<std::uint64_t>(usage.ru_minflt), static_cast<std::uint64_t>(usage.ru_majflt)};
}

void AllocGuard::arm() noexcept {
  // Earlier windows since reset() stay counted; the new one starts from here.
  minor_before_.store(minor_before_.load(std::memory_order_relaxed) +
                          minor_faults_.exchange(0, std::memory_order_relaxed),
                      std::memory_order_relaxed);
  major_before_.store(major_before_.load(std::memory_order_relaxed) +
                          major_faults_.exchange(0, std::memory_order_relaxed),
                      std::memory_order_relaxed);
  fault_base_ = thread_page_faults();
  t_guard = this;
}

void AllocGuard::disarm() noexcept {
  if (t_guard != this) return;
  t_guard = nullptr;
  sample_faults();
}

void AllocGuard::checkpoint() noexcept {
  if (t_guard == this) sample_faults();
}

void AllocGuard::sample_faults() noexcept {
  const PageFaults now = thread_page_faults();
  minor_faults_.store(now.minor - fault_base_.minor, std::memory_order_relaxed);
  major_faults_.store(now.major - fault_base_.major, std::memory_order_relaxed);
}

void AllocGuard::reset() noexcept {
  for (auto& c : counts_) c.store(0, std::memory_order_relaxed);
  minor_faults_.store(0, std::memory_order_relaxed);
  major_faults_.store(0, std::memory_order_relaxed);
  minor_before_.store(0, std::memory_order_relaxed);
  major_before_.store(0, std::memory_order_relaxed);
}

PageFaults AllocGuard::page_faults() const noexcept {
  return {
      minor_before_.load(std::memory_order_relaxed) + minor_faults_.load(std::memory_order_relaxed),
      major_before_.load(std::memory_order_relaxed) +
          major_faults_.load(std::memory_order_relaxed)};
}

AllocCounts AllocGuard::counts() const noexcept {
  auto get = [this](AllocKind k) {
    return counts_[static_cast<int>(k)].load(std::memory_order_relaxed);
  };
  return {get(AllocKind::kMalloc), get(AllocKind::kCalloc), get(AllocKind::kRealloc),
          get(AllocKind::kFree),   get(AllocKind::kNew),    get(AllocKind::kDelete)};
}

void AllocGuard::note(AllocKind kind) noexcept {
  auto& c = counts_[static_cast<int>(kind)];
  c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  const bool allocation = kind != AllocKind::kFree && kind != AllocKind::kDelete;
  if (allocation && abort_on_alloc_.load(std::memory_order_relaxed)) {
    static constexpr char kMsg[] =
        "rtms: heap allocation on a thread with an armed allocation guard (--abort-on-alloc)\n";
    (void)!::write(STDERR_FILENO, kMsg, sizeof kMsg - 1);
    std::abort();
  }
}

bool AllocGuard::hooks_active() noexcept {
  AllocGuard probe;
  AllocGuard* const previous = t_guard;
  t_guard = &probe;
  // Through volatile function pointers, so the compiler cannot elide the pair.
  void* (*volatile do_malloc)(std::size_t) = std::malloc;
  void (*volatile do_free)(void*) = std::free;
  do_free(do_malloc(16));
  t_guard = previous;
  return probe.counts().malloc_calls + probe.counts().new_calls > 0;
}

}  // namespace rtms::rt

namespace {
inline void note(rtms::rt::AllocKind kind) noexcept {
  if (rtms::rt::AllocGuard* g = rtms::rt::t_guard) g->note(kind);
}
}  // namespace

#if defined(RTMS_SANITIZED)
// The sanitizer owns malloc; its hooks see every allocation (malloc, calloc, realloc
// and new all arrive as "malloc") and every release.
extern "C" {
void __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, size_t),
                                               void (*free_hook)(const volatile void*));
}
namespace {
void on_malloc(const volatile void*, size_t) { note(rtms::rt::AllocKind::kMalloc); }
void on_free(const volatile void* p) {
  if (p != nullptr) note(rtms::rt::AllocKind::kFree);
}
[[maybe_unused]] const int kHooksInstalled = [] {
  __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
  return 0;
}();
}  // namespace
#else
// glibc's own entry points; the interposed functions count, then forward to them.
extern "C" {
void* __libc_malloc(size_t size);
void* __libc_calloc(size_t n, size_t size);
void* __libc_realloc(void* p, size_t size);
void* __libc_memalign(size_t alignment, size_t size);
void __libc_free(void* p);

void* malloc(size_t size) {
  note(rtms::rt::AllocKind::kMalloc);
  return __libc_malloc(size);
}
void* calloc(size_t n, size_t size) {
  note(rtms::rt::AllocKind::kCalloc);
  return __libc_calloc(n, size);
}
void* realloc(void* p, size_t size) {
  note(rtms::rt::AllocKind::kRealloc);
  return __libc_realloc(p, size);
}
void free(void* p) {
  if (p != nullptr) note(rtms::rt::AllocKind::kFree);
  __libc_free(p);
}
void* memalign(size_t alignment, size_t size) {
  note(rtms::rt::AllocKind::kMalloc);
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(size_t alignment, size_t size) {
  note(rtms::rt::AllocKind::kMalloc);
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, size_t alignment, size_t size) {
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
  note(rtms::rt::AllocKind::kMalloc);
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
}  // extern "C"

namespace {
void* new_impl(std::size_t size) {
  note(rtms::rt::AllocKind::kNew);
  if (void* p = __libc_malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* new_aligned_impl(std::size_t size, std::align_val_t al) {
  note(rtms::rt::AllocKind::kNew);
  if (void* p = __libc_memalign(static_cast<std::size_t>(al), size ? size : 1)) return p;
  throw std::bad_alloc();
}
void delete_impl(void* p) noexcept {
  if (p == nullptr) return;
  note(rtms::rt::AllocKind::kDelete);
  __libc_free(p);
}
}  // namespace

void* operator new(std::size_t size) { return new_impl(size); }
void* operator new[](std::size_t size) { return new_impl(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return new_impl(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return new_impl(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t size, std::align_val_t al) { return new_aligned_impl(size, al); }
void* operator new[](std::size_t size, std::align_val_t al) { return new_aligned_impl(size, al); }
void operator delete(void* p) noexcept { delete_impl(p); }
void operator delete[](void* p) noexcept { delete_impl(p); }
void operator delete(void* p, std::size_t) noexcept { delete_impl(p); }
void operator delete[](void* p, std::size_t) noexcept { delete_impl(p); }
void operator delete(void* p, std::align_val_t) noexcept { delete_impl(p); }
void operator delete[](void* p, std::align_val_t) noexcept { delete_impl(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { delete_impl(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { delete_impl(p); }
#endif
