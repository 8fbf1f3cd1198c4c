#pragma once
// Saturation and slew limiting of the force sent to the Touch (seed §6.3).
//
// Saturation: per axis |F| ≤ limit (the seed's clamp, which turns the force's direction
// when one axis saturates) or by norm ‖F‖ ≤ limit (scales the vector, keeps direction).
// Slew: every axis changes by at most slew·dt per step (0.002 N per 1 ms in the seed,
// scaled by the actual period). The step vector is scaled as a whole, so the largest
// axis change meets the bound and the others shrink in proportion: the change keeps
// its direction instead of being clipped axis by axis.

#include <cstdint>
#include <string>
#include <vector>

#include "rtms/kinematics/types.hpp"

namespace rtms::control {

using kinematics::Vec3;

enum class Saturation : std::uint8_t { kPerAxis, kNorm };

struct ForceLimiterConfig {
  Saturation mode = Saturation::kNorm;
  double limit_n = 3.3;          ///< Touch peak force (the seed)
  double slew_n_per_ms = 0.002;  ///< the seed's slew limit
};

struct ForceLimiterState {
  Vec3 last_n = Vec3::Zero();  ///< F_d of the previous step
};

struct ForceLimitResult {
  bool saturated = false;
  bool slewed = false;
};

/// Saturates the target (a non-finite target counts as zero), then slews from the last
/// output. rt-safe.
ForceLimitResult limit_force(const ForceLimiterConfig& c, ForceLimiterState& s,
                             const Vec3& target_n, double dt_s, Vec3& out_n) noexcept;

/// The saturation alone. rt-safe.
Vec3 saturate(const ForceLimiterConfig& c, const Vec3& f_n, bool& saturated) noexcept;

std::vector<std::string> validate(const ForceLimiterConfig& c);

}  // namespace rtms::control
