#include "rtms/rt/timing_histogram.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rtms::rt {

namespace {
constexpr std::int64_t kNoMin = std::numeric_limits<std::int64_t>::max();
constexpr std::int64_t kNoMax = std::numeric_limits<std::int64_t>::min();
}  // namespace

TimingHistogram::TimingHistogram(std::int64_t max_ns, std::int64_t bin_ns)
    : bin_ns_(bin_ns), bins_count_(0), min_ns_(kNoMin), max_ns_seen_(kNoMax) {
  if (bin_ns <= 0 || max_ns <= 0) {
    throw std::invalid_argument("TimingHistogram: max_ns (" + std::to_string(max_ns) +
                                ") and bin_ns (" + std::to_string(bin_ns) + ") must be > 0");
  }
  // Round the range up to whole bins, so max_ns itself is always inside or at the edge.
  bins_count_ = static_cast<std::size_t>((max_ns + bin_ns - 1) / bin_ns);
  // Value-initialised: every bin is written here, so a locked heap has no untouched page
  // left for the rt thread to fault in.
  bins_ = std::make_unique<Counter[]>(bins_count_);
}

void TimingHistogram::reset() noexcept {
  for (std::size_t i = 0; i < bins_count_; ++i) bins_[i].store(0, std::memory_order_relaxed);
  overflow_.store(0, std::memory_order_relaxed);
  count_.store(0, std::memory_order_relaxed);
  sum_ns_.store(0, std::memory_order_relaxed);
  min_ns_.store(kNoMin, std::memory_order_relaxed);
  max_ns_seen_.store(kNoMax, std::memory_order_relaxed);
  last_ns_.store(0, std::memory_order_relaxed);
}

std::int64_t TimingHistogram::min_ns() const noexcept {
  return count() == 0 ? 0 : min_ns_.load(std::memory_order_relaxed);
}

std::int64_t TimingHistogram::max_ns() const noexcept {
  return count() == 0 ? 0 : max_ns_seen_.load(std::memory_order_relaxed);
}

double TimingHistogram::avg_ns() const noexcept {
  const std::uint64_t n = count();
  return n == 0 ? 0.0
                : static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) /
                      static_cast<double>(n);
}

std::int64_t TimingHistogram::percentile_ns(double p) const noexcept {
  const std::uint64_t n = count();
  if (n == 0) return 0;
  if (!(p > 0.0)) p = 0.0;  // also maps NaN to 0
  if (p > 1.0) p = 1.0;
  // Rank of the sample, 1-based: ceil(p·n), at least 1. The small offset keeps a product
  // that should be whole (0.999 · 1000) from rounding up past it in binary.
  auto rank = static_cast<std::uint64_t>(std::ceil(p * static_cast<double>(n) - 1e-9));
  if (rank == 0) rank = 1;
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < bins_count_; ++i) {
    seen += load(bins_[i]);
    if (seen >= rank) return static_cast<std::int64_t>(i) * bin_ns_;
  }
  return max_ns();
}

}  // namespace rtms::rt
