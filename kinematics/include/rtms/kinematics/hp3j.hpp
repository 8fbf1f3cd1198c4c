#pragma once
// Forward kinematics and Jacobians of the Yaskawa MOTOMAN-HP3J, exactly as the seed
// defines its frames Σ0…Σ7 (seed §2.1, eqs. 1–10, Table 1; docs/study.md).
//
// Each transform ⁱT_{i+1}(q) is a constant signed permutation Aᵢ followed by a
// rotation Rz(q_{i+1}) about the new z axis, with a constant origin offset. Joint i
// turns about the z axis of frame Σi. All calls are noexcept, allocation-free and
// rt-safe.

#include <array>

#include "rtms/kinematics/types.hpp"

namespace rtms::kinematics {

/// Link lengths of the HP3J in metres. Defaults are the seed's Table 1.
struct Hp3jConfig {
  double d1_m = 0.2900;
  double d4_m = 0.2700;
  double a2_m = 0.2600;
  double a3_m = 0.0300;
  double a7_m = 0.1315;
};

/// ⁰Tᵢ for i = 0 … 7 (frames[0] is the identity, frames[7] is the tool frame).
using Hp3jFrames = std::array<Pose, 8>;

class Hp3j {
 public:
  Hp3j() = default;
  explicit Hp3j(const Hp3jConfig& config) noexcept : config_(config) {}

  [[nodiscard]] const Hp3jConfig& config() const noexcept { return config_; }

  /// ⁱT_{i+1}(q) for i = 0 … 6 (q is ignored for the constant ⁶T₇). rt-safe.
  [[nodiscard]] Pose local_transform(int i, double q_rad) const noexcept;

  /// Every intermediate frame ⁰Tᵢ. rt-safe.
  void frames(const JointVec& q_rad, Hp3jFrames& out) const noexcept;

  /// ⁰T₇, the tool frame. rt-safe.
  [[nodiscard]] Pose fk(const JointVec& q_rad) const noexcept;

  /// ⁰T₇ and the 3×3 position Jacobian J = ∂⁰p₇/∂(q1,q2,q3) in m/rad. rt-safe.
  [[nodiscard]] Pose fk_position_jacobian(const JointVec& q_rad, Mat3& J) const noexcept;

  /// ⁰T₇ and the 6×6 geometric Jacobian of the tool frame: rows 0–2 the tool point's
  /// linear velocity (m/s per rad/s), rows 3–5 the angular velocity, both in Σ0;
  /// the same convention as KDL's ChainJntToJacSolver. rt-safe.
  [[nodiscard]] Pose fk_geometric_jacobian(const JointVec& q_rad, Mat6& J) const noexcept;

 private:
  Hp3jConfig config_{};
};

}  // namespace rtms::kinematics
