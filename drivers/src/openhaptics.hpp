#pragma once
// The `openhaptics` Touch driver: 3D Systems' HD API behind rtms's HapticDevice.
//
// OpenHaptics runs its own 1 kHz servo thread; rtms's callback there reads the joint
// and gimbal angles and buttons, writes the newest commanded force (or joint torques),
// and checks hdGetError(). The callback and the rtms thread exchange data through two
// lock-free latest-value mailboxes, so neither ever waits for the other.
//
// Conventions: rtms's master angle i = sign_i · HD angle i + offset_i (HD joint angles
// 1–3, then gimbal angles 1–3, rad). Forces are in Σt0, which is the HD device frame,
// times a per-axis sign (a mirrored mounting); joint torques go to HD in mN·m.

#include <array>
#include <atomic>
#include <cstdint>

#include "rtms/drivers/interfaces.hpp"
#include "rtms/drivers/params.hpp"
#include "rtms/rt/mailbox.hpp"

namespace rtms::drivers {

struct OpenHapticsConfig {
  std::string device;  ///< HD device name; empty = HD_DEFAULT_DEVICE
  std::array<double, 6> angle_sign{1, 1, 1, 1, 1, 1};
  std::array<double, 6> angle_offset_rad{0, 0, 0, 0, 0, 0};
  std::array<double, 3> force_sign{1, 1, 1};
  unsigned long scheduler_rate_hz = 1000;
  static OpenHapticsConfig from_params(const Params& p);
};

struct OpenHapticsStats {
  std::uint64_t frames = 0;
  std::uint64_t max_force_errors = 0;     ///< HD_EXCEEDED_MAX_FORCE / _IMPULSE
  std::uint64_t max_velocity_errors = 0;  ///< HD_EXCEEDED_MAX_VELOCITY
  std::uint64_t other_errors = 0;         ///< device faults, communication errors
};

/// What crosses between HD's servo thread and the rtms thread.
struct OpenHapticsSample {
  std::array<double, 6> raw_rad{};
  std::int32_t buttons = 0;
  std::uint64_t frame = 0;
};
struct OpenHapticsCommand {
  std::array<double, 3> value{};
  bool joint_torque = false;  ///< value is joint torque (N·m), else force (N)
};

class OpenHapticsTouch final : public HapticDevice {
 public:
  /// Initialises the device and starts HD's scheduler; throws naming HD's error code.
  explicit OpenHapticsTouch(const OpenHapticsConfig& config);
  ~OpenHapticsTouch() override;
  OpenHapticsTouch(const OpenHapticsTouch&) = delete;
  OpenHapticsTouch& operator=(const OpenHapticsTouch&) = delete;

  IoStatus read(HapticReading& out) noexcept override;
  IoStatus apply_force(const Vec3& force_n) noexcept override;
  IoStatus apply_joint_torque(const Vec3& torque_nm) noexcept override;
  [[nodiscard]] std::string_view name() const noexcept override { return "openhaptics"; }
  [[nodiscard]] OpenHapticsStats stats() const noexcept;

  /// HD's servo-thread callback; public for the C trampoline only.
  void servo_frame() noexcept;

 private:
  using Sample = OpenHapticsSample;
  using Command = OpenHapticsCommand;

  OpenHapticsConfig config_;
  unsigned int device_ = 0;
  unsigned long handle_ = 0;
  rt::Mailbox<Sample> samples_;
  rt::Mailbox<Command> commands_;
  Command command_{};  // the servo thread's copy
  Sample last_{};      // the rtms thread's copy
  std::atomic<std::uint64_t> frames_{0}, max_force_{0}, max_velocity_{0}, other_{0};
  std::atomic<bool> device_fault_{false};
};

}  // namespace rtms::drivers
