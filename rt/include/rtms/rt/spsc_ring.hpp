#pragma once
// Bounded single-producer single-consumer ring, lock-free and wait-free on both sides.
//
// One thread calls try_push, one other thread calls try_pop; neither ever blocks or
// allocates. A push into a full ring fails and is counted as a drop: the rt thread
// would rather lose a telemetry row than wait for a disk.
//
// Layout (after rigtorp/SPSCQueue): the producer's index, the consumer's index and each
// side's cached copy of the other's index live on their own cache lines, so in the
// steady state each side touches the other's line only when its cached copy says the
// ring looks full (producer) or empty (consumer). Indices run freely (they never wrap
// in practice: 2^64 items) and are masked into the power-of-two slot array, which lets
// every slot be used.
//
//   SpscRing<Sample, 1024> ring;     // fixed size: capacity is a template parameter
//   producer: ring.try_push(s);      // false (and one more drop) when full
//   consumer: while (ring.try_pop(s)) use(s);
//
// Big rings (telemetry) are large objects; allocate them once at set-up (make_unique).

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace rtms::rt {

/// Cache line size the layout pads to (x86-64 and most ARMv8 cores). A constant, not
/// std::hardware_destructive_interference_size, whose value may differ between
/// compilers and translation units of one program.
inline constexpr std::size_t kCacheLineBytes = 64;

template <typename T, std::size_t Capacity>
class SpscRing {
  static_assert(std::is_trivially_copyable_v<T>,
                "SpscRing<T>: T must be trivially copyable (a fixed-size message)");
  static_assert(std::is_default_constructible_v<T>, "SpscRing<T>: T must be default-constructible");
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0,
                "SpscRing: Capacity must be a power of two, at least 2");

 public:
  using value_type = T;
  static constexpr std::size_t kCapacity = Capacity;

  SpscRing() noexcept = default;
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  /// Producer: copies `value` in; false, and counted as a drop, when full. rt-safe.
  bool try_push(const T& value) noexcept {
    const std::uint64_t head = head_.load(std::memory_order_relaxed);
    if (head - producer_.cached_tail == Capacity) {
      producer_.cached_tail = tail_.load(std::memory_order_acquire);
      if (head - producer_.cached_tail == Capacity) {
        producer_.drops.store(producer_.drops.load(std::memory_order_relaxed) + 1,
                              std::memory_order_relaxed);
        return false;
      }
    }
    slots_[head & kMask] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  /// Consumer: moves the oldest item into `out`; false when empty. rt-safe.
  bool try_pop(T& out) noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == consumer_.cached_head) {
      consumer_.cached_head = head_.load(std::memory_order_acquire);
      if (tail == consumer_.cached_head) return false;
    }
    out = slots_[tail & kMask];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  /// Items in the ring now; exact only on a quiet ring, a hint otherwise. Any thread.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_acquire);
    const std::uint64_t head = head_.load(std::memory_order_acquire);
    return static_cast<std::size_t>(head - tail);
  }
  [[nodiscard]] bool empty_approx() const noexcept { return size_approx() == 0; }
  /// Pushes refused because the ring was full. Any thread.
  [[nodiscard]] std::uint64_t drops() const noexcept {
    return producer_.drops.load(std::memory_order_relaxed);
  }
  /// Items pushed so far. Any thread.
  [[nodiscard]] std::uint64_t pushed() const noexcept {
    return head_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] static constexpr std::size_t capacity() noexcept { return Capacity; }

 private:
  static constexpr std::uint64_t kMask = Capacity - 1;

  struct alignas(kCacheLineBytes) ProducerSide {
    std::uint64_t cached_tail = 0;
    std::atomic<std::uint64_t> drops{0};
  };
  struct alignas(kCacheLineBytes) ConsumerSide {
    std::uint64_t cached_head = 0;
  };

  alignas(kCacheLineBytes) std::atomic<std::uint64_t> head_{0};  // written by the producer
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> tail_{0};  // written by the consumer
  ProducerSide producer_;
  ConsumerSide consumer_;
  alignas(kCacheLineBytes) std::array<T, Capacity> slots_{};

  static_assert(std::atomic<std::uint64_t>::is_always_lock_free,
                "SpscRing needs lock-free 64-bit atomics");
  static_assert(sizeof(ProducerSide) == kCacheLineBytes && sizeof(ConsumerSide) == kCacheLineBytes,
                "each side's cached index fills exactly one cache line");

 public:
  // For the layout test (the class is not standard-layout, so offsetof cannot check
  // that the indices sit on distinct cache lines at compile time).
  [[nodiscard]] const void* head_address() const noexcept { return &head_; }
  [[nodiscard]] const void* tail_address() const noexcept { return &tail_; }
  [[nodiscard]] const void* producer_cache_address() const noexcept { return &producer_; }
  [[nodiscard]] const void* consumer_cache_address() const noexcept { return &consumer_; }
  [[nodiscard]] const void* slots_address() const noexcept { return &slots_; }
};

}  // namespace rtms::rt
