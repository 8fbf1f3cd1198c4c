// Histogram statistics against a brute-force computation over the same samples.

#include "rtms/rt/timing_histogram.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

namespace rtms::rt {
namespace {

// The nearest-rank percentile of the samples, truncated to the bin's lower edge, or the
// exact maximum when that sample is beyond the histogram's range.
std::int64_t brute_percentile(std::vector<std::int64_t> v, double p, std::int64_t bin_ns,
                              std::int64_t range_ns) {
  std::sort(v.begin(), v.end());
  auto rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()) - 1e-9));
  rank = std::clamp<std::size_t>(rank, 1, v.size());
  const std::int64_t x = v[rank - 1];
  if (x >= range_ns) return v.back();
  return x <= 0 ? 0 : x / bin_ns * bin_ns;
}

TEST(TimingHistogram, EmptyReportsZeros) {
  const TimingHistogram h(1'000'000);
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.min_ns(), 0);
  EXPECT_EQ(h.max_ns(), 0);
  EXPECT_EQ(h.avg_ns(), 0.0);
  EXPECT_EQ(h.percentile_ns(0.99), 0);
}

TEST(TimingHistogram, RejectsBadRanges) {
  EXPECT_THROW(TimingHistogram(0), std::invalid_argument);
  EXPECT_THROW(TimingHistogram(1000, 0), std::invalid_argument);
  EXPECT_THROW(TimingHistogram(1000, -5), std::invalid_argument);
}

TEST(TimingHistogram, BinsAreOneMicrosecondByDefault) {
  TimingHistogram h(100'000);  // 100 µs
  EXPECT_EQ(h.bins(), 100u);
  h.record_ns(999);      // [0, 1) µs
  h.record_ns(1'000);    // [1, 2) µs
  h.record_ns(1'999);    // [1, 2) µs
  h.record_ns(99'999);   // last bin
  h.record_ns(100'000);  // overflow
  h.record_ns(-50);      // negative: bin 0, but the true minimum
  EXPECT_EQ(h.bin_count(0), 2u);
  EXPECT_EQ(h.bin_count(1), 2u);
  EXPECT_EQ(h.bin_count(99), 1u);
  EXPECT_EQ(h.overflow(), 1u);
  EXPECT_EQ(h.count(), 6u);
  EXPECT_EQ(h.min_ns(), -50);
  EXPECT_EQ(h.max_ns(), 100'000);
  EXPECT_EQ(h.last_ns(), -50);
  EXPECT_DOUBLE_EQ(h.avg_ns(), (999.0 + 1000 + 1999 + 99'999 + 100'000 - 50) / 6.0);
}

struct Case {
  const char* name;
  std::int64_t bin_ns;
  std::int64_t range_ns;
  std::size_t samples;
};

TEST(TimingHistogram, StatisticsMatchBruteForceOnSeededRandomSamples) {
  const Case cases[] = {
      {"1us bins, all in range", 1'000, 1'000'000, 100'000},
      {"1us bins, tail in overflow", 1'000, 50'000, 100'000},
      {"100ns bins", 100, 200'000, 10'000},
      {"few samples", 1'000, 1'000'000, 7},
      {"one sample", 1'000, 1'000'000, 1},
  };
  const double ps[] = {0.0, 0.001, 0.25, 0.5, 0.9, 0.99, 0.999, 0.9999, 1.0};
  std::mt19937_64 rng(20240611);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    for (int trial = 0; trial < 20; ++trial) {
      TimingHistogram h(c.range_ns, c.bin_ns);
      std::vector<std::int64_t> v;
      // A latency-like shape: a lognormal body around tens of µs plus rare spikes.
      std::lognormal_distribution<double> body(std::log(20'000.0), 0.5);
      std::uniform_real_distribution<double> u(0.0, 1.0);
      for (std::size_t i = 0; i < c.samples; ++i) {
        double x = body(rng);
        if (u(rng) < 0.002) x *= 20.0;
        const auto ns = static_cast<std::int64_t>(x);
        v.push_back(ns);
        h.record_ns(ns);
      }
      const auto [mn, mx] = std::minmax_element(v.begin(), v.end());
      const double avg = static_cast<double>(std::accumulate(v.begin(), v.end(), std::int64_t{0})) /
                         static_cast<double>(v.size());
      ASSERT_EQ(h.count(), v.size());
      EXPECT_EQ(h.min_ns(), *mn);
      EXPECT_EQ(h.max_ns(), *mx);
      EXPECT_NEAR(h.avg_ns(), avg, 1e-6 * avg);
      EXPECT_EQ(h.overflow(), static_cast<std::uint64_t>(std::count_if(
                                  v.begin(), v.end(), [&](auto x) { return x >= c.range_ns; })));
      for (double p : ps) {
        EXPECT_EQ(h.percentile_ns(p), brute_percentile(v, p, c.bin_ns, c.range_ns)) << "p=" << p;
      }
    }
  }
}

TEST(TimingHistogram, PercentileRankIsExactForWholeProducts) {
  // 1000 samples 0, 1, …, 999 µs: p99.9 is the 999th smallest = 998 µs, not the 1000th.
  TimingHistogram h(2'000'000);
  for (int i = 0; i < 1000; ++i) h.record_ns(std::int64_t{i} * 1000);
  EXPECT_EQ(h.percentile_ns(0.999), 998'000);
  EXPECT_EQ(h.percentile_ns(0.5), 499'000);
  EXPECT_EQ(h.percentile_ns(1.0), 999'000);
  EXPECT_EQ(h.percentile_ns(0.0), 0);
  // 0.07 · 100 is 7.000000000000001 in binary: still the 7th smallest of 100.
  TimingHistogram h100(2'000'000);
  for (int i = 0; i < 100; ++i) h100.record_ns(std::int64_t{i} * 1000);
  EXPECT_EQ(h100.percentile_ns(0.07), 6'000);
}

TEST(TimingHistogram, ResetForgetsEverything) {
  TimingHistogram h(10'000);
  h.record_ns(5'000);
  h.record_ns(50'000);
  h.reset();
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.overflow(), 0u);
  EXPECT_EQ(h.bin_count(5), 0u);
  EXPECT_EQ(h.max_ns(), 0);
  h.record_ns(3'000);
  EXPECT_EQ(h.min_ns(), 3'000);
  EXPECT_EQ(h.max_ns(), 3'000);
}

}  // namespace
}  // namespace rtms::rt
