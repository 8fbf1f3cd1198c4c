#pragma once
// A stop that holds the arm: the sequence that takes any Servo from torque to disabled
// without letting a gravity-loaded axis fall while its holding brake engages.
//
//   normal stop (the servos enabled):  SETTLING — the caller keeps the drives enabled and
//       its PID holding θ (ControlMode::kHold) until every joint is at standstill;
//   fault stop (the servos enabled):   QUICK_STOPPING — the drives' own quick stop
//       (Servo::quick_stop, CiA 402 0x605A/0x6085) until they report standstill;
//   then CLOSING_BRAKES (Servo::set_brakes(true), until status().brakes_closed),
//   ENGAGING (torque kept for Servo::brake_engage_ns), and only then disable: DONE.
// A stop of servos that were not enabled, or of a servo without brake control
// (brake_engage_ns() < 0), disables at once, as a stop did before brakes were commanded.
// Every wait is bounded (standstill_timeout_ns, brakes_timeout_ns); a wait that runs out
// is logged (DriverLog) and the sequence goes on, so a stop always ends disabled.
//
// rt-safe: begin() and step() are noexcept, allocation-free and never block; the caller
// calls step() once per cycle after reading the encoder and the servo's status.

#include <array>
#include <cstdint>

#include "rtms/drivers/driver_log.hpp"
#include "rtms/drivers/interfaces.hpp"
#include "rtms/rt/clock.hpp"

namespace rtms::drivers {

enum class StopKind : std::uint8_t { kNormal, kFault };
enum class StopPhase : std::uint8_t {
  kIdle,
  kSettling,       ///< normal stop: held by the caller's PID until standstill
  kQuickStopping,  ///< fault stop: the drives' own quick stop until standstill
  kClosingBrakes,  ///< brakes commanded closed, waiting for the drives to confirm
  kEngaging,       ///< brakes confirmed, torque kept for brake_engage_ns
  kDone,           ///< disabled
};
[[nodiscard]] const char* to_string(StopKind k) noexcept;
[[nodiscard]] const char* to_string(StopPhase p) noexcept;

struct ServoStopConfig {
  /// Standstill: every joint within standstill_rad_s · standstill_ns of where it was at
  /// the window's start for standstill_ns (a window, not one cycle's difference: at
  /// 2.5 ms a single encoder count is already ≈ 0.5 °/s).
  double standstill_rad_s = 0.5 * 3.14159265358979323846 / 180.0;
  std::int64_t standstill_ns = 20 * rt::kNsPerMs;
  /// Bounds: the arm not at standstill by then, or the brakes not confirmed, go on anyway.
  std::int64_t standstill_timeout_ns = 2 * rt::kNsPerS;
  std::int64_t brakes_timeout_ns = 500 * rt::kNsPerMs;
};

/// What one stop did, for the summary. Times in ns from its start; −1: did not happen.
struct ServoStopReport {
  StopKind kind = StopKind::kNormal;
  bool held = false;  ///< false: disabled at once (servos off, or no brake control)
  std::int64_t started_ns = 0;
  std::int64_t standstill_after_ns = -1;
  std::int64_t brakes_closed_after_ns = -1;
  std::int64_t disabled_after_ns = -1;
  bool standstill_timed_out = false;
  bool brakes_timed_out = false;
  std::int64_t brake_engage_ns = -1;  ///< the servo's, waited
  /// The most each joint moved from where it was when the brakes were commanded (at once:
  /// when the stop began) until the last step() (rad).
  std::array<double, 6> sag_rad_max{};
};

class ServoStop {
 public:
  explicit ServoStop(const ServoStopConfig& config = {}) noexcept : config_(config) {}
  /// Where timeouts are logged (none by default). Set-up.
  void set_log(DriverLog* log) noexcept { log_ = log; }

  /// Begins a stop; `drives_on`: the servos were enabled (took torque) when it came.
  void begin(Servo& servo, StopKind kind, bool drives_on, std::int64_t now_ns,
             const JointVec& q_rad) noexcept;
  /// A fault during a normal stop's settling: the drives' own quick stop takes over.
  void escalate(Servo& servo, std::int64_t now_ns) noexcept;
  /// One cycle. rt-safe.
  void step(Servo& servo, const ServoStatus& st, std::int64_t now_ns,
            const JointVec& q_rad) noexcept;
  /// Back to idle (a new stop may begin); the report stays.
  void clear() noexcept { phase_ = StopPhase::kIdle; }

  [[nodiscard]] StopPhase phase() const noexcept { return phase_; }
  /// Begun and not yet disabled.
  [[nodiscard]] bool active() const noexcept {
    return phase_ != StopPhase::kIdle && phase_ != StopPhase::kDone;
  }
  /// The caller must keep the drives enabled and its PID holding θ (normal stop, until
  /// disabled).
  [[nodiscard]] bool holding() const noexcept {
    return active() && report_.kind == StopKind::kNormal;
  }
  [[nodiscard]] const ServoStopReport& report() const noexcept { return report_; }

 private:
  void go(StopPhase to, std::int64_t now_ns) noexcept;
  void disable(Servo& servo, std::int64_t now_ns) noexcept;
  [[nodiscard]] bool at_standstill(std::int64_t now_ns, const JointVec& q) noexcept;
  void note_sag(const JointVec& q) noexcept;
  void log_timeout(const char* what, std::int64_t now_ns) noexcept;

  ServoStopConfig config_;
  DriverLog* log_ = nullptr;
  StopPhase phase_ = StopPhase::kIdle;
  ServoStopReport report_{};
  std::int64_t phase_start_ns_ = 0;
  std::int64_t window_start_ns_ = 0;
  JointVec window_q_ = JointVec::Zero();
  JointVec sag_ref_q_ = JointVec::Zero();
  bool sag_tracking_ = false;
};

}  // namespace rtms::drivers
