#pragma once
// The simulated HP3J: a MuJoCo model stepped once per control cycle with the commanded
// joint torques. Loading is set-up (throws with the file and MuJoCo's message); after
// it, step() and the readers make no heap call (MuJoCo 2.2's mj_step allocates nothing
// after mj_makeData, which tests/drivers checks with the allocation guard).

#include <cstdint>
#include <memory>
#include <string>

#include "rtms/kinematics/types.hpp"

struct mjModel_;
struct mjData_;

namespace rtms::drivers {

using kinematics::JointVec;

struct SimArmConfig {
  std::string model_path;     ///< the MJCF file (config/hp3j.xml)
  double timestep_s = 0.001;  ///< = the loop period: one mj_step per cycle
  /// Encoder resolution in counts per revolution; 0 = no quantisation.
  double encoder_counts_per_rev = 0.0;
  JointVec initial_q_rad = JointVec::Zero();
};

class SimArm {
 public:
  explicit SimArm(const SimArmConfig& config);
  ~SimArm();
  SimArm(const SimArm&) = delete;
  SimArm& operator=(const SimArm&) = delete;

  /// Applies `torque_nm` (clamped by the model's ctrlrange) for one timestep. rt-safe.
  void step(const JointVec& torque_nm) noexcept;
  /// One timestep with the holding brakes on: every joint stays where it was when the
  /// brakes closed, as the HP3J's do when its servos are off (an ideal brake: no slip).
  void step_braked() noexcept;
  /// One timestep with the brakes of the joints in `braked` (bit i: joint i+1) closed
  /// and `torque_nm` on the others (the virtual rig: one drive per joint). rt-safe.
  void step(const JointVec& torque_nm, std::uint32_t braked) noexcept;
  /// Joint positions as the encoders report them (quantised if configured). rt-safe.
  [[nodiscard]] JointVec q_rad() const noexcept;
  [[nodiscard]] JointVec qdot_rad_s() const noexcept;
  /// Simulated time since load (s).
  [[nodiscard]] double time_s() const noexcept;
  /// Puts the arm at rest at q (tests and start-up).
  void set_state(const JointVec& q_rad) noexcept;
  /// Tool point ⁰p₇ and ⁰R₇ from MuJoCo's own kinematics at the current state.
  void tool_pose(kinematics::Vec3& p_m, kinematics::Mat3& R) const noexcept;
  [[nodiscard]] const SimArmConfig& config() const noexcept { return config_; }

 private:
  SimArmConfig config_;
  mjModel_* model_ = nullptr;
  mjData_* data_ = nullptr;
  int tool_site_ = -1;
  std::uint32_t braked_ = 0;  ///< bit i: joint i+1 held since brake_q_rad_[i]
  JointVec brake_q_rad_ = JointVec::Zero();
};

}  // namespace rtms::drivers
