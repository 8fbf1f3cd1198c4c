#include "rtms/drivers/touch/openhaptics.hpp"

#include <HD/hd.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "rtms/rt/clock.hpp"

namespace rtms::drivers {
namespace {

HDCallbackCode HDCALLBACK servo_trampoline(void* self) {
  static_cast<OpenHapticsTouch*>(self)->servo_frame();
  return HD_CALLBACK_CONTINUE;
}

void bump(std::atomic<std::uint64_t>& c) noexcept {
  c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
}

[[noreturn]] void hd_fail(const char* what, const HDErrorInfo& e) {
  std::ostringstream m;
  m << "openhaptics: " << what << " failed: HD error 0x" << std::hex << e.errorCode << " ("
    << hdGetErrorString(e.errorCode) << ", internal " << std::dec << e.internalErrorCode
    << "); is the Touch connected and configured (Touch_Setup)?";
  throw std::runtime_error(m.str());
}

enum class ErrorClass { kWarm, kMaxForce, kMaxVelocity, kTransient, kFault };

ErrorClass classify(HDerror c) noexcept {
  switch (c) {
    case HD_WARM_MOTORS:
      return ErrorClass::kWarm;
    case HD_EXCEEDED_MAX_FORCE:
    case HD_EXCEEDED_MAX_FORCE_IMPULSE:
      return ErrorClass::kMaxForce;
    case HD_EXCEEDED_MAX_VELOCITY:
      return ErrorClass::kMaxVelocity;
    case HD_COMM_ERROR:
    case HD_TIMER_ERROR:
    case HD_FORCE_ERROR:
    case HD_FRAME_ERROR:
      return ErrorClass::kTransient;
    default:
      return ErrorClass::kFault;
  }
}

double norm3(const std::array<double, 3>& v) noexcept {
  return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

/// Moves `out` towards `target` by at most `step` (the step's length; its direction kept).
void slew(std::array<double, 3>& out, const std::array<double, 3>& target, double step) noexcept {
  std::array<double, 3> d{target[0] - out[0], target[1] - out[1], target[2] - out[2]};
  const double n = norm3(d);
  const double k = n > step ? step / n : 1.0;
  for (std::size_t i = 0; i < 3; ++i) out[i] += k * d[i];
}

/// Errors drained per frame at most (HD's stack is bounded; a stuck stack never hangs
/// the servo thread).
constexpr int kMaxErrorsPerFrame = 16;
/// The same error code is logged at most once per this many ticks (HD_WARM_MOTORS comes
/// every frame while the motors are warm).
constexpr std::uint64_t kLogRepeatTicks = 1000;

}  // namespace

OpenHapticsConfig OpenHapticsConfig::from_params(const Params& p) {
  OpenHapticsConfig c;
  c.device = p.text("device", "");
  const auto sign = p.numbers("angle_sign", 6, {1, 1, 1, 1, 1, 1}, -1, 1);
  const auto off = p.numbers("angle_offset_deg", 6, {0, 0, 0, 0, 0, 0}, -360, 360);
  for (std::size_t i = 0; i < 6; ++i) {
    if (sign[i] != 1.0 && sign[i] != -1.0)
      throw ParamError(p.describe("angle_sign") + ": expected +1 or -1 per joint");
    c.angle_sign[i] = sign[i];
    c.angle_offset_rad[i] = off[i] * std::numbers::pi / 180.0;
  }
  const auto fs = p.numbers("force_sign", 3, {1, 1, 1}, -1, 1);
  for (std::size_t i = 0; i < 3; ++i) {
    if (fs[i] != 1.0 && fs[i] != -1.0)
      throw ParamError(p.describe("force_sign") + ": expected +1 or -1 per axis");
    c.force_sign[i] = fs[i];
  }
  c.scheduler_rate_hz = static_cast<unsigned long>(p.integer("scheduler_rate_hz", 1000, 500, 4000));
  c.joint_torque_output = p.choice("output", "force", {"force", "joint_torque"}) == "joint_torque";
  c.force_limit_n = p.number("force_limit_n", 0.0, 0.0, 100.0);
  c.torque_limit_mnm = p.number("torque_limit_mnm", 300.0, 0.0, 5000.0);
  c.stale_ticks = static_cast<int>(p.integer("stale_ticks", 3, 1, 1000));
  c.slew_n_per_ms = p.number("slew_n_per_ms", 0.002, 1e-6, 0.1);
  c.warm_force_limit_n = p.number("warm_force_limit_n", -1.0, -1.0, 100.0);
  c.warm_clear_ms = static_cast<int>(p.integer("warm_clear_ms", 2000, 1, 600'000));
  c.cutout_holdoff_ms = static_cast<int>(p.integer("cutout_holdoff_ms", 500, 1, 60'000));
  c.reenable_below_n = p.number("reenable_below_n", 0.1, 0.0, 100.0);
  c.comm_fault_frames = static_cast<int>(p.integer("comm_fault_frames", 10, 1, 100'000));
  return c;
}

OpenHapticsTouch::OpenHapticsTouch(const OpenHapticsConfig& config,
                                   std::shared_ptr<DriverLog> driver_log)
    : config_(config), log_(std::move(driver_log)) {
  device_ = hdInitDevice(config.device.empty() ? HD_DEFAULT_DEVICE : config.device.c_str());
  if (HDErrorInfo e = hdGetError(); HD_DEVICE_ERROR(e)) hd_fail("hdInitDevice", e);
  auto give_up = [this](const char* what, const HDErrorInfo& e) {
    hdDisableDevice(device_);
    hd_fail(what, e);
  };

  // The device's own limits.
  hdGetDoublev(HD_NOMINAL_MAX_FORCE, &limits_.max_force_n);
  hdGetDoublev(HD_NOMINAL_MAX_CONTINUOUS_FORCE, &limits_.max_continuous_force_n);
  hdGetDoublev(HD_NOMINAL_MAX_STIFFNESS, &limits_.max_stiffness_n_mm);
  HDint styles = 0;
  hdGetIntegerv(HD_CALIBRATION_STYLE, &styles);
  if (HDErrorInfo e = hdGetError(); HD_DEVICE_ERROR(e)) give_up("reading the device's limits", e);
  limits_.calibration_styles = styles;
  // The HD examples' preference: encoder reset (a manual reset position) is the most
  // precise, then the inkwell, then auto (the device calibrates as it moves).
  limits_.calibration_style = (styles & HD_CALIBRATION_ENCODER_RESET) ? HD_CALIBRATION_ENCODER_RESET
                              : (styles & HD_CALIBRATION_INKWELL)     ? HD_CALIBRATION_INKWELL
                                                                      : HD_CALIBRATION_AUTO;
  if (!(limits_.max_force_n > 0.0) || !std::isfinite(limits_.max_force_n)) {
    hdDisableDevice(device_);
    throw std::runtime_error("openhaptics: the device reports HD_NOMINAL_MAX_FORCE " +
                             std::to_string(limits_.max_force_n) + " N; refusing to run");
  }
  if (config_.force_limit_n > limits_.max_force_n) {
    hdDisableDevice(device_);
    throw ParamError("openhaptics: force_limit_n " + std::to_string(config_.force_limit_n) +
                     " N is above the device's HD_NOMINAL_MAX_FORCE " +
                     std::to_string(limits_.max_force_n) + " N");
  }
  limits_.force_limit_n = config_.force_limit_n > 0.0 ? config_.force_limit_n : limits_.max_force_n;
  if (config_.warm_force_limit_n < 0.0) config_.warm_force_limit_n = limits_.max_continuous_force_n;
  config_.warm_force_limit_n = std::min(config_.warm_force_limit_n, limits_.force_limit_n);
  {
    LogLine l;
    l.add("openhaptics: nominal max force ")
        .fixed(limits_.max_force_n, 3)
        .add(" N, continuous ")
        .fixed(limits_.max_continuous_force_n, 3)
        .add(" N, stiffness ")
        .fixed(limits_.max_stiffness_n_mm, 3)
        .add(" N/mm; rendering at most ")
        .fixed(limits_.force_limit_n, 3)
        .add(" N (")
        .fixed(config_.warm_force_limit_n, 3)
        .add(" N with warm motors), ")
        .add(config_.joint_torque_output ? "joint torques" : "Cartesian force")
        .add("; calibration styles ")
        .hex(static_cast<std::uint64_t>(styles), 1)
        .add(", using ")
        .add(limits_.calibration_style == HD_CALIBRATION_INKWELL ? "the inkwell"
             : limits_.calibration_style == HD_CALIBRATION_AUTO  ? "auto"
                                                                 : "encoder reset");
    if (log_) (void)log_->push(l);
  }

  hdEnable(HD_FORCE_OUTPUT);
  hdEnable(HD_MAX_FORCE_CLAMPING);
  hdSetSchedulerRate(config.scheduler_rate_hz);
  handle_ = hdScheduleAsynchronous(servo_trampoline, this, HD_MAX_SCHEDULER_PRIORITY);
  if (HDErrorInfo e = hdGetError(); HD_DEVICE_ERROR(e)) give_up("hdScheduleAsynchronous", e);
  hdStartScheduler();
  if (HDErrorInfo e = hdGetError(); HD_DEVICE_ERROR(e)) {
    hdUnschedule(handle_);
    give_up("hdStartScheduler", e);
  }
}

OpenHapticsTouch::~OpenHapticsTouch() {
  hdStopScheduler();
  hdUnschedule(handle_);
  hdDisable(HD_FORCE_OUTPUT);
  hdDisableDevice(device_);
}

void OpenHapticsTouch::log(std::uint64_t tick, bool warning, const char* text) noexcept {
  if (!log_) return;
  LogLine l;
  l.t_ns = static_cast<std::int64_t>(tick * static_cast<std::uint64_t>(rt::kNsPerS) /
                                     config_.scheduler_rate_hz);
  l.warning = warning;
  l.add("openhaptics: ").add(text);
  (void)log_->push(l);
}

void OpenHapticsTouch::log_error(std::uint64_t tick, unsigned code, int internal,
                                 const char* what) noexcept {
  if (!log_) return;
  // Each code at most once per kLogRepeatTicks, whatever else comes between.
  LoggedCode* slot = &logged_[0];
  for (LoggedCode& c : logged_) {
    if (c.code == code) {
      slot = &c;
      break;
    }
    if (c.tick < slot->tick) slot = &c;  // else the least recently logged is replaced
  }
  if (slot->code == code && slot->tick != 0 && tick - slot->tick < kLogRepeatTicks) return;
  *slot = {code, tick};
  LogLine l;
  l.t_ns = static_cast<std::int64_t>(tick * static_cast<std::uint64_t>(rt::kNsPerS) /
                                     config_.scheduler_rate_hz);
  l.warning = true;
  const char* text = hdGetErrorString(code);
  l.add("openhaptics: HD error ")
      .hex(code, 4)
      .add(" \"")
      .add(text ? text : "?")
      .add("\" (internal ")
      .sdec(internal)
      .add("): ")
      .add(what);
  (void)log_->push(l);
}

void OpenHapticsTouch::check_calibration(std::uint64_t tick) noexcept {
  HDenum cal = hdCheckCalibration();
  if (cal == HD_CALIBRATION_NEEDS_UPDATE) {
    hdUpdateCalibration(static_cast<HDenum>(limits_.calibration_style));
    bump(calibrations_);
    cal = hdCheckCalibration();
  }
  if (cal != last_cal_) {
    log(tick, cal != HD_CALIBRATION_OK,
        cal == HD_CALIBRATION_OK ? "calibrated; the master's angles may be followed"
        : limits_.calibration_style == HD_CALIBRATION_INKWELL
            ? "needs calibration: put the stylus in the inkwell"
            : "needs calibration: move the device through its workspace / to its reset "
              "position");
    last_cal_ = cal;
  }
  calibration_.store(cal, std::memory_order_release);
}

void OpenHapticsTouch::drain_errors(std::uint64_t tick) noexcept {
  bool transient = false;
  for (int k = 0; k < kMaxErrorsPerFrame; ++k) {
    const HDErrorInfo e = hdGetError();
    if (!HD_DEVICE_ERROR(e)) break;
    switch (classify(e.errorCode)) {
      case ErrorClass::kWarm:
        bump(warm_count_);
        had_warm_ = true;
        warm_tick_ = tick;
        log_error(tick, e.errorCode, e.internalErrorCode,
                  "motors warm, force limited until they cool");
        break;
      case ErrorClass::kMaxForce:
      case ErrorClass::kMaxVelocity:
        bump(classify(e.errorCode) == ErrorClass::kMaxForce ? max_force_ : max_velocity_);
        cut_ = true;
        cutout_tick_ = tick;
        log_error(tick, e.errorCode, e.internalErrorCode,
                  "HD cut the force output; fading to zero, re-enabled after the hold-off");
        break;
      case ErrorClass::kTransient:
        bump(transient_);
        transient = true;
        log_error(tick, e.errorCode, e.internalErrorCode, "transient, counted");
        break;
      case ErrorClass::kFault:
        bump(other_);
        if (!device_fault_.load(std::memory_order_relaxed))
          log_error(tick, e.errorCode, e.internalErrorCode, "device fault, latched");
        device_fault_.store(true, std::memory_order_relaxed);
        break;
    }
  }
  transient_run_ = transient ? transient_run_ + 1 : 0;
  if (transient_run_ >= config_.comm_fault_frames &&
      !device_fault_.load(std::memory_order_relaxed)) {
    log(tick, true, "transient HD errors in comm_fault_frames frames in a row: device fault");
    device_fault_.store(true, std::memory_order_relaxed);
  }
  cutout_.store(cut_, std::memory_order_relaxed);
}

// servo_frame()'s stages, in a frame's order, between hdBeginFrame and hdEndFrame. They
// run on HD's servo thread: noexcept, no allocation, no locks (the command comes through
// a mailbox, the counters are relaxed atomics).

// The command, while fresh: the newest the rtms thread published; one older than
// stale_ticks frames is stale (each such frame counted, and each run of them).
bool OpenHapticsTouch::take_command(std::uint64_t tick) noexcept {
  if (commands_.fetch(command_)) {
    have_command_ = true;
    command_tick_ = tick;
  }
  const bool fresh =
      have_command_ && tick - command_tick_ <= static_cast<std::uint64_t>(config_.stale_ticks);
  if (have_command_ && !fresh) {
    bump(stale_ticks_);
    if (was_fresh_) bump(stale_episodes_);
  }
  was_fresh_ = fresh;
  return fresh;
}

// What the command asks the device for, in its units and signs (N, or mN·m per joint):
// zero for a stale command, a command of the other kind, or a device not calibrated or
// faulted.
std::array<double, 3> OpenHapticsTouch::wanted_output(bool fresh, bool calibrated) const noexcept {
  const bool torque = config_.joint_torque_output;
  std::array<double, 3> want{};
  if (fresh && command_.joint_torque == torque)
    for (std::size_t i = 0; i < 3; ++i) {
      const double v = std::isfinite(command_.value[i]) ? command_.value[i] : 0.0;
      want[i] = torque ? config_.angle_sign[i] * v * 1e3 : config_.force_sign[i] * v;
    }
  if (!calibrated || device_fault_.load(std::memory_order_relaxed)) want = {};
  return want;
}

// Limits: the device's and the config's, less with warm motors. They bound the output
// already rendered as well as the one wanted, so that a lower limit acts at once.
void OpenHapticsTouch::limit_output(std::uint64_t tick, std::array<double, 3>& want) noexcept {
  const bool warm =
      had_warm_ && tick - warm_tick_ <= static_cast<std::uint64_t>(config_.warm_clear_ms) *
                                            config_.scheduler_rate_hz / 1000;
  warm_.store(warm, std::memory_order_relaxed);
  if (config_.joint_torque_output) {
    const double lim = config_.torque_limit_mnm *
                       (warm ? config_.warm_force_limit_n / limits_.force_limit_n : 1.0);
    for (double& v : want) v = std::clamp(v, -lim, lim);
    for (double& v : out_) v = std::clamp(v, -lim, lim);
  } else {
    const double lim = warm ? config_.warm_force_limit_n : limits_.force_limit_n;
    for (auto* v : {&want, &out_}) {
      const double n = norm3(*v);
      if (n > lim)
        for (double& x : *v) x *= lim / n;
    }
  }
}

// A cut-out (HD stopped the force output): the command fades to zero; output comes back
// after the hold-off, once the command asked for is small and nothing is rendered.
void OpenHapticsTouch::hold_cut_out(std::uint64_t tick, std::array<double, 3>& want) noexcept {
  if (!cut_) return;
  const bool held = tick - cutout_tick_ >= static_cast<std::uint64_t>(config_.cutout_holdoff_ms) *
                                               config_.scheduler_rate_hz / 1000;
  // A torque command counts as the force of the same fraction of its limit.
  const double asked =
      config_.joint_torque_output
          ? norm3(want) / std::max(config_.torque_limit_mnm, 1e-9) * limits_.force_limit_n
          : norm3(want);
  if (held && asked < config_.reenable_below_n && norm3(out_) == 0.0) {
    hdEnable(HD_FORCE_OUTPUT);
    cut_ = false;
    bump(reenables_);
    log(tick, false, "force output re-enabled after the cut-out");
  } else {
    want = {};
  }
}

// The output: slewed towards what is wanted, written to HD as a force or as joint torques
// (the force then zero). A stale command, a device not calibrated or faulted: zero at
// once (taking force away is safe; the slew is for the operator's feel as force comes).
void OpenHapticsTouch::render_output(bool fresh, bool calibrated,
                                     const std::array<double, 3>& want) noexcept {
  const bool torque = config_.joint_torque_output;
  const double step = config_.slew_n_per_ms * (torque ? 1e3 : 1.0) * 1000.0 /
                      static_cast<double>(config_.scheduler_rate_hz);
  if (!fresh || !calibrated || device_fault_.load(std::memory_order_relaxed))
    out_ = {};
  else
    slew(out_, want, step);
  if (torque) {
    const double zero[3] = {0, 0, 0};
    hdSetDoublev(HD_CURRENT_FORCE, zero);
    hdSetDoublev(HD_CURRENT_JOINT_TORQUE, out_.data());
  } else {
    hdSetDoublev(HD_CURRENT_FORCE, out_.data());
  }
}

void OpenHapticsTouch::servo_frame() noexcept {
  const std::uint64_t tick = frames_.load(std::memory_order_relaxed) + 1;
  check_calibration(tick);
  const bool calibrated = calibration_.load(std::memory_order_relaxed) == HD_CALIBRATION_OK;

  hdBeginFrame(device_);
  Sample s;
  hdGetDoublev(HD_CURRENT_JOINT_ANGLES, s.raw_rad.data());
  hdGetDoublev(HD_CURRENT_GIMBAL_ANGLES, s.raw_rad.data() + 3);
  hdGetIntegerv(HD_CURRENT_BUTTONS, &s.buttons);
  const bool fresh = take_command(tick);
  std::array<double, 3> want = wanted_output(fresh, calibrated);
  limit_output(tick, want);
  hold_cut_out(tick, want);
  render_output(fresh, calibrated, want);
  hdEndFrame(device_);
  drain_errors(tick);

  s.frame = tick;
  frames_.store(tick, std::memory_order_relaxed);
  samples_.publish(s);
}

std::string_view OpenHapticsTouch::not_ready_reason() const noexcept {
  switch (calibration_.load(std::memory_order_acquire)) {
    case HD_CALIBRATION_OK:
      return {};
    case HD_CALIBRATION_NEEDS_MANUAL_INPUT:
      return limits_.calibration_style == HD_CALIBRATION_INKWELL
                 ? "calibrating: put the stylus in the inkwell"
                 : "calibrating: the device needs manual input (its reset position)";
    case HD_CALIBRATION_NEEDS_UPDATE:
      return limits_.calibration_style == HD_CALIBRATION_INKWELL
                 ? "calibrating: put the stylus in the inkwell"
                 : "calibrating: move the stylus through the workspace";
    default:
      return "calibration not checked yet";
  }
}

IoStatus OpenHapticsTouch::read(HapticReading& out) noexcept {
  const bool fresh = samples_.fetch(last_);
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    out.angles_rad[i] = config_.angle_sign[k] * last_.raw_rad[k] + config_.angle_offset_rad[k];
  }
  out.buttons = static_cast<std::uint32_t>(last_.buttons);
  out.t_ns = last_.frame * static_cast<std::uint64_t>(rt::kNsPerS) / config_.scheduler_rate_hz;
  if (device_fault_.load(std::memory_order_relaxed)) return IoStatus::kFault;
  if (last_.frame == 0) return IoStatus::kStale;
  if (calibration_.load(std::memory_order_acquire) != HD_CALIBRATION_OK) return IoStatus::kNotReady;
  return fresh ? IoStatus::kOk : IoStatus::kStale;
}

IoStatus OpenHapticsTouch::apply_force(const Vec3& force_n) noexcept {
  commands_.publish({{force_n.x(), force_n.y(), force_n.z()}, false});
  return IoStatus::kOk;
}

IoStatus OpenHapticsTouch::apply_joint_torque(const Vec3& torque_nm) noexcept {
  commands_.publish({{torque_nm.x(), torque_nm.y(), torque_nm.z()}, true});
  return IoStatus::kOk;
}

OpenHapticsStats OpenHapticsTouch::stats() const noexcept {
  auto r = [](const std::atomic<std::uint64_t>& a) { return a.load(std::memory_order_relaxed); };
  return {r(frames_), r(max_force_),   r(max_velocity_),   r(warm_count_), r(transient_),
          r(other_),  r(stale_ticks_), r(stale_episodes_), r(reenables_),  r(calibrations_)};
}

namespace detail {
DriverCheck check_openhaptics(const Params& p, DriverContext&) {
  (void)OpenHapticsConfig::from_params(p);
  return {};
}

std::unique_ptr<HapticDevice> make_openhaptics_touch(const Params& p, DriverContext& ctx) {
  auto log = ctx.shared<DriverLog>(kTouchLogKey, [] { return std::make_shared<DriverLog>(); });
  return std::make_unique<OpenHapticsTouch>(OpenHapticsConfig::from_params(p), std::move(log));
}
}  // namespace detail

}  // namespace rtms::drivers
