#pragma once
// The `openhaptics` Touch driver: 3D Systems' HD API behind rtms's HapticDevice.
//
// OpenHaptics runs its own 1 kHz servo thread; rtms's callback there (servo_frame)
// checks the calibration, reads the joint and gimbal angles and both buttons, renders
// the newest command while it is fresh, drains HD's error stack and reacts to each error.
// The callback and the rtms thread exchange data through lock-free latest-value
// mailboxes and atomics, so neither ever waits for the other; the callback never
// allocates, locks or throws.
//
// Per servo tick, in order:
//   calibration  hdCheckCalibration(); NEEDS_UPDATE → hdUpdateCalibration(the style the
//                device supports). Until it reads OK, read() returns kNotReady with
//                not_ready_reason() ("put the stylus in the inkwell") and nothing is
//                rendered.
//   freshness    a command not renewed for more than stale_ticks servo ticks renders zero
//                (counted); the rendered value always moves through the slew limiter, so
//                it never steps — not when it goes stale, not when it comes back.
//   limits       ‖F‖ ≤ min(force_limit_n, HD_NOMINAL_MAX_FORCE), read at start (a larger
//                configured limit is refused); HD_MAX_FORCE_CLAMPING is enabled too. Joint
//                torques ≤ torque_limit_mnm per joint.
//   errors       every error on HD's stack, each frame (hdGetError until HD_SUCCESS):
//                HD_WARM_MOTORS limits the force to warm_force_limit_n at once (the
//                rendered force is cut to it, not slewed) until no warm report came for
//                warm_clear_ms, then it rises back through the slew;
//                HD_EXCEEDED_MAX_FORCE/_IMPULSE/_VELOCITY (HD cut its output) fade the command to
//                zero and re-enable output only after cutout_holdoff_ms and once the commanded
//                force is below reenable_below_n — never in the frame of the cut-out;
//                HD_COMM_ERROR, HD_TIMER_ERROR, HD_FORCE_ERROR, HD_FRAME_ERROR are transient: a
//                fault only after comm_fault_frames frames in a row that report one; anything else
//                (HD_DEVICE_FAULT, …) latches a fault. Each is logged with its code and
//                hdGetErrorString() into the driver's own DriverLog ring (kTouchLogKey), whose only
//                producer is the servo thread (and set-up, before the scheduler starts); the
//                executive drains it.
//
// Conventions: rtms's master angle i = sign_i · HD angle i + offset_i (HD joint angles
// 1–3, then gimbal angles 1–3, rad). Forces are in Σt0, which is the HD device frame,
// times a per-axis sign (a mirrored mounting); joint torques (N·m from rtms) go to HD in
// mN·m, times the angle sign of their joint (a torque acts along the joint's own axis, so
// a joint whose angle rtms mirrors has its torque mirrored too).

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>

#include "rtms/drivers/context.hpp"
#include "rtms/drivers/driver_log.hpp"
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
  bool joint_torque_output = false;  ///< output: joint_torque (else force)
  /// Force limit (N); 0: the device's HD_NOMINAL_MAX_FORCE. Above that: refused.
  double force_limit_n = 0.0;
  double torque_limit_mnm = 300.0;  ///< per joint, joint-torque output
  int stale_ticks = 3;              ///< a command older than this renders zero
  double slew_n_per_ms = 0.002;     ///< (N per ms; mN·m per ms ×1000 for torques)
  double warm_force_limit_n = -1;   ///< under HD_WARM_MOTORS; < 0: nominal continuous
  int warm_clear_ms = 2000;         ///< no warm report this long: full force again
  int cutout_holdoff_ms = 500;      ///< after a max-force/velocity cut-out
  double reenable_below_n = 0.1;    ///< …and only once the command is this small
  int comm_fault_frames = 10;       ///< transient errors in a row that fault
  static OpenHapticsConfig from_params(const Params& p);
};

struct OpenHapticsStats {
  std::uint64_t frames = 0;
  std::uint64_t max_force_errors = 0;     ///< HD_EXCEEDED_MAX_FORCE / _IMPULSE
  std::uint64_t max_velocity_errors = 0;  ///< HD_EXCEEDED_MAX_VELOCITY
  std::uint64_t warm_errors = 0;          ///< HD_WARM_MOTORS reports
  std::uint64_t transient_errors = 0;     ///< HD_COMM_ERROR and the other transient ones
  std::uint64_t other_errors = 0;         ///< faults: HD_DEVICE_FAULT and the rest
  std::uint64_t stale_ticks = 0;          ///< servo ticks that rendered zero for a stale command
  std::uint64_t stale_episodes = 0;       ///< fresh → stale changes
  std::uint64_t reenables = 0;            ///< force output re-enabled after a cut-out
  std::uint64_t calibrations = 0;         ///< hdUpdateCalibration calls
};

