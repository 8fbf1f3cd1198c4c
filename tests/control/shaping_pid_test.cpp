// Target shaping G_S(s) = 1/(Ts+1)², the pseudo-differentiator H(s) = 6s/(s+6), and the PID.

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>

#include "rtms/control/pid.hpp"
#include "rtms/control/target_shaper.hpp"

namespace rtms::control {
namespace {

constexpr double kDt = 0.001;

TEST(TargetShaper, StepResponseIsTheContinuousOneAtEverySample) {
  // Exact ZOH discretisation: identical to 1 − (1 + t/T)e^{−t/T} at t = k·dt, to rounding.
  for (double T : {0.05, 0.3, 1.0, 2.5}) {
    TargetShaperConfig c{T};
    TargetShaperState s;
    reset(s, JointVec::Zero());
    const JointVec step = JointVec::Constant(1.0);
    double worst = 0.0;
    for (int k = 1; k <= 10'000; ++k) {
      const double y = shape(c, s, step, kDt)[0];
      const double t = k * kDt;
      worst = std::max(worst, std::abs(y - (1.0 - (1.0 + t / T) * std::exp(-t / T))));
    }
    EXPECT_LE(worst, 1e-12) << "T = " << T;
  }
}

TEST(TargetShaper, RampLagIsTwoT) {
  // θ(t) = r·t, sampled and held: the output settles to r·(t − 2T − dt/2); dt/2 is the hold.
  const double T = 1.0;
  const double r = 0.1;
  TargetShaperConfig c{T};
  TargetShaperState s;
  reset(s, JointVec::Zero());
  double y = 0.0;
  const int n = 20'000;  // 20 s = 20 T: the transient e^{−t/T}(…) is below 1e-7
  for (int k = 0; k < n; ++k) y = shape(c, s, JointVec::Constant(r * k * kDt), kDt)[0];
  const double t_last = (n - 1) * kDt;        // the last input sample's time
  const double lag_s = t_last + kDt - y / r;  // output is at t = n·dt
  EXPECT_NEAR(lag_s, 2 * T + kDt / 2, 1e-5);
}

TEST(TargetShaper, StartsAtTheArmAndVariablePeriodStaysExact) {
  TargetShaperConfig c{1.0};
  TargetShaperState s;
  JointVec q;
  q << 0.1, -0.2, 0.3, -0.4, 0.5, -0.6;
  reset(s, q);
  // Holding the arm's own position as target: no motion at all.
  for (int k = 0; k < 100; ++k) ASSERT_LE((shape(c, s, q, kDt) - q).cwiseAbs().maxCoeff(), 1e-15);
  // Uneven periods still give the exact step response at the accumulated time.
  reset(s, JointVec::Zero());
  double t = 0.0;
  const double periods[] = {0.001, 0.0007, 0.0019, 0.001, 0.0032};
  for (int k = 0; k < 5'000; ++k) {
    const double dt = periods[k % 5];
    t += dt;
    const double y = shape(c, s, JointVec::Constant(1.0), dt)[0];
    ASSERT_NEAR(y, 1.0 - (1.0 + t) * std::exp(-t), 1e-12);
  }
}

// Steady-state gain and phase of the implemented D filter, by least squares on a sinusoid.
std::complex<double> measured_response(double w, double dt) {
  PidConfig c;
  c.kp_nm_per_rad.fill(0);
  c.ki_nm_per_rad_s.fill(0);
  c.kd_nm_s_per_rad.fill(1);
  c.u_max_nm.fill(1e4);
  PidState s;
  reset(c, s, JointVec::Zero(), JointVec::Zero());
  JointVec u;
  const int settle = static_cast<int>(3.0 / dt);  // pole ≈ e^{−6 dt}: 3 s is 18 time constants
  const int periods = std::max(1, static_cast<int>(std::ceil(2.0 * w / (2 * std::numbers::pi))));
  const int n = static_cast<int>(std::lround(periods * 2 * std::numbers::pi / w / dt));
  double ss = 0, sc = 0, cc = 0, ys = 0, yc = 0;
  for (int k = 0; k < settle + n; ++k) {
    const double t = k * dt;
    (void)pid_step(c, s, JointVec::Zero(), JointVec::Constant(std::sin(w * t)), dt, u);
    if (k < settle) continue;
    const double y = s.qdot_est_rad_s[0];
    const double sn = std::sin(w * t), cs = std::cos(w * t);
    ss += sn * sn;
    sc += sn * cs;
    cc += cs * cs;
    ys += y * sn;
    yc += y * cs;
  }
  // y ≈ a·sin + b·cos  ⇒  response = a + j·b.
  const double det = ss * cc - sc * sc;
  const double a = (ys * cc - yc * sc) / det;
  const double b = (yc * ss - ys * sc) / det;
  return {a, b};
}

TEST(PseudoDifferentiator, MatchesContinuousFilterBelowNyquist) {
  const double N = 6.0;
  for (double w : {0.5, 2.0, 6.0, 20.0, 60.0, 200.0, 600.0}) {
    const std::complex<double> jw(0.0, w);
    const std::complex<double> H = N * jw / (jw + N);
    const std::complex<double> Hd = measured_response(w, kDt);
    // Stated tolerance: 0.5 % in magnitude and 0.2° in phase up to 600 rad/s (Nyquist is
    // 3142 rad/s); the Tustin warp costs 0.03 % at 600 rad/s.
    EXPECT_NEAR(std::abs(Hd) / std::abs(H), 1.0, 5e-3) << "w = " << w;
    EXPECT_NEAR((std::arg(Hd) - std::arg(H)) * 180 / std::numbers::pi, 0.0, 0.2) << "w = " << w;
  }
}

// One joint of J q̈ = u − b q̇ under the PID, target stepped by `step_rad` at t = 0.
struct StepRun {
  double overshoot_rad = 0.0;
  double max_integral_nm = 0.0;
  double final_error_rad = 0.0;
  int saturated_cycles = 0;
};

StepRun run_step(const PidConfig& c, double step_rad, double seconds) {
  PidState s;
  reset(c, s, JointVec::Zero(), JointVec::Zero());
  const double inertia = 0.4, friction = 0.5;
  double q = 0.0, v = 0.0;
  StepRun r;
  JointVec u;
  const JointVec target = JointVec::Constant(step_rad);
  for (int k = 0; k < static_cast<int>(seconds / kDt); ++k) {
    JointVec qv = JointVec::Constant(q);
    if (pid_step(c, s, target, qv, kDt, u).saturated) ++r.saturated_cycles;
    const double acc = (u[0] - friction * v) / inertia;
    v += acc * kDt;
    q += v * kDt;
    r.overshoot_rad = std::max(r.overshoot_rad, q - step_rad);
    r.max_integral_nm = std::max(r.max_integral_nm, std::abs(s.integral_nm[0]));
  }
  r.final_error_rad = step_rad - q;
  return r;
}

PidConfig windup_config() {
  PidConfig c;
  c.kp_nm_per_rad.fill(40);
  c.ki_nm_per_rad_s.fill(60);
  c.kd_nm_s_per_rad.fill(10);
  c.u_max_nm.fill(3);    // a 2 rad step asks 80 N·m of P alone: saturated for > 1 s
  c.i_max_nm.fill(100);  // so that only the conditional integration stops the windup
  return c;
}

TEST(Pid, WindupAgainstSaturationRecoversWithoutOvershoot) {
  const StepRun r = run_step(windup_config(), 2.0, 8.0);
  EXPECT_GT(r.saturated_cycles, 1000);  // the scenario really saturates
  // Stated bound: overshoot ≤ 5 % of the step after ≥ 1 s at saturation.
  EXPECT_LE(r.overshoot_rad, 0.05 * 2.0);
  EXPECT_LE(r.max_integral_nm, 3.0);  // never more than the actuator can deliver
  EXPECT_NEAR(r.final_error_rad, 0.0, 1e-3);
}

TEST(Pid, DTermActsOnTheMeasurementNotTheTarget) {
  PidConfig c;
  c.kp_nm_per_rad.fill(0);
  c.ki_nm_per_rad_s.fill(0);
  PidState s;
  reset(c, s, JointVec::Zero(), JointVec::Zero());
  JointVec u;
  (void)pid_step(c, s, JointVec::Constant(1.0), JointVec::Zero(), kDt, u);  // target step
  EXPECT_EQ(u.cwiseAbs().maxCoeff(), 0.0);
  (void)pid_step(c, s, JointVec::Constant(1.0), JointVec::Constant(0.001), kDt, u);  // arm moves
  EXPECT_LT(u[0], 0.0);  // damping opposes the motion
}

TEST(Pid, BumplessReset) {
  PidConfig c;
  PidState s;
  JointVec q = JointVec::Constant(0.3);
  JointVec u_now;
  u_now << 5.0, -10.0, 2.0, 0.5, -0.5, 0.1;
  reset(c, s, q, u_now);
  JointVec u;
  (void)pid_step(c, s, q, q, kDt, u);  // target at the arm, arm at rest
  EXPECT_LE((u - u_now).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(ShapingAndPid, ValidationNamesBadValues) {
  EXPECT_FALSE(validate(TargetShaperConfig{0.0}).empty());
  EXPECT_FALSE(validate(TargetShaperConfig{std::nan("")}).empty());
  EXPECT_TRUE(validate(TargetShaperConfig{1.0}).empty());
  PidConfig c;
  c.kp_nm_per_rad[3] = -1.0;
  const auto errors = validate(c);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_NE(errors[0].find("axis 4"), std::string::npos);
  EXPECT_TRUE(validate(PidConfig{}).empty());
}

}  // namespace
}  // namespace rtms::control
