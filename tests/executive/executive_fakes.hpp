#pragma once
// What the executive tests put between the executive and its drivers: decorators around
// the drivers the config opens (the simulated arm, the scripted Touch), so the cycle runs
// on the real driver code and the test injects faults and records what the cycle did.
//
// They model what the executive must react to as a driver reports it — an encoder that
// goes down or returns garbage, a reading beyond the hard stops, a Touch whose device
// faults — not how a real device gets there (bus timing, EMCY, calibration: the driver
// suites test those). Everything here runs on the test's thread, the one that runs the
// cycles on the virtual clock.

#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "rtms/drivers/can/monitor.hpp"
#include "rtms/drivers/interfaces.hpp"
#include "rtms/registry/registry.hpp"
#include "rtms/rt/clock.hpp"

namespace rtms::executive::testing {

/// Passes the inner encoder's readings through, unless told to fail or to shift them.
class FaultyEncoder final : public drivers::Encoder {
 public:
  enum class Mode { kPass, kDown, kFault, kNonFinite, kPin };

  explicit FaultyEncoder(std::unique_ptr<drivers::Encoder> inner) : inner_(std::move(inner)) {}

  Mode mode = Mode::kPass;
  /// kPin: joint pin_joint (0-based) reads pin_rad whatever the arm does.
  int pin_joint = 0;
  double pin_rad = 0.0;

  /// Reads number slow_first … slow_first + slow_count − 1 (the first read, 0, is the
  /// executive's own before the first cycle) each take slow_ns on `clock`: their cycles
  /// overrun on the virtual clock as a stalled host's would.
  rt::VirtualClock* clock = nullptr;
  std::uint64_t slow_first = 0, slow_count = 0;
  std::int64_t slow_ns = 0;

  void cycle_start() noexcept override { inner_->cycle_start(); }
  drivers::IoStatus read(drivers::JointReading& out) noexcept override {
    const drivers::IoStatus s = inner_->read(out);
    if (clock != nullptr && reads_ >= slow_first && reads_ - slow_first < slow_count)
      clock->advance_ns(slow_ns);
    ++reads_;
    switch (mode) {
      case Mode::kPass:
        return s;
      case Mode::kDown:
        return drivers::IoStatus::kDown;
      case Mode::kFault:
        return drivers::IoStatus::kFault;
      case Mode::kNonFinite:
        out.q_rad[2] = std::numeric_limits<double>::quiet_NaN();
        return s;
      case Mode::kPin:
        out.q_rad[pin_joint] = pin_rad;
        return s;
    }
    return s;
  }
  [[nodiscard]] std::string_view name() const noexcept override { return "faulty-encoder"; }
  [[nodiscard]] std::uint64_t reads() const noexcept { return reads_; }

