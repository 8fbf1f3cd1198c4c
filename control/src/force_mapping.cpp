#include "rtms/control/force_mapping.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace rtms::control {

bool solve_transpose_damped(const Mat3& A, const Vec3& b, const DampedSolveConfig& c,
                            Vec3& x) noexcept {
  const double w = std::abs(A.determinant());
  if (w >= c.det_threshold_m3) {
    x = A.transpose().inverse() * b;
    return false;
  }
  // min ‖Aᵀx − b‖² + λ²‖x‖²  ⇒  (A Aᵀ + λ² I) x = A b; SPD for λ > 0.
  const double s = 1.0 - w / c.det_threshold_m3;
  const double lambda2 = c.lambda_max_m * c.lambda_max_m * s * s;
  const Mat3 M = A * A.transpose() + lambda2 * Mat3::Identity();
  x = M.inverse() * (A * b);
  return true;
}

Vec3 task_box_force(const TaskBoxConfig& c, const Vec3& p_m, const Vec3& pdot_m_s) noexcept {
  Vec3 f = Vec3::Zero();
  if (!c.enabled) return f;
  for (int i = 0; i < 3; ++i) {
    if (p_m[i] > c.max_m[i])
      f[i] = -std::max(
          0.0, c.stiffness_n_per_m * (p_m[i] - c.max_m[i]) + c.damping_n_s_per_m * pdot_m_s[i]);
    else if (p_m[i] < c.min_m[i])
      f[i] = std::max(
          0.0, c.stiffness_n_per_m * (c.min_m[i] - p_m[i]) - c.damping_n_s_per_m * pdot_m_s[i]);
  }
  return f;
}

std::vector<std::string> validate(const ForceMappingConfig& c) {
  std::vector<std::string> errors;
  auto finite_in = [](double v, double lo, double hi) {
    return std::isfinite(v) && v >= lo && v <= hi;
  };
  for (const auto* d : {&c.slave, &c.master}) {
    const char* who = d == &c.slave ? "slave" : "master";
    if (!finite_in(d->det_threshold_m3, 1e-9, 1.0))
      errors.push_back(std::string("force mapping ") + who +
                       ": det_threshold_m3 must be within 1e-9 … 1");
    if (!finite_in(d->lambda_max_m, 1e-6, 1.0))
      errors.push_back(std::string("force mapping ") + who +
                       ": lambda_max_m must be within 1e-6 … 1 m");
  }
  for (std::size_t i = 0; i < 3; ++i)
    if (!finite_in(c.master_torque_scale[i], 0.0, 10.0))
      errors.push_back("force mapping: master_torque_scale axis " + std::to_string(i + 1) +
                       " must be within 0 … 10");
  if (c.box.enabled) {
    if (!c.box.min_m.allFinite() || !c.box.max_m.allFinite() ||
        (c.box.min_m.array() >= c.box.max_m.array()).any())
      errors.push_back("task box: need finite min < max on every axis");
    if (!finite_in(c.box.stiffness_n_per_m, 0, 1e5) || !finite_in(c.box.damping_n_s_per_m, 0, 1e4))
      errors.push_back("task box: stiffness within 0 … 1e5 N/m, damping within 0 … 1e4 N·s/m");
  }
  return errors;
}

}  // namespace rtms::control
