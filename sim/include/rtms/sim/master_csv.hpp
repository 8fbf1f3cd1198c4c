#pragma once
// Recorded Touch angles and buttons: a CSV with the header
// `t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg` or, with the stylus buttons,
// `t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg,buttons`, and one row per sample with as
// many columns as the header, times strictly increasing. `buttons` is the bit mask of the
// buttons held (bit 0 button 1, bit 1 button 2), a decimal integer 0…255; without the
// column no button is ever held. Loading is set-up (throws with the file, line and
// column of the first defect); sampling is rt-safe: angles linear between rows, buttons
// a step (a press has no "half"), both held at the ends. Used by the `replay` Touch
// driver and by rtms-replay.

#include <cstdint>
#include <string>
#include <vector>

#include "rtms/kinematics/types.hpp"

namespace rtms::drivers {

class MasterTrack {
 public:
  /// Throws std::runtime_error "file:line:col: what was expected, what was found".
  static MasterTrack load(const std::string& path);
  /// From rows already in memory (t_s, angles in rad, and optionally one button mask per
  /// row as in HapticReading::buttons); tests and tools. No masks: has_buttons() is false.
  MasterTrack(std::vector<double> t_s, std::vector<kinematics::JointVec> angles_rad,
              std::vector<std::uint32_t> buttons = {});

  /// The angles at t_s (rad), interpolated; clamped to the first/last row. rt-safe.
  [[nodiscard]] kinematics::JointVec sample(double t_s) const noexcept;
  /// The buttons of the last row at or before t_s; before the first row the first row's.
  /// 0 when the track has none. rt-safe: a binary search, no allocation, no state.
  [[nodiscard]] std::uint32_t buttons_at(double t_s) const noexcept;
  /// Whether the track carries buttons (the file had the `buttons` column).
  [[nodiscard]] bool has_buttons() const noexcept { return !buttons_.empty(); }
  [[nodiscard]] double start_s() const noexcept { return t_.front(); }
  [[nodiscard]] double end_s() const noexcept { return t_.back(); }
  [[nodiscard]] std::size_t rows() const noexcept { return t_.size(); }

 private:
  std::vector<double> t_;
  std::vector<kinematics::JointVec> q_;
  std::vector<std::uint32_t> buttons_;  ///< empty, or one mask per row
  mutable std::size_t hint_ = 0;        ///< last interval found: replay walks forward
};

}  // namespace rtms::drivers