 private:
  std::unique_ptr<drivers::Encoder> inner_;
  std::uint64_t reads_ = 0;
};

/// Records every command and every enable/disable the cycle sends to the inner servo.
class RecordingServo final : public drivers::Servo {
 public:
  explicit RecordingServo(std::unique_ptr<drivers::Servo> inner) : inner_(std::move(inner)) {
    commands.reserve(40'000);  // the cycle must not be the one that allocates
  }

  std::vector<drivers::JointVec> commands;  ///< one per cycle, as the cycle sent it
  std::uint64_t enables = 0, disables = 0, quick_stops = 0;

  void enable() noexcept override {
    ++enables;
    inner_->enable();
  }
  void disable() noexcept override {
    ++disables;
    inner_->disable();
  }
  void reset_fault() noexcept override { inner_->reset_fault(); }
  void set_brakes(bool closed) noexcept override { inner_->set_brakes(closed); }
  [[nodiscard]] std::int64_t brake_engage_ns() const noexcept override {
    return inner_->brake_engage_ns();
  }
  void quick_stop() noexcept override {
    ++quick_stops;
    inner_->quick_stop();
  }
  void cycle_start() noexcept override { inner_->cycle_start(); }
  drivers::IoStatus command(const drivers::JointVec& torque_nm) noexcept override {
    if (commands.size() < commands.capacity()) commands.push_back(torque_nm);
    return inner_->command(torque_nm);
  }
  [[nodiscard]] drivers::ServoStatus status() const noexcept override { return inner_->status(); }
  [[nodiscard]] std::string_view name() const noexcept override { return "recording-servo"; }

 private:
  std::unique_ptr<drivers::Servo> inner_;
};

/// The scripted Touch, with a device fault on demand and every rendered force recorded.
class RecordingHaptic final : public drivers::HapticDevice {
 public:
  explicit RecordingHaptic(std::unique_ptr<drivers::HapticDevice> inner)
      : inner_(std::move(inner)) {
    forces.reserve(40'000);
    torques.reserve(40'000);
  }

  bool device_fault = false;           ///< read() reports kFault
  bool not_ready = false;              ///< read() reports kNotReady (needs calibration)
  bool joint_torque = false;           ///< the device asks for joint torques
  std::vector<drivers::Vec3> torques;  ///< one per cycle, when it does
  std::uint32_t buttons = 0;           ///< read() reports these buttons
  std::vector<drivers::Vec3> forces;   ///< one per cycle

  drivers::IoStatus read(drivers::HapticReading& out) noexcept override {
    const drivers::IoStatus s = inner_->read(out);
    out.buttons = buttons;
    if (device_fault) return drivers::IoStatus::kFault;
    return not_ready ? drivers::IoStatus::kNotReady : s;
  }
  [[nodiscard]] std::string_view not_ready_reason() const noexcept override {
    return not_ready ? "calibrating: put the stylus in the inkwell" : "";
  }
  drivers::IoStatus apply_force(const drivers::Vec3& force_n) noexcept override {
    if (forces.size() < forces.capacity()) forces.push_back(force_n);
    return inner_->apply_force(force_n);
  }
  drivers::IoStatus apply_joint_torque(const drivers::Vec3& torque_nm) noexcept override {
    if (torques.size() < torques.capacity()) torques.push_back(torque_nm);
    return inner_->apply_joint_torque(torque_nm);
  }
  [[nodiscard]] bool wants_joint_torque() const noexcept override { return joint_torque; }
  [[nodiscard]] std::string_view name() const noexcept override { return "recording-haptic"; }
  drivers::HapticForceLimit limit{};  ///< force_limit() reports this
  [[nodiscard]] drivers::HapticForceLimit force_limit() const noexcept override { return limit; }

 private:
  std::unique_ptr<drivers::HapticDevice> inner_;
};

/// A CAN interface's monitor as the CANopen factories register one: a fixed report, and
/// the frames the test hands it as its recording. It records only when the context asked
/// for it at registration (DriverContext::record_can), as the factories' monitors do.
/// push() runs on the test's thread, pop_recorded() on the executive's writer thread.
class FakeBusMonitor final : public drivers::can::BusMonitor {
 public:
  FakeBusMonitor(drivers::can::BusReport report, bool recording)
      : report_(std::move(report)), recording_(recording) {}

  [[nodiscard]] drivers::can::BusReport report() const override { return report_; }
  [[nodiscard]] bool recording() const noexcept override { return recording_; }
  bool pop_recorded(drivers::can::RecordedFrame& out) noexcept override {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (frames_.empty()) return false;
    out = frames_.front();
    frames_.pop_front();
    ++popped_;
    return true;
  }
  [[nodiscard]] const std::string& interface() const noexcept override { return report_.interface; }

  /// A frame on the wire at t_ns, for the recording.
  void push(std::int64_t t_ns, const drivers::can::CanFrame& f) {
    const std::lock_guard<std::mutex> lock(mutex_);
    frames_.push_back({t_ns, f, drivers::can::Direction::kUnknown});
  }
  [[nodiscard]] std::size_t popped() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return popped_;
  }

 private:
  drivers::can::BusReport report_;
  bool recording_;
  mutable std::mutex mutex_;
  std::deque<drivers::can::RecordedFrame> frames_;
  std::size_t popped_ = 0;
};

/// Registers `monitors` in the context under kBusMonitorsKey, as the CAN factories do.
inline void register_monitors(drivers::DriverContext& ctx,
                              const std::vector<std::shared_ptr<FakeBusMonitor>>& monitors) {
  auto list = ctx.shared<drivers::can::BusMonitors>(
      drivers::can::kBusMonitorsKey, [] { return std::make_shared<drivers::can::BusMonitors>(); });
  for (const auto& m : monitors) list->list.push_back(m);
}

/// Waits for another thread's progress (a link thread's counter), not for a time: true
/// once `done` holds, false after 10 s without it.
inline bool wait_for(const std::function<bool()>& done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::yield();
  }
  return true;
}

}  // namespace rtms::executive::testing
