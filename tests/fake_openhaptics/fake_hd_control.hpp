#pragma once
// Test control of the fake HD library: set what the "device" reports, inject errors,
// run the servo callbacks, and read back what the driver called.

#include <array>
#include <string>
#include <vector>

namespace fake_hd {

struct State {
  std::array<double, 3> joint_angles{};
  std::array<double, 3> gimbal_angles{};
  int buttons = 0;
  std::array<double, 3> force{};         ///< last HD_CURRENT_FORCE set
  std::array<double, 3> joint_torque{};  ///< last HD_CURRENT_JOINT_TORQUE set (mN·m)
  bool initialised = false;
  bool force_enabled = false;
  bool scheduler_running = false;
  unsigned long scheduler_rate = 0;
  unsigned init_error = 0;         ///< next hdInitDevice fails with this code
  unsigned frame_error = 0;        ///< next hdEndFrame reports this code (once)
  std::vector<std::string> calls;  ///< every API call, in order
};

State& state();
void reset();
/// Runs every scheduled callback once, as the HD servo thread would each ms.
void tick();

}  // namespace fake_hd
