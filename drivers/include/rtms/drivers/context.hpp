#pragma once
// What opening a driver is given (DriverContext) and what checking one finds
// (DriverCheck): shared by the real drivers (drivers/), the simulators (sim/) and the
// registry that picks between them (registry/).

#include <any>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rtms/drivers/canopen/bus_budget.hpp"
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

/// What checking a driver's parameters found besides their validity: the cyclic CAN
/// traffic of a CANopen driver (its nodes on each interface it uses), nothing for the
/// others.
struct DriverCheck {
  std::vector<can::BusUse> can;
  /// A CANopen driver's start-up plan held against each node's EDS (canopen/plan_check.hpp):
  /// a header line per node, then one line per step (indented), and the periods a drive
  /// accepts; without an EDS, one line saying what could not be verified.
  std::vector<std::string> plan_lines;
  /// The plan's failures, each naming the node, the object and the fix.
  std::vector<std::string> plan_errors;
};

}  // namespace rtms::drivers
