#pragma once
// Factories of the compiled-in drivers (internal to rtms_drivers; registry.cpp lists them).

#include <memory>

#include "rtms/drivers/interfaces.hpp"
#include "rtms/drivers/params.hpp"
#include "rtms/drivers/registry.hpp"

namespace rtms::drivers::detail {

std::unique_ptr<Encoder> make_sim_encoder(const Params& p, DriverContext& ctx);
std::unique_ptr<Servo> make_sim_servo(const Params& p, DriverContext& ctx);
std::unique_ptr<Servo> make_cia402_servo(const Params& p, DriverContext& ctx);
std::unique_ptr<Encoder> make_cia406_encoder(const Params& p, DriverContext& ctx);
std::unique_ptr<HapticDevice> make_scripted_touch(const Params& p, DriverContext& ctx);
std::unique_ptr<HapticDevice> make_replay_touch(const Params& p, DriverContext& ctx);
/// Compiled only where OpenHaptics is found (RTMS_HAVE_OPENHAPTICS) or in its test build.
std::unique_ptr<HapticDevice> make_openhaptics_touch(const Params& p, DriverContext& ctx);

}  // namespace rtms::drivers::detail
