#include "rtms/drivers/servo_stop.hpp"

#include <algorithm>
#include <cmath>

namespace rtms::drivers {

const char* to_string(StopKind k) noexcept {
  switch (k) {
    case StopKind::kNormal:
      return "normal";
    case StopKind::kFault:
      return "fault";
  }
  return "?";
}

const char* to_string(StopPhase p) noexcept {
  switch (p) {
    case StopPhase::kIdle:
      return "idle";
    case StopPhase::kSettling:
      return "settling";
    case StopPhase::kQuickStopping:
      return "quick-stopping";
    case StopPhase::kClosingBrakes:
      return "closing-brakes";
    case StopPhase::kEngaging:
      return "engaging";
    case StopPhase::kDone:
      return "done";
  }
  return "?";
}

void ServoStop::begin(Servo& servo, StopKind kind, bool drives_on, std::int64_t now_ns,
                      const JointVec& q_rad) noexcept {
  report_ = ServoStopReport{};
  report_.kind = kind;
  report_.started_ns = now_ns;
  report_.brake_engage_ns = servo.brake_engage_ns();
  window_start_ns_ = now_ns;
  window_q_ = q_rad;
  sag_ref_q_ = q_rad;
  sag_tracking_ = true;
  // Nothing holds the arm now (the servos are off), or nothing can close the brakes with
  // it held: disable at once, and the drives' own brake outputs close them.
  if (!drives_on || report_.brake_engage_ns < 0) {
    disable(servo, now_ns);
    return;
  }
  report_.held = true;
  sag_tracking_ = false;  // from the brakes' command on
  if (kind == StopKind::kFault) {
    servo.quick_stop();
    go(StopPhase::kQuickStopping, now_ns);
  } else {
    go(StopPhase::kSettling, now_ns);
  }
}

void ServoStop::escalate(Servo& servo, std::int64_t now_ns) noexcept {
  if (phase_ != StopPhase::kSettling) return;
  report_.kind = StopKind::kFault;
  servo.quick_stop();
  go(StopPhase::kQuickStopping, now_ns);
}

void ServoStop::go(StopPhase to, std::int64_t now_ns) noexcept {
  phase_ = to;
  phase_start_ns_ = now_ns;
}

void ServoStop::disable(Servo& servo, std::int64_t now_ns) noexcept {
  servo.disable();
  report_.disabled_after_ns = now_ns - report_.started_ns;
  go(StopPhase::kDone, now_ns);
}

bool ServoStop::at_standstill(std::int64_t now_ns, const JointVec& q) noexcept {
  const double band_rad = config_.standstill_rad_s * rt::ns_to_s(config_.standstill_ns);
  for (int i = 0; i < 6; ++i) {
    if (std::abs(q[i] - window_q_[i]) > band_rad) {
      // Still moving: the window starts again here.
      window_q_ = q;
      window_start_ns_ = now_ns;
      return false;
    }
  }
  return now_ns - window_start_ns_ >= config_.standstill_ns;
}

void ServoStop::note_sag(const JointVec& q) noexcept {
  if (!sag_tracking_) return;
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const double d = std::abs(q[i] - sag_ref_q_[i]);
    if (std::isfinite(d)) report_.sag_rad_max[k] = std::max(report_.sag_rad_max[k], d);
  }
}

void ServoStop::log_timeout(const char* what, std::int64_t now_ns) noexcept {
  if (log_ == nullptr) return;
  LogLine line;
  line.t_ns = now_ns;
  line.warning = true;
  line.add("stop (").add(to_string(report_.kind)).add("): ").add(what);
  (void)log_->push(line);
}

void ServoStop::step(Servo& servo, const ServoStatus& st, std::int64_t now_ns,
                     const JointVec& q_rad) noexcept {
  note_sag(q_rad);
  const std::int64_t in_phase = now_ns - phase_start_ns_;
  const std::int64_t since_start = now_ns - report_.started_ns;
  bool stood = false;
  switch (phase_) {
    case StopPhase::kIdle:
    case StopPhase::kDone:
      return;
    case StopPhase::kSettling:
      // A servo that dropped out (off, not by us) holds nothing: no reason to wait.
      stood = at_standstill(now_ns, q_rad) || (!st.enabled && !st.fault);
      if (!stood && in_phase > config_.standstill_timeout_ns) {
        report_.standstill_timed_out = true;
        log_timeout("the arm not at standstill within the timeout; closing the brakes", now_ns);
        stood = true;
      }
      break;
    case StopPhase::kQuickStopping:
      stood = st.quick_stopped;
      if (!stood && in_phase > config_.standstill_timeout_ns) {
        report_.standstill_timed_out = true;
        log_timeout(
            "the drives' quick stop not at standstill within the timeout; closing "
            "the brakes",
            now_ns);
        stood = true;
      }
      break;
    case StopPhase::kClosingBrakes:
      if (st.brakes_closed || in_phase > config_.brakes_timeout_ns) {
        if (st.brakes_closed) {
          report_.brakes_closed_after_ns = since_start;
        } else {
          report_.brakes_timed_out = true;
          log_timeout(
              "the brakes not confirmed closed within the timeout; waiting their "
              "engage time, then disabling",
              now_ns);
        }
        go(StopPhase::kEngaging, now_ns);
      }
      break;
    case StopPhase::kEngaging:
      // Torque stays on until every brake holds by the config's engage time.
      if (in_phase >= report_.brake_engage_ns) disable(servo, now_ns);
      break;
  }
  if (!stood) return;
  report_.standstill_after_ns = since_start;
  servo.set_brakes(true);
  sag_ref_q_ = q_rad;
  sag_tracking_ = true;
  go(StopPhase::kClosingBrakes, now_ns);
}

}  // namespace rtms::drivers