/// What the device reported at start.
struct OpenHapticsLimits {
  double max_force_n = 0, max_continuous_force_n = 0, max_stiffness_n_mm = 0;
  double force_limit_n = 0;  ///< what the driver clamps to: min(config, nominal max)
  int calibration_styles = 0, calibration_style = 0;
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
  /// Initialises the device, reads its limits, starts HD's scheduler; throws naming HD's
  /// error code or the refused limit. `log` receives the driver's lines (null: none).
  OpenHapticsTouch(const OpenHapticsConfig& config, std::shared_ptr<DriverLog> driver_log);
  ~OpenHapticsTouch() override;
  OpenHapticsTouch(const OpenHapticsTouch&) = delete;
  OpenHapticsTouch& operator=(const OpenHapticsTouch&) = delete;

  IoStatus read(HapticReading& out) noexcept override;
  IoStatus apply_force(const Vec3& force_n) noexcept override;
  IoStatus apply_joint_torque(const Vec3& torque_nm) noexcept override;
  [[nodiscard]] std::string_view name() const noexcept override { return "openhaptics"; }
  [[nodiscard]] std::string_view not_ready_reason() const noexcept override;
  [[nodiscard]] bool wants_joint_torque() const noexcept override {
    return config_.joint_torque_output;
  }
  [[nodiscard]] OpenHapticsStats stats() const noexcept;
  [[nodiscard]] const OpenHapticsLimits& limits() const noexcept { return limits_; }
  [[nodiscard]] bool warm() const noexcept { return warm_.load(std::memory_order_relaxed); }
  [[nodiscard]] bool cut_out() const noexcept { return cutout_.load(std::memory_order_relaxed); }

  /// HD's servo-thread callback; public for the C trampoline only.
  void servo_frame() noexcept;

 private:
  using Sample = OpenHapticsSample;
  using Command = OpenHapticsCommand;

  void check_calibration(std::uint64_t tick) noexcept;
  // servo_frame()'s stages (openhaptics.cpp says what each one owns).
  bool take_command(std::uint64_t tick) noexcept;
  [[nodiscard]] std::array<double, 3> wanted_output(bool fresh, bool calibrated) const noexcept;
  void limit_output(std::uint64_t tick, std::array<double, 3>& want) noexcept;
  void hold_cut_out(std::uint64_t tick, std::array<double, 3>& want) noexcept;
  void render_output(bool fresh, bool calibrated, const std::array<double, 3>& want) noexcept;
  void drain_errors(std::uint64_t tick) noexcept;
  void log_error(std::uint64_t tick, unsigned code, int internal, const char* what) noexcept;
  void log(std::uint64_t tick, bool warning, const char* text) noexcept;

  OpenHapticsConfig config_;
  std::shared_ptr<DriverLog> log_;
  OpenHapticsLimits limits_;
  unsigned int device_ = 0;
  unsigned long handle_ = 0;
  rt::Mailbox<Sample> samples_;
  rt::Mailbox<Command> commands_;
  Sample last_{};  // the rtms thread's copy
  // The servo thread's own state.
  Command command_{};
  bool have_command_ = false, was_fresh_ = false, cut_ = false, had_warm_ = false;
  std::uint64_t command_tick_ = 0, cutout_tick_ = 0, warm_tick_ = 0;
  std::array<double, 3> out_{};  ///< the rendered value after the slew (N or mN·m)
  int transient_run_ = 0;
  unsigned last_cal_ = 0;
  struct LoggedCode {
    unsigned code = 0;
    std::uint64_t tick = 0;
  };
  std::array<LoggedCode, 8> logged_{};  ///< when each recent error code was last logged
  // Shared.
  std::atomic<unsigned> calibration_{0};
  std::atomic<std::uint64_t> frames_{0}, max_force_{0}, max_velocity_{0}, warm_count_{0},
      transient_{0}, other_{0}, stale_ticks_{0}, stale_episodes_{0}, reenables_{0},
      calibrations_{0};
  std::atomic<bool> device_fault_{false}, warm_{false}, cutout_{false};
};

namespace detail {
/// The registry's `openhaptics` row. Compiled only where OpenHaptics is found
/// (RTMS_HAVE_OPENHAPTICS) or in its test build against the fake HD library.
std::unique_ptr<HapticDevice> make_openhaptics_touch(const Params& p, DriverContext& ctx);
DriverCheck check_openhaptics(const Params& p, DriverContext& ctx);
}  // namespace detail

}  // namespace rtms::drivers
