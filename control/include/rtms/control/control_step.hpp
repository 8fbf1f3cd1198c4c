#pragma once
// The slave's whole control chain for one cycle (DESIGN.md §1, Fig. 4/5):
//
//   θ_m ─map+limit─▶ θ ─G_S─▶ θ_d ─PID─▶ u                       (6 joints)
//   q, q̇ ─law─▶ τ_d (axes 1–3) ─mapping (+F_p)─▶ F, F_t ─saturate+slew─▶ F_d
//
// One function serves the rt loop, the replay tool and the tests. It is noexcept,
// allocation-free and fixed-size; every output is finite for any input (NaN, Inf and
// absurd values included), which the property tests check over 100,000 random steps.

#include <cstdint>
#include <string>
#include <vector>

#include "rtms/control/force_limiter.hpp"
#include "rtms/control/force_mapping.hpp"
#include "rtms/control/joint_map.hpp"
#include "rtms/control/pid.hpp"
#include "rtms/control/reaction_law.hpp"
#include "rtms/control/target_shaper.hpp"
#include "rtms/kinematics/frames.hpp"
#include "rtms/kinematics/hp3j.hpp"
#include "rtms/kinematics/touch.hpp"

namespace rtms::control {

/// What the supervisor allows this cycle.
enum class ControlMode : std::uint8_t {
  kRun,   ///< follow the master, render the reaction force
  kHold,  ///< freeze the target where it is (the arm holds); the force fades to zero
  kOff,   ///< servos disabled: u = 0, filters track the arm; the force fades to zero
};

/// Bits of ControlOutput::flags.
enum ControlFlag : std::uint32_t {
  kFlagMasterNonFinite = 1u << 0,       ///< θ_m had NaN/Inf: last good target held
  kFlagTargetClamped = 1u << 1,         ///< map+limit clamped a joint
  kFlagMeasurementInvalid = 1u << 2,    ///< q non-finite or beyond ±720°: u = 0, force 0
  kFlagVelocityInvalid = 1u << 3,       ///< measured q̇ unusable: the estimate was used
  kFlagBadPeriod = 1u << 4,             ///< dt non-finite, ≤ 0 or > 0.1 s: replaced/clamped
  kFlagCommandSaturated = 1u << 5,      ///< a joint's u is at ±u_max
  kFlagSlaveNearSingular = 1u << 6,     ///< the slave-J solve was damped
  kFlagMasterNearSingular = 1u << 7,    ///< the Touch-J solve was damped
  kFlagForceSaturated = 1u << 8,        ///< F_t exceeded the limit
  kFlagForceSlewed = 1u << 9,           ///< the slew limiter held F_d back
  kFlagMasterPoseNonFinite = 1u << 10,  ///< master pose for J_m unusable: last good used
  kFlagInternalNonFinite = 1u << 11,    ///< a non-finite value was caught at the output
};

struct ControlConfig {
  JointMapConfig joint_map{};
  TargetShaperConfig shaper{};
  PidConfig pid{};
  ReactionLawConfig reaction{};
  ForceMappingConfig mapping{};
  ForceLimiterConfig limiter{};
  kinematics::Hp3jConfig slave{};
  kinematics::TouchConfig master{};
  kinematics::Mat3 master_from_slave = kinematics::default_master_from_slave();
  double nominal_period_s = 0.001;  ///< used when a step's dt is unusable
};

/// The seed's own combination: paper law, jacobian mapping, per-axis clamp.
ControlConfig seed_control_config();

struct ControlInput {
  JointVec theta_m_rad = JointVec::Zero();  ///< the master's six angles (rtms convention)
  Vec3 master_joint_rad = Vec3::Zero();     ///< master pose for J_m (joints 1–3; usually θ_m)
  JointVec q_rad = JointVec::Zero();        ///< slave joint angles
  JointVec qdot_rad_s = JointVec::Zero();   ///< measured slave joint rates
  bool qdot_measured = false;               ///< false: use the H(s)q estimate
  double dt_s = 0.001;                      ///< the period that actually elapsed
  ControlMode mode = ControlMode::kRun;
};

struct ControlOutput {
  JointVec theta_rad = JointVec::Zero();    ///< after map and limit
  JointVec theta_d_rad = JointVec::Zero();  ///< shaped target
  JointVec u_nm = JointVec::Zero();         ///< servo commands
  JointVec qdot_rad_s = JointVec::Zero();   ///< the rates the law used
  Vec3 tau_d_nm = Vec3::Zero();             ///< reaction torques, axes 1–3
  Vec3 tau_m_nm = Vec3::Zero();             ///< master joint torques of F_t (J_mᵀ F_t)
  Vec3 F_n = Vec3::Zero();                  ///< reaction force in Σ0
  Vec3 Ft_n = Vec3::Zero();                 ///< in the master frame, before limiting
  Vec3 Fd_n = Vec3::Zero();                 ///< after saturation and slew: what is sent
  Vec3 tool_p_m = Vec3::Zero();             ///< ⁰p₇
  std::uint32_t flags = 0;
  std::uint8_t active_limits = 0;  ///< bit i: axis i+1 within a limit's margin
};

struct ControlState {
  JointMapState map{};
  TargetShaperState shaper{};
  PidState pid{};
  ForceLimiterState limiter{};
  JointVec last_good_q_rad = JointVec::Zero();
  Vec3 last_good_master_rad = Vec3::Zero();
  ControlMode last_mode = ControlMode::kOff;
};

/// Every problem of the config, one sentence each (set-up code).
std::vector<std::string> validate(const ControlConfig& c);

class ControlStep {
 public:
  /// Throws std::invalid_argument listing every problem of an invalid config.
  explicit ControlStep(const ControlConfig& config = {});

  /// Bumpless start at the arm's position: target = q, integrators zero, force zero.
  void reset(const JointVec& q_rad) noexcept;

  /// One cycle. rt-safe: noexcept, no allocation, bounded time.
  const ControlOutput& step(const ControlInput& in) noexcept;

  [[nodiscard]] const ControlConfig& config() const noexcept { return config_; }
  [[nodiscard]] const ControlState& state() const noexcept { return state_; }
  [[nodiscard]] const ControlOutput& output() const noexcept { return out_; }

 private:
  ControlConfig config_;
  kinematics::Hp3j slave_;
  kinematics::Touch master_;
  kinematics::FrameRotation R_;
  ControlState state_{};
  ControlOutput out_{};
};

}  // namespace rtms::control
