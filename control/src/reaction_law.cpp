#include "rtms/control/reaction_law.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "rtms/control/limits.hpp"
#include "rtms/kinematics/limits.hpp"

namespace rtms::control {

ReactionLawConfig::ReactionLawConfig() {
  for (std::size_t i = 0; i < 3; ++i) {
    barrier[i].lower = {true, kinematics::kHp3jRangeDeg[i].lower_deg * kDegToRad};
    barrier[i].upper = {true, kinematics::kHp3jRangeDeg[i].upper_deg * kDegToRad};
  }
  barrier[1].upper.limit_rad = kSeedAxis2UpperDeg * kDegToRad;
}

std::uint8_t active_limits(const ReactionLawConfig& c, const JointVec& q_rad) noexcept {
  std::uint8_t mask = 0;
  for (int i = 0; i < 3; ++i) {
    const auto& b = c.barrier[static_cast<std::size_t>(i)];
    const bool up = b.upper.enabled && q_rad[i] > b.upper.limit_rad - b.margin_rad;
    const bool lo = b.lower.enabled && q_rad[i] < b.lower.limit_rad + b.margin_rad;
    if (up || lo) mask = static_cast<std::uint8_t>(mask | (1u << i));
  }
  return mask;
}

namespace {

double paper_term(double k, double q_rad, double pole_deg, double min_distance_deg) noexcept {
  const double distance = std::max(std::abs(q_rad * kRadToDeg - pole_deg), min_distance_deg);
  return -k / distance;
}

}  // namespace

Vec3 reaction_torque(const ReactionLawConfig& c, const JointVec& q_rad,
                     const JointVec& qdot_rad_s) noexcept {
  Vec3 tau = Vec3::Zero();
  if (c.law == ReactionLaw::kPaper) {
    tau[1] = paper_term(c.kq2, q_rad[1], c.pole_q2_deg, c.min_distance_deg);
    tau[2] = paper_term(c.kq3, q_rad[2], c.pole_q3_deg, c.min_distance_deg);
    return tau;
  }
  for (int i = 0; i < 3; ++i) {
    const auto& b = c.barrier[static_cast<std::size_t>(i)];
    const double q = q_rad[i];
    const double v = qdot_rad_s[i];
    if (b.upper.enabled) {
      const double depth = q - (b.upper.limit_rad - b.margin_rad);
      if (depth > 0.0)
        tau[i] -= std::max(0.0, b.stiffness_nm_per_rad * depth + b.damping_nm_s_per_rad * v);
    }
    if (b.lower.enabled) {
      const double depth = (b.lower.limit_rad + b.margin_rad) - q;
      if (depth > 0.0)
        tau[i] += std::max(0.0, b.stiffness_nm_per_rad * depth - b.damping_nm_s_per_rad * v);
    }
  }
  return tau;
}

std::vector<std::string> validate(const ReactionLawConfig& c) {
  std::vector<std::string> errors;
  auto bad = [&](const std::string& m) { errors.push_back("reaction: " + m); };
  auto finite_in = [](double v, double lo, double hi) {
    return std::isfinite(v) && v >= lo && v <= hi;
  };
  if (!finite_in(c.kq2, 0, 1e3) || !finite_in(c.kq3, 0, 1e3))
    bad("paper gains must be within 0 … 1000");
  if (!finite_in(c.pole_q2_deg, -180, 180) || !finite_in(c.pole_q3_deg, -180, 180))
    bad("paper poles must be within ±180°");
  if (!finite_in(c.min_distance_deg, 0.01, 45)) bad("min_distance_deg must be within 0.01 … 45°");
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& b = c.barrier[i];
    std::ostringstream m;
    m << "barrier axis " << i + 1 << ": ";
    if (!finite_in(b.margin_rad, 1e-4, 1.0)) bad(m.str() + "margin must be within 0.006 … 57°");
    if (!finite_in(b.stiffness_nm_per_rad, 0, 1e4))
      bad(m.str() + "stiffness must be within 0 … 1e4 N·m/rad");
    if (!finite_in(b.damping_nm_s_per_rad, 0, 1e3))
      bad(m.str() + "damping must be within 0 … 1e3 N·m·s/rad");
    if ((b.lower.enabled && !std::isfinite(b.lower.limit_rad)) ||
        (b.upper.enabled && !std::isfinite(b.upper.limit_rad)))
      bad(m.str() + "limits must be finite");
    else if (b.lower.enabled && b.upper.enabled &&
             b.lower.limit_rad + b.margin_rad >= b.upper.limit_rad - b.margin_rad)
      bad(m.str() + "the lower and upper margins overlap");
  }
  return errors;
}

}  // namespace rtms::control
