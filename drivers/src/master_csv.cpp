#include "rtms/drivers/master_csv.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace rtms::drivers {
namespace {

constexpr const char* kHeader = "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg";

[[noreturn]] void fail(const std::string& path, std::size_t line, std::size_t col,
                       const std::string& what) {
  std::ostringstream m;
  m << path << ":" << line << ":" << col << ": " << what;
  throw std::runtime_error(m.str());
}

}  // namespace

MasterTrack::MasterTrack(std::vector<double> t_s, std::vector<kinematics::JointVec> angles_rad)
    : t_(std::move(t_s)), q_(std::move(angles_rad)) {
  if (t_.empty() || t_.size() != q_.size())
    throw std::invalid_argument("MasterTrack: need ≥ 1 row, as many times as rows");
}

MasterTrack MasterTrack::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the master CSV");
  std::string line;
  std::size_t n = 0;
  std::vector<double> t;
  std::vector<kinematics::JointVec> q;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (n == 1) {
      if (line != kHeader)
        fail(path, 1, 1, std::string("expected the header '") + kHeader + "', got '" + line + "'");
      continue;
    }
    if (line.empty()) continue;
    double values[7];
    std::size_t pos = 0;
    for (int c = 0; c < 7; ++c) {
      const std::size_t end = line.find(',', pos);
      const std::size_t stop = end == std::string::npos ? line.size() : end;
      if (c < 6 && end == std::string::npos)
        fail(path, n, line.size() + 1,
             "expected 7 comma-separated columns, found " + std::to_string(c + 1));
      const char* first = line.data() + pos;
      const char* last = line.data() + stop;
      while (first < last && *first == ' ') ++first;
      while (last > first && last[-1] == ' ') --last;
      if (first < last && *first == '+') ++first;
      const auto [ptr, ec] = std::from_chars(first, last, values[c]);
      if (ec != std::errc() || ptr != last || first == last || !std::isfinite(values[c]))
        fail(path, n, pos + 1,
             "column " + std::to_string(c + 1) + ": expected a finite number, got '" +
                 line.substr(pos, stop - pos) + "'");
      if (c == 6 && end != std::string::npos)
        fail(path, n, end + 1, "expected 7 columns, found more");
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
  }
  if (n == 0) fail(path, 1, 1, std::string("empty file; expected the header '") + kHeader + "'");
  if (t.empty()) fail(path, n, 1, "no samples after the header");
  return MasterTrack(std::move(t), std::move(q));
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

}  // namespace rtms::drivers
