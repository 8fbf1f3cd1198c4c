#pragma once
// rtms-slave's commissioning modes (docs/programs.md, "Commissioning"): the bring-up
// (--bringup), the jog with its direction check (--jog AXIS) and the brake test
// (--brake-test AXIS). Each opens the config's CAN drivers without the control loop,
// runs on the main thread and exits; the logic is drivers/canopen/commissioning.hpp.

#include <cstddef>
#include <string>

#include "rtms/executive/program.hpp"

namespace rtms::executive {

struct CommissionRequest {
  enum class Mode : std::uint8_t { kNone, kBringup, kJog, kBrakeTest };
  Mode mode = Mode::kNone;
  std::size_t axis = 1;           ///< 1…6 (--jog/--brake-test)
  double torque_fraction = 0.05;  ///< of rated torque: 0x6072 and the jog's torque
  int direction = 1;              ///< +1 or −1, the joint's way
  double duration_s = 0.5;        ///< the torque's time
  std::string record_can_path;    ///< --record-can: the candump log
  bool ignore_bus_budget = false;
};

/// Runs `request` on the config of `cl` (its --set overrides applied). Returns the exit
/// code: 0 done and passed, 1 a node did not boot or an axis was refused, 2 a bad config.
int run_commissioning(const char* prog, const CommandLine& cl, const CommissionRequest& request);

}  // namespace rtms::executive
