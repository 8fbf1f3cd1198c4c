#pragma once
// The rotation between the slave base frame Σ0 and the master base frame Σt0.

#include <string>

#include "rtms/kinematics/types.hpp"

namespace rtms::kinematics {

/// Default ᵗ⁰R₀ (a vector in Σ0 → the same vector in Σt0) for an operator who faces the
/// way the arm faces: the arm's forward (+x0) is away from the operator (−z_t), its left
/// (+y0) is the operator's left (−x_t), its up (+z0) is up (+y_t).
inline Mat3 default_master_from_slave() noexcept {
  Mat3 R;
  R << 0.0, -1.0, 0.0,  //
      0.0, 0.0, 1.0,    //
      -1.0, 0.0, 0.0;
  return R;
}

/// A validated proper rotation. Construct it with make(); set-up code only.
class FrameRotation {
 public:
  FrameRotation() noexcept : R_(default_master_from_slave()) {}

  /// Throws std::invalid_argument naming the defect when R is not orthonormal to
  /// `tolerance` (max |RᵀR − I|) or det R ≠ +1 (a reflection).
  static FrameRotation make(const Mat3& R, double tolerance = 1e-9);

  /// Empty when R is a proper rotation, else a sentence saying what is wrong.
  [[nodiscard]] static std::string check(const Mat3& R, double tolerance = 1e-9);

  [[nodiscard]] const Mat3& matrix() const noexcept { return R_; }
  /// Slave-frame vector → master frame. rt-safe.
  [[nodiscard]] Vec3 to_master(const Vec3& v_slave) const noexcept { return R_ * v_slave; }
  /// Master-frame vector → slave frame. rt-safe.
  [[nodiscard]] Vec3 to_slave(const Vec3& v_master) const noexcept {
    return R_.transpose() * v_master;
  }

 private:
  explicit FrameRotation(const Mat3& R) noexcept : R_(R) {}
  Mat3 R_;
};

}  // namespace rtms::kinematics
