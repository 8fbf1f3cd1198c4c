#pragma once
// Recorded Touch angles: a CSV with the header `t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg`
// and one row per sample, times strictly increasing. Loading is set-up (throws with the
// file, line and column of the first defect); sampling is rt-safe, linear between
// rows and held at the ends. Used by the `replay` Touch driver and by rtms-replay.

#include <string>
#include <vector>

#include "rtms/kinematics/types.hpp"

namespace rtms::drivers {

class MasterTrack {
 public:
  /// Throws std::runtime_error "file:line:col: what was expected, what was found".
  static MasterTrack load(const std::string& path);
  /// From rows already in memory (t_s, angles in rad); tests and tools.
  MasterTrack(std::vector<double> t_s, std::vector<kinematics::JointVec> angles_rad);

  /// The angles at t_s (rad), interpolated; clamped to the first/last row. rt-safe.
  [[nodiscard]] kinematics::JointVec sample(double t_s) const noexcept;
  [[nodiscard]] double start_s() const noexcept { return t_.front(); }
  [[nodiscard]] double end_s() const noexcept { return t_.back(); }
  [[nodiscard]] std::size_t rows() const noexcept { return t_.size(); }

 private:
  std::vector<double> t_;
  std::vector<kinematics::JointVec> q_;
  mutable std::size_t hint_ = 0;  ///< last interval found: replay walks forward
};

}  // namespace rtms::drivers
