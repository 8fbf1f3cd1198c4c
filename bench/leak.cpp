// rtms-leak: how much of the rendered limit force the operator feels off the limited
// joint (docs/control-chain.md).
//
// The slave sweeps q2 from 60° to 84.5° at a constant speed, at q1 ∈ {−60, −30, 0, 30,
// 60}° and q3 ∈ {0, 30, 60}°, wrist at 0, the master at the matching pose. Each cycle
// the full ControlStep runs; for the force F_d it sends, τ_m = J_m(m)ᵀ F_d are the
// torques it puts on the master's joints (J_m of the nominal Touch: the real device),
// and leak = ‖τ_m on joints whose limit is not active‖ / ‖τ_m‖, averaged over the
// cycles with ‖F_d‖ > 0.05 N. "Active" is geometric and the same for every law: the
// joint is within the activation margin of one of its limits.

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "rtms/control/control_step.hpp"
#include "rtms/control/limits.hpp"

namespace {

using namespace rtms::control;
using rtms::kinematics::Mat3;
using rtms::kinematics::Touch;
using rtms::kinematics::TouchConfig;

struct Scenario {
  double q2_start_deg = 60.0;
  double q2_end_deg = 84.5;
  double speed_deg_s = 5.0;
  double dt_s = 0.001;
  double min_force_n = 0.05;
  double target_force_n = 1.5;
  double target_before_deg = 84.0;
};

struct Result {
  double mean_leak = 0.0;
  double max_force_n = 0.0;
  double worst_q2_at_target_deg = 0.0;  ///< max over sweeps; NaN when a sweep never reaches it
  int sweeps_reaching = 0;
  int sweeps = 0;
  long samples = 0;
};

const char* name(ReactionLaw l) { return l == ReactionLaw::kPaper ? "paper" : "barrier"; }
const char* name(ForceMapping m) {
  return m == ForceMapping::kJacobian ? "jacobian" : "master_joint";
}
const char* name(Saturation s) { return s == Saturation::kPerAxis ? "per_axis" : "norm"; }

Result run(const ControlConfig& cfg, const Scenario& sc) {
  const Touch real_touch{TouchConfig{}};  // the device as it is; cfg.master is the model used
  Result r;
  double leak_sum = 0.0;
  r.worst_q2_at_target_deg = -std::numeric_limits<double>::infinity();
  bool never_reached = false;
  for (double q1_deg : {-60.0, -30.0, 0.0, 30.0, 60.0}) {
    for (double q3_deg : {0.0, 30.0, 60.0}) {
      ControlStep step(cfg);
      ControlInput in;
      in.q_rad.setZero();
      in.q_rad[0] = q1_deg * kDegToRad;
      in.q_rad[2] = q3_deg * kDegToRad;
      in.q_rad[1] = sc.q2_start_deg * kDegToRad;
      step.reset(in.q_rad);
      in.qdot_measured = true;
      in.qdot_rad_s.setZero();
      in.qdot_rad_s[1] = sc.speed_deg_s * kDegToRad;
      in.dt_s = sc.dt_s;
      const int cycles = static_cast<int>(
          std::lround((sc.q2_end_deg - sc.q2_start_deg) / sc.speed_deg_s / sc.dt_s));
      double reached_at = std::numeric_limits<double>::quiet_NaN();
      for (int k = 0; k <= cycles; ++k) {
        in.q_rad[1] = (sc.q2_start_deg + sc.speed_deg_s * sc.dt_s * k) * kDegToRad;
        // Master at the matching pose: invert θ = sign·m + offset.
        for (int i = 0; i < 6; ++i) {
          const auto j = static_cast<std::size_t>(i);
          in.theta_m_rad[i] = (in.q_rad[i] - cfg.joint_map.offset_rad[j]) / cfg.joint_map.sign[j];
        }
        in.master_joint_rad = in.theta_m_rad.head<3>();
        const ControlOutput& o = step.step(in);
        const double f = o.Fd_n.norm();
        r.max_force_n = std::max(r.max_force_n, f);
        if (std::isnan(reached_at) && f >= sc.target_force_n) reached_at = in.q_rad[1] * kRadToDeg;
        if (f <= sc.min_force_n) continue;
        Mat3 Jm;
        (void)real_touch.position_jacobian(in.master_joint_rad, Jm);
        const Vec3 tau_m = Jm.transpose() * o.Fd_n;
        double off = 0.0;
        for (int i = 0; i < 3; ++i)
          if (!(o.active_limits & (1u << i))) off += tau_m[i] * tau_m[i];
        leak_sum += tau_m.norm() > 0.0 ? std::sqrt(off) / tau_m.norm() : 0.0;
        ++r.samples;
      }
      ++r.sweeps;
      if (!std::isnan(reached_at) && reached_at < sc.target_before_deg) ++r.sweeps_reaching;
      if (std::isnan(reached_at))
        never_reached = true;
      else
        r.worst_q2_at_target_deg = std::max(r.worst_q2_at_target_deg, reached_at);
    }
  }
  if (never_reached) r.worst_q2_at_target_deg = std::numeric_limits<double>::quiet_NaN();
  r.mean_leak = r.samples ? leak_sum / static_cast<double>(r.samples) : 0.0;
  return r;
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rtms-leak: limit-force leak ratio of every law × mapping × saturation"};
  Scenario sc;
  double model_error = 0.05;
  bool json_only = false;
  app.add_option("--speed-deg-s", sc.speed_deg_s, "q2 sweep speed (°/s)")
      ->check(CLI::Range(0.1, 90.0));
  app.add_option("--model-error", model_error, "relative link-length error of the rendering model")
      ->check(CLI::Range(0.0, 0.5));
  app.add_flag("--json", json_only, "print only the JSON line");
  CLI11_PARSE(app, argc, argv);

  struct Row {
    ReactionLaw law;
    ForceMapping mapping;
    Saturation sat;
    Result nominal;
    double worst_model_leak;
  };
  std::vector<Row> rows;
  for (ReactionLaw law : {ReactionLaw::kPaper, ReactionLaw::kBarrier})
    for (ForceMapping mapping : {ForceMapping::kJacobian, ForceMapping::kMasterJoint})
      for (Saturation sat : {Saturation::kPerAxis, Saturation::kNorm}) {
        ControlConfig cfg;
        cfg.reaction.law = law;
        cfg.mapping.mapping = mapping;
        cfg.limiter.mode = sat;
        Row row{law, mapping, sat, run(cfg, sc), 0.0};
        // The rendering model's links wrong by ±model_error, every sign combination.
        for (double e1 : {-model_error, model_error})
          for (double e2 : {-model_error, model_error}) {
            ControlConfig wrong = cfg;
            wrong.master.l1_m *= 1.0 + e1;
            wrong.master.l2_m *= 1.0 + e2;
            row.worst_model_leak = std::max(row.worst_model_leak, run(wrong, sc).mean_leak);
          }
        rows.push_back(row);
        if (!json_only)
          std::fprintf(stderr, "rtms-leak: %s × %s × %s done\n", name(law), name(mapping),
                       name(sat));
      }

  // Best: the lowest mean leak among the combinations that reach the target force in time.
  const Row* best = nullptr;
  for (const auto& r : rows)
    if (r.nominal.sweeps_reaching == r.nominal.sweeps &&
        (!best || r.nominal.mean_leak < best->nominal.mean_leak))
      best = &r;

  if (!json_only) {
    std::printf(
        "q2 sweep %.1f° → %.1f° at %.1f °/s, dt %.0f µs; q1 ∈ {−60,−30,0,30,60}°, q3 ∈ {0,30,60}°; "
        "leak over cycles with ‖F_d‖ > %.2f N\n\n",
        sc.q2_start_deg, sc.q2_end_deg, sc.speed_deg_s, sc.dt_s * 1e6, sc.min_force_n);
    std::printf(
        "| law | mapping | saturation | mean leak | leak, model ±%.0f %% | max ‖F_d‖ (N) | q2 at "
        "%.1f N (worst) | sweeps ≥ %.1f N before %.0f° |\n",
        model_error * 100, sc.target_force_n, sc.target_force_n, sc.target_before_deg);
    std::printf("|---|---|---|---|---|---|---|---|\n");
    for (const auto& r : rows) {
      char reached[32];
      if (std::isnan(r.nominal.worst_q2_at_target_deg))
        std::snprintf(reached, sizeof reached, "not reached");
      else
        std::snprintf(reached, sizeof reached, "%.2f°", r.nominal.worst_q2_at_target_deg);
      const bool seed = r.law == ReactionLaw::kPaper && r.mapping == ForceMapping::kJacobian &&
                        r.sat == Saturation::kPerAxis;
      std::printf("| %s | %s | %s%s | %.4f | %.4f | %.2f | %s | %d/%d |\n", name(r.law),
                  name(r.mapping), name(r.sat), seed ? " (seed)" : (&r == best ? " (best)" : ""),
                  r.nominal.mean_leak, r.worst_model_leak, r.nominal.max_force_n, reached,
                  r.nominal.sweeps_reaching, r.nominal.sweeps);
    }
    std::printf("\n");
  }
  std::string j = "{\"scenario\":{\"q2_start_deg\":" + json_number(sc.q2_start_deg) +
                  ",\"q2_end_deg\":" + json_number(sc.q2_end_deg) +
                  ",\"speed_deg_s\":" + json_number(sc.speed_deg_s) +
                  ",\"dt_s\":" + json_number(sc.dt_s) +
                  ",\"min_force_n\":" + json_number(sc.min_force_n) +
                  ",\"model_error\":" + json_number(model_error) + "},\"results\":[";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    j += std::string(i ? "," : "") + "{\"law\":\"" + name(r.law) + "\",\"mapping\":\"" +
         name(r.mapping) + "\",\"saturation\":\"" + name(r.sat) +
         "\",\"mean_leak\":" + json_number(r.nominal.mean_leak) +
         ",\"mean_leak_model_error\":" + json_number(r.worst_model_leak) +
         ",\"max_force_n\":" + json_number(r.nominal.max_force_n) +
         ",\"q2_at_target_deg\":" + json_number(r.nominal.worst_q2_at_target_deg) +
         ",\"sweeps_reaching\":" + std::to_string(r.nominal.sweeps_reaching) +
         ",\"sweeps\":" + std::to_string(r.nominal.sweeps) +
         ",\"samples\":" + std::to_string(r.nominal.samples) + "}";
  }
  j += "],\"best\":";
  j += best ? "{\"law\":\"" + std::string(name(best->law)) + "\",\"mapping\":\"" +
                  name(best->mapping) + "\",\"saturation\":\"" + name(best->sat) + "\"}"
            : "null";
  j += "}";
  std::printf("%s\n", j.c_str());
  return 0;
}
