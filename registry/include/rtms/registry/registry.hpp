#pragma once
// The compiled-in driver registry: the one place where the real devices' drivers
// (drivers/) and the simulators (sim/) meet. Every driver is one row of a table in
// registry/src/registry.cpp, chosen by name from the config; an unknown name is an error
// that lists the known ones. (A table rather than self-registering statics, which a
// static library's linker silently drops when nothing references them.)

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "rtms/drivers/context.hpp"
#include "rtms/drivers/interfaces.hpp"
#include "rtms/drivers/params.hpp"

namespace rtms::drivers {

struct DriverInfo {
  std::string_view name;
  DriverKind kind;
  std::string_view summary;
};

/// Every driver compiled into this build, in table order.
const std::vector<DriverInfo>& known_drivers();

/// Opens the driver `name` of the kind asked. Throws std::invalid_argument for an unknown
/// name (listing the known ones of that kind), ParamError for bad parameters, and
/// std::runtime_error when the device cannot be opened.
std::unique_ptr<Encoder> open_encoder(const std::string& name, const Params& params,
                                      DriverContext& ctx);
std::unique_ptr<Servo> open_servo(const std::string& name, const Params& params,
                                  DriverContext& ctx);
std::unique_ptr<HapticDevice> open_haptic(const std::string& name, const Params& params,
                                          DriverContext& ctx);

/// Reads `params` exactly as opening the driver `name` does, and fails as it would
/// (std::invalid_argument for an unknown name, ParamError for a bad parameter and for
/// one the driver does not know), but opens no device, socket or bus: what
/// `--check-config` runs before anything starts. `params` itself is left as it was.
/// Files a driver reads (the `sim` drivers' MJCF model, a replayed candump log) are not
/// looked for here: they are named when the driver opens. The `replay` Touch, whose
/// parameters are read as it loads its CSV, is not checked here at all.
DriverCheck check_driver(DriverKind kind, const std::string& name, const Params& params,
                         DriverContext& ctx);

/// The `--list-drivers` text: one line per driver, "kind  name  summary".
std::string list_drivers_text();

}  // namespace rtms::drivers
