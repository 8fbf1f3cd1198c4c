#pragma once
// The CANopen drivers' factories (can_factories.cpp; internal to rtms_registry): the
// parameters of the `cia402` servo and the `cia406` encoder read into their configs, and
// the transport their bus runs on — SocketCAN, a candump replay, or the virtual rig's
// simulated devices (transport: sim).

#include <memory>

#include "rtms/drivers/context.hpp"
#include "rtms/drivers/interfaces.hpp"
#include "rtms/drivers/params.hpp"

namespace rtms::drivers::detail {

std::unique_ptr<Servo> make_cia402_servo(const Params& p, DriverContext& ctx);
std::unique_ptr<Encoder> make_cia406_encoder(const Params& p, DriverContext& ctx);
/// The `cia402` encoder: the cia402 servo's drives' own positions (0x6064), no bus of its
/// own; the servo, opened after it, fills in what it reads.
std::unique_ptr<Encoder> make_cia402_encoder(const Params& p, DriverContext& ctx);
/// The parse the factories run, opening nothing: the bus traffic each would put on its
/// interface.
DriverCheck check_cia402_servo(const Params& p, DriverContext& ctx);
DriverCheck check_cia406_encoder(const Params& p, DriverContext& ctx);
/// ParamError unless the servo checked before it (config::check_drivers checks the servo
/// first) is the cia402.
DriverCheck check_cia402_encoder(const Params& p, DriverContext& ctx);

}  // namespace rtms::drivers::detail
