#pragma once
// Reaction torque laws τ_d(q, q̇) for axes 1–3: what the slave "feels" at its limits.
//
// paper   — the seed's law (§6.2), kept for reproduction: τ_d = [0, −k_q2/|q2 − 85°|,
//           −k_q3/|q3 − 65°|] with angles in degrees. It is never zero and its stiffness
//           grows without bound at the pole; rtms bounds it by measuring the distance to
//           the pole as at least `min_distance_deg` (default 0.5°, so |τ2| ≤ 29 and
//           |τ3| ≤ 16 with the seed's gains) — finite everywhere, and identical to the
//           seed's law farther than that from the poles.
// barrier — zero outside an activation margin before each configured limit; inside it a
//           spring–damper on the penetration that only ever pushes away from the limit
//           (the damper may weaken the push but never turn it into a pull).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "rtms/kinematics/types.hpp"

namespace rtms::control {

using kinematics::JointVec;
using kinematics::Vec3;

enum class ReactionLaw : std::uint8_t { kPaper, kBarrier };

struct BarrierLimit {
  bool enabled = false;
  double limit_rad = 0.0;
};

struct BarrierAxisConfig {
  BarrierLimit lower;
  BarrierLimit upper;
  double margin_rad = 10.0 * 0.017453292519943295;  ///< active within 10° of the limit
  double stiffness_nm_per_rad = 6.0;
  double damping_nm_s_per_rad = 0.5;
};

struct ReactionLawConfig {
  ReactionLaw law = ReactionLaw::kBarrier;
  // paper
  double kq2 = 14.5;  ///< the seed's k_q2 (torque·deg)
  double kq3 = 8.0;   ///< the seed's k_q3 (torque·deg)
  double pole_q2_deg = 85.0;
  double pole_q3_deg = 65.0;
  double min_distance_deg = 0.5;
  // barrier, axes 1–3. Defaults: every limit of the slave's range, axis 2's upper at the
  // seed's target limit (+80°), the one the operator reaches first.
  std::array<BarrierAxisConfig, 3> barrier{};
  ReactionLawConfig();
};

/// Bit i set: axis i+1 is within the barrier margin of one of its configured limits
/// (independent of the law in use: where a limit is, not what the law does about it).
std::uint8_t active_limits(const ReactionLawConfig& c, const JointVec& q_rad) noexcept;

/// τ_d for axes 1–3 (N·m). q̇ is used by the barrier's damper only. rt-safe, finite for
/// every finite input.
Vec3 reaction_torque(const ReactionLawConfig& c, const JointVec& q_rad,
                     const JointVec& qdot_rad_s) noexcept;

std::vector<std::string> validate(const ReactionLawConfig& c);

}  // namespace rtms::control
