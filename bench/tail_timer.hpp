#pragma once
// Per-call timing for the *Tail benchmarks: each call timed on the monotonic clock, the
// clock pair's own cost (its median over 10,000 pairs) subtracted, and the result put in
// the benchmark's counters p50_ns, p99_ns, p999_ns, max_ns and clock_ns.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <vector>

namespace rtms::bench {

class TailTimer {
 public:
  using clock = std::chrono::steady_clock;

  TailTimer() {
    samples_ns_.reserve(std::size_t{1} << 22);
    std::vector<double> overhead(10'000);
    for (auto& o : overhead) {
      const auto a = clock::now();
      const auto b = clock::now();
      o = std::chrono::duration<double, std::nano>(b - a).count();
    }
    std::nth_element(overhead.begin(), overhead.begin() + 5000, overhead.end());
    clock_ns_ = overhead[5000];
  }

  /// One call that ran from `a` to `b`; beyond the reserved samples, calls are not kept.
  void record(clock::time_point a, clock::time_point b) {
    if (samples_ns_.size() < samples_ns_.capacity())
      samples_ns_.push_back(std::chrono::duration<double, std::nano>(b - a).count() - clock_ns_);
  }

  void report(benchmark::State& state) {
    if (samples_ns_.empty()) return;
    std::sort(samples_ns_.begin(), samples_ns_.end());
    auto pct = [&](double p) {
      return samples_ns_[static_cast<std::size_t>(p * static_cast<double>(samples_ns_.size() - 1))];
    };
    state.counters["p50_ns"] = pct(0.50);
    state.counters["p99_ns"] = pct(0.99);
    state.counters["p999_ns"] = pct(0.999);
    state.counters["max_ns"] = samples_ns_.back();
    state.counters["clock_ns"] = clock_ns_;
  }

 private:
  std::vector<double> samples_ns_;
  double clock_ns_ = 0.0;
};

}  // namespace rtms::bench
