#pragma once
// Factories of the compiled-in drivers (internal to rtms_drivers; registry.cpp lists them).

#include <memory>
#include <string>

#include "rtms/drivers/interfaces.hpp"
#include "rtms/drivers/params.hpp"
#include "rtms/drivers/registry.hpp"

#include "rtms/drivers/sim_arm.hpp"

namespace rtms::drivers::detail {

/// The simulated arm's settings from `prefix`model, initial_q_deg, encoder_counts_per_rev
/// (reads them; loads nothing).
SimArmConfig sim_arm_config(const Params& p, DriverContext& ctx, const std::string& prefix);
/// The simulated arm every sim driver and the virtual rig share (DriverContext "sim-arm"),
/// made from `prefix`model / initial_q_deg / encoder_counts_per_rev by the first driver
/// that asks. ParamError when a later driver states different values.
std::shared_ptr<SimArm> shared_sim_arm(const Params& p, DriverContext& ctx,
                                       const std::string& prefix);

std::unique_ptr<Encoder> make_sim_encoder(const Params& p, DriverContext& ctx);
/// The sim drivers' parameters read as opening reads them, the model file named (not loaded).
DriverCheck check_sim_encoder(const Params& p, DriverContext& ctx);
DriverCheck check_sim_servo(const Params& p, DriverContext& ctx);
std::unique_ptr<Servo> make_sim_servo(const Params& p, DriverContext& ctx);
std::unique_ptr<Servo> make_cia402_servo(const Params& p, DriverContext& ctx);
std::unique_ptr<Encoder> make_cia406_encoder(const Params& p, DriverContext& ctx);
std::unique_ptr<HapticDevice> make_scripted_touch(const Params& p, DriverContext& ctx);
std::unique_ptr<HapticDevice> make_replay_touch(const Params& p, DriverContext& ctx);
/// Compiled only where OpenHaptics is found (RTMS_HAVE_OPENHAPTICS) or in its test build.
std::unique_ptr<HapticDevice> make_openhaptics_touch(const Params& p, DriverContext& ctx);

}  // namespace rtms::drivers::detail
