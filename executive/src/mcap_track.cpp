#include "rtms/executive/mcap_track.hpp"

#include <cmath>
#include <stdexcept>
#include <vector>

#include "rtms/control/limits.hpp"
#include "rtms/executive/json.hpp"
#include "rtms/mcap/reader.hpp"

namespace rtms::executive {

drivers::MasterTrack master_track_from_mcap(const std::string& path) {
  mcap::Reader reader(path);
  std::string topic;
  std::uint16_t channel = 0;
  for (const char* t : {"/rtms/slave/cycle", "/rtms/master/cycle"}) {
    for (const auto& [id, c] : reader.summary().channels)
      if (c.topic == t) {
        topic = t;
        channel = id;
        break;
      }
    if (!topic.empty()) break;
  }
  if (topic.empty())
    throw std::runtime_error(path + ": no /rtms/slave/cycle or /rtms/master/cycle channel; is it " +
                             "an rtms recording (telemetry.format: mcap)?");
  std::vector<double> t_s;
  std::vector<kinematics::JointVec> angles;
  std::vector<std::uint32_t> buttons;
  std::uint64_t index = 0;
  reader.for_each_message([&](const mcap::Message& m) {
    if (m.channel_id != channel) return;
    const std::string where = path + ": " + topic + " message " + std::to_string(index++);
    const Json j = Json::parse(m.data, nullptr, false);
    if (j.is_discarded() || !j.is_object()) throw std::runtime_error(where + ": not a JSON object");
    const auto number = [&](const char* key) {
      const auto it = j.find(key);
      if (it == j.end() || !it->is_number() || !std::isfinite(it->get<double>()))
        throw std::runtime_error(where + ": '" + key + "' missing or not a finite number");
      return it->get<double>();
    };
    const double t = number("t_s");
    if (!t_s.empty() && !(t > t_s.back()))
      throw std::runtime_error(where + ": t_s " + std::to_string(t) +
                               " is not after the previous " + std::to_string(t_s.back()));
    kinematics::JointVec q;
    for (int i = 0; i < 6; ++i) {
      const std::string key = "m" + std::to_string(i + 1) + "_deg";
      q[i] = number(key.c_str()) * control::kDegToRad;
    }
    const double b = number("buttons");
    if (b < 0 || b > 255 || b != std::floor(b))
      throw std::runtime_error(where + ": buttons " + std::to_string(b) + " is not a mask 0…255");
    t_s.push_back(t);
    angles.push_back(q);
    buttons.push_back(static_cast<std::uint32_t>(b));
  });
  if (t_s.size() < 2)
    throw std::runtime_error(path + ": " + topic + " has " + std::to_string(t_s.size()) +
                             " message(s); a track needs at least 2");
  return drivers::MasterTrack(std::move(t_s), std::move(angles), std::move(buttons));
}

}  // namespace rtms::executive
