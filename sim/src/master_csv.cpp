#include "rtms/sim/master_csv.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace rtms::drivers {
namespace {

constexpr const char* kHeader = "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg";
constexpr const char* kButtonsColumn = ",buttons";
constexpr int kAngleColumns = 7;  ///< t_s and six angles
/// The CSV's mask is a byte: the Touch has two buttons, and HD reports at most eight.
constexpr unsigned kMaxButtonsMask = 255;

[[noreturn]] void fail(const std::string& path, std::size_t line, std::size_t col,
                       const std::string& what) {
  std::ostringstream m;
  m << path << ":" << line << ":" << col << ": " << what;
  throw std::runtime_error(m.str());
}

}  // namespace

MasterTrack::MasterTrack(std::vector<double> t_s, std::vector<kinematics::JointVec> angles_rad,
                         std::vector<std::uint32_t> buttons)
    : t_(std::move(t_s)), q_(std::move(angles_rad)), buttons_(std::move(buttons)) {
  if (t_.empty() || t_.size() != q_.size())
    throw std::invalid_argument("MasterTrack: need ≥ 1 row, as many times as rows");
  if (!buttons_.empty() && buttons_.size() != t_.size())
    throw std::invalid_argument("MasterTrack: need no button masks or one per row");
}

MasterTrack MasterTrack::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the master CSV");
  const std::string with_buttons = std::string(kHeader) + kButtonsColumn;
  std::string line;
  std::size_t n = 0;
  int cols = kAngleColumns;
  std::vector<double> t;
  std::vector<kinematics::JointVec> q;
  std::vector<std::uint32_t> buttons;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (n == 1) {
      if (line == with_buttons)
        cols = kAngleColumns + 1;
      else if (line != kHeader)
        fail(path, 1, 1,
             std::string("expected the header '") + kHeader + "' (or with '" + kButtonsColumn +
                 "' after it), got '" + line + "'");
      continue;
    }
    if (line.empty()) continue;
    double values[kAngleColumns];
    unsigned mask = 0;
    std::size_t pos = 0;
    for (int c = 0; c < cols; ++c) {
      const std::size_t end = line.find(',', pos);
      const std::size_t stop = end == std::string::npos ? line.size() : end;
      if (c < cols - 1 && end == std::string::npos)
        fail(path, n, line.size() + 1,
             "expected " + std::to_string(cols) + " comma-separated columns, found " +
                 std::to_string(c + 1));
      const char* first = line.data() + pos;
      const char* last = line.data() + stop;
      while (first < last && *first == ' ') ++first;
      while (last > first && last[-1] == ' ') --last;
      if (c < kAngleColumns) {
        if (first < last && *first == '+') ++first;
        const auto [ptr, ec] = std::from_chars(first, last, values[c]);
        if (ec != std::errc() || ptr != last || first == last || !std::isfinite(values[c]))
          fail(path, n, pos + 1,
               "column " + std::to_string(c + 1) + ": expected a finite number, got '" +
                   line.substr(pos, stop - pos) + "'");
      } else {
        // from_chars into an unsigned takes digits only: '-1' fails at once, and "1.5"
        // stops at the '.', which ptr != last refuses.
        const auto [ptr, ec] = std::from_chars(first, last, mask, 10);
        if (ec != std::errc() || ptr != last || first == last || mask > kMaxButtonsMask)
          fail(path, n, pos + 1,
               "column " + std::to_string(c + 1) +
                   " (buttons): expected an integer bit mask 0…255, got '" +
                   line.substr(pos, stop - pos) + "'");
      }
      if (c == cols - 1 && end != std::string::npos)
        fail(path, n, end + 1,
             "expected " + std::to_string(cols) + " columns, found more" +
                 (cols == kAngleColumns ? " (a buttons column needs '" +
                                              std::string(kButtonsColumn) + "' in the header)"
                                        : std::string()));
      pos = stop + 1;
    }
    if (!t.empty() && !(values[0] > t.back()))
      fail(path, n, 1,
           "t_s must increase strictly (" + std::to_string(values[0]) + " after " +
               std::to_string(t.back()) + ")");
    t.push_back(values[0]);
    kinematics::JointVec a;
    for (int i = 0; i < 6; ++i) a[i] = values[i + 1] * std::numbers::pi / 180.0;
    q.push_back(a);
    if (cols > kAngleColumns) buttons.push_back(mask);
  }
  if (n == 0) fail(path, 1, 1, std::string("empty file; expected the header '") + kHeader + "'");
  if (t.empty()) fail(path, n, 1, "no samples after the header");
  return MasterTrack(std::move(t), std::move(q), std::move(buttons));
}

kinematics::JointVec MasterTrack::sample(double t_s) const noexcept {
  if (!(t_s > t_.front())) return q_.front();
  if (t_s >= t_.back()) return q_.back();
  std::size_t i = hint_ < t_.size() - 1 && t_[hint_] <= t_s ? hint_ : 0;
  while (t_[i + 1] < t_s) ++i;  // bounded by rows(); replay moves a row or so per call
  hint_ = i;
  const double w = (t_s - t_[i]) / (t_[i + 1] - t_[i]);
  return (1.0 - w) * q_[i] + w * q_[i + 1];
}

std::uint32_t MasterTrack::buttons_at(double t_s) const noexcept {
  if (buttons_.empty()) return 0;
  if (!(t_s >= t_.front())) return buttons_.front();  // NaN too, as sample() does
  // The first row after t_s; the one before it is the last at or before t_s (≥ 1 exists).
  const auto after = std::upper_bound(t_.begin(), t_.end(), t_s);
  return buttons_[static_cast<std::size_t>(after - t_.begin()) - 1];
}

}  // namespace rtms::drivers
