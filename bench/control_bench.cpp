// The whole control chain per cycle: mean (BM_ControlStep) and per-call tail
// (BM_ControlStepTail: every call timed on the monotonic clock, the clock's own cost
// subtracted; counters p50_ns, p99_ns, p999_ns, max_ns).

#include <benchmark/benchmark.h>

#include "tail_timer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "rtms/control/control_step.hpp"

namespace {

using rtms::control::ControlConfig;
using rtms::control::ControlInput;
using rtms::control::ControlStep;
using rtms::control::ForceMapping;

constexpr std::size_t kInputs = 1024;

// A realistic cycle: all six joints moving on slow sines, the arm lagging the master,
// axis 2 sweeping through its barrier so the force path does real work.
const std::vector<ControlInput>& inputs() {
  static const std::vector<ControlInput> v = [] {
    std::vector<ControlInput> out(kInputs);
    for (std::size_t k = 0; k < kInputs; ++k) {
      const double t = static_cast<double>(k) * 0.004;
      ControlInput& in = out[k];
      for (int i = 0; i < 6; ++i) {
        const double phase = 0.7 * i;
        in.theta_m_rad[i] = 0.5 * std::sin(t + phase);
        in.q_rad[i] = 0.5 * std::sin(t + phase - 0.2);
        in.qdot_rad_s[i] = 0.5 * std::cos(t + phase - 0.2);
      }
      in.theta_m_rad[1] = in.q_rad[1] = 1.2 + 0.2 * std::sin(t);
      in.master_joint_rad = in.theta_m_rad.head<3>();
      in.qdot_measured = true;
      in.dt_s = 0.001;
    }
    return out;
  }();
  return v;
}

ControlConfig jacobian_config() {
  ControlConfig c;
  c.mapping.mapping = ForceMapping::kJacobian;
  return c;
}

void BM_ControlStep(benchmark::State& state) {
  ControlStep step(jacobian_config());
  const auto& in = inputs();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& o = step.step(in[i++ & (kInputs - 1)]);
    benchmark::DoNotOptimize(o.Fd_n);
    benchmark::DoNotOptimize(o.u_nm);
  }
}
BENCHMARK(BM_ControlStep);

void BM_ControlStepTail(benchmark::State& state) {
  using clock = rtms::bench::TailTimer::clock;
  rtms::bench::TailTimer timer;
  ControlStep step(jacobian_config());
  const auto& in = inputs();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto a = clock::now();
    const auto& o = step.step(in[i++ & (kInputs - 1)]);
    benchmark::DoNotOptimize(o.Fd_n);
    const auto b = clock::now();
    timer.record(a, b);
  }
  timer.report(state);
}
BENCHMARK(BM_ControlStepTail);

}  // namespace
