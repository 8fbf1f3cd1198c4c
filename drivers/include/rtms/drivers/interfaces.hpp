#pragma once
// The three kinds of driver the executive talks to (docs/architecture.md). Real hardware and
// simulated or replayed hardware implement the same interfaces, so the executive never
// knows which it has.
//
// Life cycle: a factory constructs the driver and opens it (set-up: may block, throw
// and allocate; it preallocates everything). After that every method is a cycle call:
// noexcept, allocation-free, never blocking — the allocation guard checks this in the
// tests. Angles in rad, torques in N·m, forces in N, times in ns of the monotonic clock.

#include <array>
#include <cstdint>
#include <string_view>

#include "rtms/kinematics/touch.hpp"
#include "rtms/kinematics/types.hpp"

namespace rtms::drivers {

using kinematics::JointVec;
using kinematics::Vec3;

/// Why a cycle call could not do its work.
enum class IoStatus : std::uint8_t {
  kOk,
  kStale,  ///< no new data this cycle; the last value is returned
  kFault,  ///< the device reports a fault (see the driver's fault code)
  kDown,   ///< the device or its bus is gone
  /// The device works but may not be used yet (a Touch that needs calibration): its
  /// values are not to be followed; HapticDevice::not_ready_reason() says why.
  kNotReady,
};

std::string_view to_string(IoStatus s) noexcept;

struct JointReading {
  JointVec q_rad = JointVec::Zero();
  JointVec qdot_rad_s = JointVec::Zero();
  bool qdot_valid = false;  ///< the device measures rates; otherwise the controller estimates
  std::uint64_t t_ns = 0;   ///< when the positions were sampled
};

class Encoder {
 public:
  virtual ~Encoder() = default;
  /// Called first thing in every cycle, right after the loop's wake-up and before read():
  /// a driver whose bus takes its SYNC at the cycle's start sends it here (CiA 406 alone
  /// on its bus, `sync_placement: cycle_start`). Default: nothing. rt-safe.
  virtual void cycle_start() noexcept {}
  /// The joint positions of this cycle. kStale returns the last good reading. rt-safe.
  virtual IoStatus read(JointReading& out) noexcept = 0;
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
};

/// A servo's view of itself, as the supervisor needs it.
struct ServoStatus {
  bool enabled = false;          ///< every axis is in operation and takes torque
  bool enabling = false;         ///< an enable request is in progress
  bool fault = false;            ///< a latched fault on some axis: torque is zero
  std::uint32_t fault_axes = 0;  ///< bit i: axis i+1 is faulted
  std::uint32_t fault_code = 0;  ///< the device's code (e.g. CiA 402 EMCY error code)
  /// Every axis's holding brake commanded closed (set_brakes) and confirmed by its drive;
  /// false for a servo without brake control.
  bool brakes_closed = false;
  /// After quick_stop(): every axis at standstill in its quick stop, or in the state its
  /// quick-stop option ends in, or in fault (it stopped by its own fault reaction).
  bool quick_stopped = false;
};

class Servo {
 public:
  virtual ~Servo() = default;
  /// Called first thing in every cycle, right after the loop's wake-up and before the
  /// encoder's read(): a driver whose bus takes its SYNC at the cycle's start sends it
  /// here (CiA 402, `sync_placement: cycle_start`). Default: nothing. rt-safe.
  virtual void cycle_start() noexcept {}
  /// Starts the enable sequence; progress shows in status(). rt-safe.
  virtual void enable() noexcept = 0;
  /// Torque to zero and power stage off. rt-safe.
  virtual void disable() noexcept = 0;
  /// Asks the device to clear a latched fault (only the supervisor calls this). rt-safe.
  virtual void reset_fault() noexcept = 0;
  /// Closes (true) or opens the holding brakes while the drives stay as they are: a stop
  /// closes them with the arm held, waits brake_engage_ns(), and only then disables.
  /// status().brakes_closed confirms it. Default: nothing (no brake control). rt-safe.
  virtual void set_brakes(bool closed) noexcept { (void)closed; }
  /// How long the brakes take to hold once closed (the longest axis's, from the config,
  /// not measured). < 0: the servo does not command its brakes (the default), so a stop
  /// disables at once and the drives' own brake outputs close them. rt-safe.
  [[nodiscard]] virtual std::int64_t brake_engage_ns() const noexcept { return -1; }
  /// The drives' own quick stop (CiA 402: controlword quick stop, reaction 0x605A),
  /// progress in status().quick_stopped; disable() ends it. Default: disable(). rt-safe.
  virtual void quick_stop() noexcept { disable(); }
  /// The torques of this cycle. Ignored (zero torque) unless enabled. rt-safe.
  virtual IoStatus command(const JointVec& torque_nm) noexcept = 0;
  [[nodiscard]] virtual ServoStatus status() const noexcept = 0;
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
};

struct HapticReading {
  JointVec angles_rad = JointVec::Zero();  ///< six joint angles in rtms's master convention
  std::uint32_t buttons = 0;               ///< bit i: button i + 1 pressed (bit 0: button 1)
  /// The stylus sits in its inkwell (HD_CURRENT_INKWELL_SWITCH): nobody holds it, and the
  /// slave never engages on it. A device without an inkwell reports false.
  bool in_inkwell = false;
  std::uint64_t t_ns = 0;
};

/// How far the device limits its force now, below its nominal maximum: the operator is
/// told (status, live view) when heat or the device's own warm-motor error holds it back.
struct HapticForceLimit {
  double limit_n = -1.0;  ///< the force it renders at most now (N); < 0: no such limit known
  bool thermal = false;   ///< held back ahead of overheating (the thermal guard)
  bool warm = false;      ///< the device reported warm motors (HD_WARM_MOTORS)
};

class HapticDevice {
 public:
  virtual ~HapticDevice() = default;
  virtual IoStatus read(HapticReading& out) noexcept = 0;
  /// Force at the tool point in the master base frame Σt0 (N). rt-safe.
  virtual IoStatus apply_force(const Vec3& force_n) noexcept = 0;
  /// Torques on the three actuated joints (N·m), for devices that take them. rt-safe.
  virtual IoStatus apply_joint_torque(const Vec3& torque_nm) noexcept = 0;
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
  /// While read() returns kNotReady: what the operator must do, as static text (empty
  /// otherwise). Any thread; rt-safe.
  [[nodiscard]] virtual std::string_view not_ready_reason() const noexcept { return {}; }
  /// The reaction goes to this device as joint torques (apply_joint_torque) rather than
  /// as a Cartesian force (the driver's configuration says which).
  [[nodiscard]] virtual bool wants_joint_torque() const noexcept { return false; }
  /// The angle convention read() applies and the device it is for; the master sends it
  /// with every sample. Default: identity angles, the Touch's link lengths, model "sim".
  [[nodiscard]] virtual kinematics::MasterConvention convention() const noexcept { return {}; }
  /// The force limit the device applies now. Any thread; rt-safe.
  [[nodiscard]] virtual HapticForceLimit force_limit() const noexcept { return {}; }
};

}  // namespace rtms::drivers
