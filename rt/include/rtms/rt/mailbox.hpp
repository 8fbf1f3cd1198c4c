#pragma once
// "Latest value" mailbox: one writer publishes, one reader takes the newest value.
//
// For commands and state where only the newest value matters (the master's latest
// sample, the current setpoint): the writer never waits for the reader, the reader
// never sees a torn value, and neither blocks. A value overwritten before it was read
// is counted, not queued.
//
// A triple buffer: the writer fills its back slot and swaps it with the middle slot in
// one atomic exchange that also sets a "fresh" bit; the reader swaps its front slot
// with the middle only when the bit is set. Each slot is owned by exactly one side
// between exchanges, so the copies need no further synchronisation.

#include <atomic>
#include <cstdint>
#include <type_traits>

#include "rtms/rt/spsc_ring.hpp"

namespace rtms::rt {

template <typename T>
class Mailbox {
  static_assert(std::is_trivially_copyable_v<T>,
                "Mailbox<T>: T must be trivially copyable (a fixed-size message)");
  static_assert(std::is_default_constructible_v<T>, "Mailbox<T>: T must be default-constructible");

 public:
  Mailbox() noexcept = default;
  Mailbox(const Mailbox&) = delete;
  Mailbox& operator=(const Mailbox&) = delete;

  /// Writer: makes `value` the newest. Never blocks. rt-safe.
  void publish(const T& value) noexcept {
    slots_[writer_.back].value = value;
    const std::uint32_t previous =
        middle_.exchange(writer_.back | kFresh, std::memory_order_acq_rel);
    if (previous & kFresh) {
      writer_.overwritten.store(writer_.overwritten.load(std::memory_order_relaxed) + 1,
                                std::memory_order_relaxed);
    }
    writer_.back = previous & kIndexMask;
    writer_.published.store(writer_.published.load(std::memory_order_relaxed) + 1,
                            std::memory_order_relaxed);
  }

  /// Reader: if a value was published since the last fetch, copies the newest into
  /// `out` and returns true; otherwise leaves `out` alone and returns false. rt-safe.
  bool fetch(T& out) noexcept {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    const std::uint32_t previous = middle_.exchange(reader_.front, std::memory_order_acq_rel);
    reader_.front = previous & kIndexMask;
    out = slots_[reader_.front].value;
    return true;
  }

  /// Values published so far / published values replaced before the reader took them.
  [[nodiscard]] std::uint64_t published() const noexcept {
    return writer_.published.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t overwritten() const noexcept {
    return writer_.overwritten.load(std::memory_order_relaxed);
  }

 private:
  static constexpr std::uint32_t kFresh = 4;
  static constexpr std::uint32_t kIndexMask = 3;

  struct alignas(kCacheLineBytes) Slot {
    T value{};
  };
  struct alignas(kCacheLineBytes) WriterSide {
    std::uint32_t back = 0;
    std::atomic<std::uint64_t> published{0};
    std::atomic<std::uint64_t> overwritten{0};
  };
  struct alignas(kCacheLineBytes) ReaderSide {
    std::uint32_t front = 1;
  };

  Slot slots_[3];
  WriterSide writer_;
  ReaderSide reader_;
  alignas(kCacheLineBytes) std::atomic<std::uint32_t> middle_{2};
};

}  // namespace rtms::rt
