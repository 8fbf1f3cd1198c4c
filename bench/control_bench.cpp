// The whole control chain per cycle: mean (BM_ControlStep) and per-call tail
// (BM_ControlStepTail: every call timed on the monotonic clock, the clock's own cost
// subtracted; counters p50_ns, p99_ns, p999_ns, max_ns). The operator's controls:
// BM_ControlStepOperator is the same chain with the deadman and clutch configured and
// both used (the cost of the new logic is its difference from BM_ControlStep in one run),
// BM_OperatorStep the operator's step alone (map and limit included) beside
// BM_MapAndLimit, the map and limit it replaced.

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

rtms::kinematics::JointVec in_zero() { return rtms::kinematics::JointVec::Zero(); }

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

/// The inputs with the stylus buttons an operator uses: the deadman held, a 100-cycle
/// clutch every 1024 cycles and a 50-cycle deadman release in between.
const std::vector<ControlInput>& operator_inputs() {
  static const std::vector<ControlInput> v = [] {
    std::vector<ControlInput> out = inputs();
    for (std::size_t k = 0; k < kInputs; ++k)
      out[k].buttons = k >= 200 && k < 300 ? 3u : k >= 600 && k < 650 ? 0u : 1u;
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

ControlConfig operator_config() {
  ControlConfig c = jacobian_config();
  c.op.deadman_button = rtms::control::OperatorButton::k1;
  c.op.clutch_button = rtms::control::OperatorButton::k2;
  return c;
}

void BM_ControlStepOperator(benchmark::State& state) {
  ControlStep step(operator_config());
  const auto& in = operator_inputs();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& o = step.step(in[i++ & (kInputs - 1)]);
    benchmark::DoNotOptimize(o.Fd_n);
    benchmark::DoNotOptimize(o.u_nm);
  }
}
BENCHMARK(BM_ControlStepOperator);

void BM_MapAndLimit(benchmark::State& state) {
  const ControlConfig c = operator_config();
  rtms::control::JointMapState ms = rtms::control::initial_state(c.joint_map, in_zero());
  const auto& in = operator_inputs();
  rtms::kinematics::JointVec theta;
  std::size_t i = 0;
  for (auto _ : state) {
    const auto r =
        rtms::control::map_and_limit(c.joint_map, ms, in[i++ & (kInputs - 1)].theta_m_rad, theta);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(theta);
  }
}
BENCHMARK(BM_MapAndLimit);

void BM_OperatorStep(benchmark::State& state) {
  const ControlConfig c = operator_config();
  rtms::control::JointMapState ms = rtms::control::initial_state(c.joint_map, in_zero());
  rtms::control::OperatorState os;
  rtms::control::reset(os, in_zero());
  const auto& in = operator_inputs();
  rtms::kinematics::JointVec theta;
  rtms::control::JointMapResult mapped;
  std::size_t i = 0;
  for (auto _ : state) {
    const ControlInput& x = in[i++ & (kInputs - 1)];
    const auto r =
        rtms::control::operator_step(c.op, c.joint_map, os, ms, rtms::control::OperatorMode::kRun,
                                     x.buttons, x.theta_m_rad, x.q_rad, x.dt_s, theta, mapped);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(theta);
  }
}
BENCHMARK(BM_OperatorStep);

}  // namespace
