#pragma once
// The compiled-in driver registry. Every driver is one row of a table in
// drivers/src/registry.cpp, chosen by name from the config; an unknown name is an error
// that lists the known ones. (A table rather than self-registering statics, which a
// static library's linker silently drops when nothing references them.)

#include <any>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rtms/drivers/can/bus_budget.hpp"
#include "rtms/drivers/interfaces.hpp"
#include "rtms/drivers/params.hpp"
#include "rtms/rt/clock.hpp"

namespace rtms::drivers {

enum class DriverKind { kEncoder, kServo, kHaptic };
std::string_view to_string(DriverKind k) noexcept;

/// What opening a driver may need from outside itself: the loop period, and resources
/// that several drivers share (one simulated arm behind the `sim` encoder and servo; one
/// CAN bus behind the CiA 402 servo and the CiA 406 encoder).
class DriverContext {
 public:
  double period_s = 0.001;
  std::string config_dir = ".";  ///< relative file parameters resolve against this
  /// The CAN drivers record every frame of their interfaces for the executive to write
  /// as a candump log (`--record-can`; can/monitor.hpp). Set before opening them.
  bool record_can = false;

  /// The shared resource `key`, made by `make` on first use.
  template <typename T>
  std::shared_ptr<T> shared(const std::string& key,
                            const std::function<std::shared_ptr<T>()>& make) {
    auto it = shared_.find(key);
    if (it == shared_.end()) it = shared_.emplace(key, std::any(make())).first;
    return std::any_cast<std::shared_ptr<T>>(it->second);
  }
  /// The shared resource `key` if some driver made it, else null.
  template <typename T>
  std::shared_ptr<T> find(const std::string& key) const {
    const auto it = shared_.find(key);
    if (it == shared_.end()) return nullptr;
    return std::any_cast<std::shared_ptr<T>>(it->second);
  }
  /// Drivers that need time (CANopen timeouts, replayed logs) take it from this clock,
  /// the executive's own, so a virtual clock drives them too. Call before opening them;
  /// without it they use the real monotonic clock. The clock must outlive the drivers.
  void use_clock(rt::Clock& clock) {
    shared_.insert_or_assign(std::string(kClockKey),
                             std::any(std::shared_ptr<rt::Clock>(&clock, [](rt::Clock*) {})));
  }
  static constexpr const char* kClockKey = "clock";

  /// Resolves a path parameter against config_dir.
  [[nodiscard]] std::string resolve(const std::string& path) const;

 private:
  std::map<std::string, std::any> shared_;
};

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

/// What checking a driver's parameters found besides their validity: the cyclic CAN
/// traffic of a CANopen driver (its bus and nodes), nothing for the others.
struct DriverCheck {
  std::optional<can::BusUse> can;
};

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
