#pragma once
// Allocation-free timing statistics: a histogram of fixed-width bins (1 µs by default,
// as cyclictest -h) up to a configured maximum, plus an overflow count, with exact
// min/avg/max and percentiles read from the bins.
//
// The bins are allocated once, in the constructor; record_ns() only increments. One
// thread records (the rt thread); any thread may read while it does: every field is a
// relaxed atomic that only the recording thread writes, so a reader sees each value
// whole, and a snapshot taken while recording may be off by the cycles in flight.
//
// Percentiles use the nearest-rank rule: p-th percentile = the ceil(p·n)-th smallest
// sample. The histogram returns the lower edge of the bin that sample fell into (for
// 1 µs bins, the sample's latency truncated to whole µs, as cyclictest reports it);
// if it fell into the overflow, it returns the exact maximum.

#include <atomic>
#include <cstdint>
#include <memory>

namespace rtms::rt {

class TimingHistogram {
 public:
  /// `max_ns`: values at or above it count as overflow; `bin_ns`: bin width. Both > 0.
  /// Throws std::invalid_argument otherwise (set-up code).
  explicit TimingHistogram(std::int64_t max_ns = 1'000'000, std::int64_t bin_ns = 1'000);

  /// Adds one sample. Negative values count into bin 0 (and as the minimum). rt-safe.
  void record_ns(std::int64_t value_ns) noexcept {
    const std::int64_t bin = value_ns <= 0 ? 0 : value_ns / bin_ns_;
    auto& slot = bin < static_cast<std::int64_t>(bins_count_) ? bins_[static_cast<std::size_t>(bin)]
                                                              : overflow_;
    bump(slot);
    bump(count_);
    sum_ns_.store(sum_ns_.load(std::memory_order_relaxed) + value_ns, std::memory_order_relaxed);
    if (value_ns < min_ns_.load(std::memory_order_relaxed)) {
      min_ns_.store(value_ns, std::memory_order_relaxed);
    }
    if (value_ns > max_ns_seen_.load(std::memory_order_relaxed)) {
      max_ns_seen_.store(value_ns, std::memory_order_relaxed);
    }
    last_ns_.store(value_ns, std::memory_order_relaxed);
  }

  /// Forgets every sample. Not safe while another thread records.
  void reset() noexcept;

  [[nodiscard]] std::uint64_t count() const noexcept { return load(count_); }
  [[nodiscard]] std::uint64_t overflow() const noexcept { return load(overflow_); }
  /// Smallest / largest sample in ns; 0 when there is none.
  [[nodiscard]] std::int64_t min_ns() const noexcept;
  [[nodiscard]] std::int64_t max_ns() const noexcept;
  /// The most recent sample (cyclictest's "Act").
  [[nodiscard]] std::int64_t last_ns() const noexcept {
    return last_ns_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] double avg_ns() const noexcept;
  /// Nearest-rank percentile, `p` in [0, 1] (0.99 for p99); 0 when there is no sample.
  [[nodiscard]] std::int64_t percentile_ns(double p) const noexcept;

  [[nodiscard]] std::int64_t bin_ns() const noexcept { return bin_ns_; }
  [[nodiscard]] std::int64_t range_max_ns() const noexcept {
    return bin_ns_ * static_cast<std::int64_t>(bins_count_);
  }
  [[nodiscard]] std::size_t bins() const noexcept { return bins_count_; }
  /// Samples in bin i, i.e. in [i·bin_ns, (i+1)·bin_ns).
  [[nodiscard]] std::uint64_t bin_count(std::size_t i) const noexcept {
    return i < bins_count_ ? load(bins_[i]) : 0;
  }

 private:
  using Counter = std::atomic<std::uint64_t>;
  // Single writer: a load and a store instead of a locked read-modify-write.
  static void bump(Counter& c) noexcept {
    c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }
  static std::uint64_t load(const Counter& c) noexcept { return c.load(std::memory_order_relaxed); }

  std::int64_t bin_ns_;
  std::size_t bins_count_;
  std::unique_ptr<Counter[]> bins_;
  Counter overflow_{0};
  Counter count_{0};
  std::atomic<std::int64_t> sum_ns_{0};
  std::atomic<std::int64_t> min_ns_;
  std::atomic<std::int64_t> max_ns_seen_;
  std::atomic<std::int64_t> last_ns_{0};
};

}  // namespace rtms::rt
