#include "rtms/control/control_step.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "rtms/kinematics/limits.hpp"

namespace rtms::control {
namespace {

// A joint reading beyond ±720° cannot come from the arm: treat it as a broken sensor.
constexpr double kMaxPlausibleAngleRad = 4.0 * std::numbers::pi;
// A measured joint rate beyond 100 rad/s is not a rate the HP3J can reach.
constexpr double kMaxPlausibleRateRadS = 100.0;
constexpr double kMaxPeriodS = 0.1;

template <typename V>
bool plausible(const V& v, double bound) noexcept {
  return v.allFinite() && v.cwiseAbs().maxCoeff() <= bound;
}

}  // namespace

ControlConfig seed_control_config() {
  ControlConfig c;
  c.reaction.law = ReactionLaw::kPaper;
  c.mapping.mapping = ForceMapping::kJacobian;
  c.limiter.mode = Saturation::kPerAxis;
  return c;
}

std::vector<std::string> validate(const ControlConfig& c) {
  std::vector<std::string> all;
  auto add = [&all](std::vector<std::string> more) {
    for (auto& m : more) all.push_back(std::move(m));
  };
  add(validate(c.joint_map));
  add(validate(c.op));
  add(validate(c.shaper));
  add(validate(c.pid));
  add(validate(c.reaction));
  add(validate(c.mapping));
  add(validate(c.limiter));
  if (std::string why = kinematics::FrameRotation::check(c.master_from_slave); !why.empty())
    all.push_back("master_from_slave: " + why);
  if (!std::isfinite(c.nominal_period_s) || c.nominal_period_s < 1e-5 ||
      c.nominal_period_s > kMaxPeriodS)
    all.push_back("nominal period must be within 10 µs … 100 ms");
  // The kinematics' own bounds (kinematics/limits.hpp), the ones the schema reads too.
  using kinematics::kLinkLengthMinM;
  auto length = [](double v, double max_m) {
    return std::isfinite(v) && v >= kLinkLengthMinM && v <= max_m;
  };
  const auto& s = c.slave;
  const double hp3j_max = kinematics::kHp3jLinkLengthMaxM;
  if (!length(s.d1_m, hp3j_max) || !length(s.d4_m, hp3j_max) || !length(s.a2_m, hp3j_max) ||
      !std::isfinite(s.a3_m) || std::abs(s.a3_m) > kinematics::kHp3jElbowOffsetMaxAbsM ||
      !length(s.a7_m, hp3j_max))
    all.push_back("slave kinematics: link lengths must be finite and within 0.01 … 2 m (a3: ±1 m)");
  if (!length(c.master.l1_m, kinematics::kTouchLinkLengthMaxM) ||
      !length(c.master.l2_m, kinematics::kTouchLinkLengthMaxM))
    all.push_back("master kinematics: link lengths must be finite and within 0.01 … 1 m");
  return all;
}

ControlStep::ControlStep(const ControlConfig& config)
    : config_(config), slave_(config.slave), master_(config.master) {
  const std::vector<std::string> errors = validate(config);
  if (!errors.empty()) {
    std::string msg = "invalid control config:";
    for (const auto& e : errors) msg += "\n  " + e;
    throw std::invalid_argument(msg);
  }
  R_ = kinematics::FrameRotation::make(config.master_from_slave);
  reset(JointVec::Zero());
}

void ControlStep::reset(const JointVec& q_rad) noexcept {
  const JointVec q = plausible(q_rad, kMaxPlausibleAngleRad) ? q_rad : JointVec::Zero();
  const OperatorState op = state_.op;
  state_ = ControlState{};
  state_.op = op;  // a pending scale request survives
  control::reset(state_.op, limit(config_.joint_map, q));
  state_.map = initial_state(config_.joint_map, q);
  state_.last_good_q_rad = q;
  control::reset(state_.shaper, q);
  control::reset(config_.pid, state_.pid, q, JointVec::Zero());
  out_ = ControlOutput{};
  out_.theta_rad = state_.op.theta_rad;
  out_.theta_d_rad = q;
}

const ControlOutput& ControlStep::step(const ControlInput& in) noexcept {
  ControlOutput& o = out_;
  ControlState& s = state_;
  std::uint32_t flags = 0;

  double dt = in.dt_s;
  if (!std::isfinite(dt) || dt <= 0.0) {
    dt = config_.nominal_period_s;
    flags |= kFlagBadPeriod;
  } else if (dt > kMaxPeriodS) {
    dt = kMaxPeriodS;
    flags |= kFlagBadPeriod;
  }

  ControlMode mode = in.mode;
  if (plausible(in.q_rad, kMaxPlausibleAngleRad)) {
    s.last_good_q_rad = in.q_rad;
  } else {
    flags |= kFlagMeasurementInvalid;
    mode = ControlMode::kOff;
  }
  const JointVec& q = s.last_good_q_rad;

  // The operator's buttons and the engagement, then map and limit: θ.
  JointMapResult mapped;
  const OperatorResult op = operator_step(config_.op, config_.joint_map, s.op, s.map,
                                          mode == ControlMode::kRun    ? OperatorMode::kRun
                                          : mode == ControlMode::kHold ? OperatorMode::kHold
                                                                       : OperatorMode::kOff,
                                          in.buttons, in.theta_m_rad, q, dt, o.theta_rad, mapped);
  if (mapped.held) flags |= kFlagMasterNonFinite;
  if (mapped.clamped) flags |= kFlagTargetClamped;
  if (op.disengaged) flags |= kFlagDisengaged;
  if (op.approaching) flags |= kFlagApproaching;
  o.engage = s.op.phase;
  // Disengaged while RUNNING is a hold: θ_d frozen, the arm held, the force fading.
  if (mode == ControlMode::kRun && !op.follow) mode = ControlMode::kHold;

  // Shaping and PID.
  switch (mode) {
    case ControlMode::kRun:
      shape(config_.shaper, s.shaper, o.theta_rad, dt);
      break;
    case ControlMode::kHold:
      control::reset(s.shaper, s.shaper.x2_rad);  // at rest where the target is now
      break;
    case ControlMode::kOff:
      control::reset(s.shaper, q);  // enabling later starts from the arm's position
      break;
  }
  o.theta_d_rad = s.shaper.x2_rad;
  const PidResult pid = pid_step(config_.pid, s.pid, o.theta_d_rad, q, dt, o.u_nm);
  if (mode == ControlMode::kOff) {
    o.u_nm.setZero();
    s.pid.integral_nm.setZero();
  } else if (pid.saturated) {
    flags |= kFlagCommandSaturated;
  }

  // Rates for the law's damper and F_p.
  if (in.qdot_measured && plausible(in.qdot_rad_s, kMaxPlausibleRateRadS)) {
    o.qdot_rad_s = in.qdot_rad_s;
  } else {
    if (in.qdot_measured) flags |= kFlagVelocityInvalid;
    o.qdot_rad_s = s.pid.qdot_est_rad_s;
  }

  // Reaction torque and force mapping.
  o.tau_d_nm = reaction_torque(config_.reaction, q, o.qdot_rad_s);
  o.active_limits = active_limits(config_.reaction, q);

  kinematics::Mat6 Jg;
  const kinematics::Pose tool = slave_.fk_geometric_jacobian(q, Jg);
  const Mat3 J = Jg.topLeftCorner<3, 3>();
  const Vec3 pdot = Jg.topRows<3>() * o.qdot_rad_s;
  const Vec3 Fp = task_box_force(config_.mapping.box, tool.p, pdot);

  if (in.master_joint_rad.allFinite()) {
    s.last_good_master_rad = in.master_joint_rad;
  } else {
    flags |= kFlagMasterPoseNonFinite;
  }
  Mat3 Jm;
  (void)master_.position_jacobian(s.last_good_master_rad, Jm);

  if (config_.mapping.mapping == ForceMapping::kJacobian) {
    Vec3 Fq;
    if (solve_transpose_damped(J, o.tau_d_nm, config_.mapping.slave, Fq))
      flags |= kFlagSlaveNearSingular;
    o.F_n = Fq + Fp;
    o.Ft_n = R_.to_master(o.F_n);
  } else {
    Vec3 tau_m;
    for (int i = 0; i < 3; ++i) {
      const auto k = static_cast<std::size_t>(i);
      tau_m[i] = config_.joint_map.sign[k] * config_.mapping.master_torque_scale[k] * o.tau_d_nm[i];
    }
    Vec3 Fm;
    if (solve_transpose_damped(Jm, tau_m, config_.mapping.master, Fm))
      flags |= kFlagMasterNearSingular;
    o.Ft_n = Fm + R_.to_master(Fp);
    o.F_n = R_.to_slave(o.Ft_n);
  }
  if (!o.Ft_n.allFinite() || !o.F_n.allFinite()) {
    o.Ft_n.setZero();
    o.F_n.setZero();
    flags |= kFlagInternalNonFinite;
  }
  // Saturation and slew; in HOLD and OFF the force fades to zero through the slew.
  const Vec3 target = mode == ControlMode::kRun ? o.Ft_n : Vec3::Zero();
  const ForceLimitResult lim = limit_force(config_.limiter, s.limiter, target, dt, o.Fd_n);
  if (lim.saturated) flags |= kFlagForceSaturated;
  if (lim.slewed) flags |= kFlagForceSlewed;
  // The master's joint torques of the force actually sent, so the two agree on the wire.
  o.tau_m_nm = Jm.transpose() * o.Fd_n;

  // Last line of defence: nothing non-finite leaves this function.
  if (!o.u_nm.allFinite()) {
    o.u_nm.setZero();
    control::reset(config_.pid, s.pid, q, JointVec::Zero());
    flags |= kFlagInternalNonFinite;
  }
  if (!o.Fd_n.allFinite() || !o.tau_m_nm.allFinite()) {
    o.Fd_n.setZero();
    o.tau_m_nm.setZero();
    s.limiter.last_n.setZero();
    flags |= kFlagInternalNonFinite;
  }
  o.flags = flags;
  return o;
}

}  // namespace rtms::control
