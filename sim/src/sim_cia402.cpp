#include "rtms/sim/sim_cia402.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "rtms/rt/clock.hpp"

namespace rtms::drivers::canopen {

using namespace canopen;

namespace {
constexpr std::int8_t kModeProfileTorque = 4;
}  // namespace

SimCia402Drive::SimCia402Drive(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node,
                               Plant plant)
    : SimCanopenNode(endpoint, clock, node), plant_(plant) {
  cw_history_.reserve(kMaxRecords);
  define_device(402, "rtms simulated CiA 402 servo drive");
  define(0x603F, 0, 0, 2, false);
  define(od402::kControlword, 0, 0, 2);
  define(od402::kStatusword, 0, 0x0240, 2, false);
  define(od402::kModesOfOperation, 0, 0, 1);
  define(od402::kModesOfOperationDisplay, 0, 0, 1, false);
  define(od402::kPositionActual, 0, 0, 4, false);
  define(od402::kTargetTorque, 0, 0, 2);
  define(od402::kMaxTorque, 0, 3000, 2);
  define(od402::kRatedTorque, 0,
         static_cast<std::uint32_t>(std::lround(plant.rated_torque_nm * 1000)), 4, false);
  define(od402::kTorqueActual, 0, 0, 2, false);
  // Fault reactions and the cycle, as a drive ships them: coast on fault and quick stop
  // (0), no torque slope, the motor's own speed limit, 0x60C2 at 1 ms.
  // A communication error faults the drive (0x6007 = 1, what drives mostly ship);
  // shutdown and disable operation disable at once (0x605B/0x605C = 0).
  define(od402::kAbortConnectionOption, 0, 1, 2);
  define(od402::kShutdownOption, 0, 0, 2);
  define(od402::kDisableOperationOption, 0, 0, 2);
  define(od402::kQuickStopOption, 0, 0, 2);
  define(od402::kFaultReactionOption, 0, 0, 2);
  define(od402::kTorqueSlope, 0, 0, 4);
  define(od402::kMaxMotorSpeed, 0, 6000, 4);
  define(kQuickStopDeceleration, 0, 0x7FFF'FFFF, 4);
  // The brake output under the master's control: the outputs, and their mask (off).
  define(kDigitalOutputs, 0, 2, 1, false);
  define(kDigitalOutputs, 1, 0, 4);
  define(kDigitalOutputs, 2, 0, 4);
  define(od402::kInterpolationTimePeriod, 0, 2, 1, false);
  define(od402::kInterpolationTimePeriod, 1, 1, 1);
  define(od402::kInterpolationTimePeriod, 2, 0xFD, 1);
  // The factory default mapping: TPDO1 = statusword only, valid — the master must
  // invalidate it before remapping.
  define(0x1A00, 0, 1, 1);
  define(0x1A00, 1, 0x6041'0010, 4);
  // RPDO2 and TPDO2 valid as the drive ships them (TPDO2 on every SYNC): traffic the
  // budget does not count unless the master switches them off.
  define(0x1401, 1, cob::kRpdo2 + node, 4);
  define(0x1401, 2, 0xFF, 1);
  define(0x1601, 0, 2, 1);
  define(0x1601, 1, 0x6040'0010, 4);
  define(0x1601, 2, 0x6071'0010, 4);
  define(0x1801, 1, cob::kTpdo2 + node, 4);
  define(0x1801, 2, 1, 1);
  define(0x1A01, 0, 2, 1);
  define(0x1A01, 1, 0x6041'0010, 4);
  define(0x1A01, 2, 0x6064'0020, 4);
}

SimCia402Drive::SimCia402Drive(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node,
                               Plant plant, const EdsDevice& eds)
    : SimCia402Drive(endpoint, clock, node, plant) {
  load_dictionary(eds);
}

std::optional<std::uint32_t> SimCia402Drive::refuse_write(std::uint16_t index, std::uint8_t sub,
                                                          std::uint32_t value) const {
  if (index == od402::kModesOfOperation && sub == 0 &&
      !mode_supported(static_cast<std::int8_t>(value)))
    return 0x0609'0030;  // value range exceeded: the drive has no such mode
  return std::nullopt;
}

bool SimCia402Drive::mode_supported(std::int8_t mode) const {
  // CiA 402 §6.2.6: bit m−1 of 0x6502 offers mode m (1…10); 0 (no mode) and the vendors'
  // negative modes are the drive's own business.
  constexpr std::uint16_t kSupportedModes = 0x6502;
  if (!has(kSupportedModes, 0) || mode <= 0 || mode > 16) return true;
  return (get(kSupportedModes, 0) >> (mode - 1) & 1U) != 0;
}

int SimCia402Drive::target_permille() const {
  const std::uint32_t raw = get(od402::kTargetTorque, 0);
  return size_of(od402::kTargetTorque, 0) == 4 ? static_cast<std::int32_t>(raw)
                                               : static_cast<std::int16_t>(raw);
}

int SimCia402Drive::max_torque_permille() const {
  return has(od402::kMaxTorque, 0) ? static_cast<int>(get(od402::kMaxTorque, 0)) : 32767;
}

void SimCia402Drive::set_fixed_mapping(std::initializer_list<std::uint32_t> rpdo_words,
                                       std::initializer_list<std::uint32_t> tpdo_words) {
  for (const auto& [index, words] : {std::pair{std::uint16_t{0x1600}, rpdo_words},
                                     std::pair{std::uint16_t{0x1A00}, tpdo_words}}) {
    define(index, 0, static_cast<std::uint32_t>(words.size()), 1, false);
    std::uint8_t sub = 1;
    for (const std::uint32_t w : words) define(index, sub++, w, 4, false);
    for (; sub <= 8; ++sub) define(index, sub, 0, 4, false);
  }
}

bool SimCia402Drive::brake_commanded() const {
  return (get(kDigitalOutputs, 1) & get(kDigitalOutputs, 2) & 1U) != 0;
}

std::uint16_t SimCia402Drive::controlword() const {
  return static_cast<std::uint16_t>(get(od402::kControlword, 0));
}

void SimCia402Drive::inject_fault(std::uint16_t code, bool emcy) {
  if (state_ == DriveState::kFault || state_ == DriveState::kFaultReactionActive) return;
  set(0x603F, 0, code);
  if (emcy)
    send_emcy(code, 0x01);
  else
    set(0x1001, 0, 0x01);
  state_ = DriveState::kFaultReactionActive;
  syncs_in_fault_ = 0;
  applied_permille_ = 0;  // the fault reaction takes the torque off at once
  publish();
}

void SimCia402Drive::on_master_lost() { on_comm_error(emcy::kHeartbeat); }
void SimCia402Drive::on_rpdo_deadline() { on_comm_error(emcy::kRpdoTimeout); }

void SimCia402Drive::on_comm_error(std::uint16_t code) {
  // A drive out of operation has nothing to stop: its RPDO deadline running out again and
  // again (a master sending late) is reported once after its reset, not at every gap.
  const bool powered =
      state_ == DriveState::kOperationEnabled || state_ == DriveState::kQuickStopActive;
  if (!powered && reported_at_reset_ == resets_received()) return;
  reported_at_reset_ = resets_received();
  if (comm_errors_++ == 0) comm_error_ns_ = clock().now_ns();
  const auto option = has(od402::kAbortConnectionOption, 0)
                          ? static_cast<std::int16_t>(get(od402::kAbortConnectionOption, 0))
                          : std::int16_t{1};
  if (option != 0 && option != 2 && option != 3) {
    inject_fault(code);  // 1, and a vendor's code: the fault reaction
    if (comm_errors_ == 1) comm_error_reaction_ = state_;
    return;
  }
  send_emcy(code, 0x11);  // generic and communication error
  if (option == 2 && state_ != DriveState::kFault) {
    state_ = DriveState::kSwitchOnDisabled;  // power stage off: the brake closes
    applied_permille_ = 0;
  } else if (option == 3 && state_ == DriveState::kOperationEnabled) {
    begin_quick_stop();
  }
  // 0: no action — the drive goes on applying its last target torque.
  if (comm_errors_ == 1) comm_error_reaction_ = state_;
  publish();
}

void SimCia402Drive::on_step(std::int64_t now_ns) {
  // The fault reaction ends on the drive's own time, SYNC or not (a drive cut off from
  // the bus still stops).
  if (state_ == DriveState::kFaultReactionActive) {
    state_ = DriveState::kFault;
    publish();
  }
  // So does a quick stop: once the SYNCs have stopped (a dead master) the drive runs it on
  // its own clock, one tick per kOwnTickNs, as if a SYNC had come. While SYNCs come, they
  // alone step it.
  if (state_ == DriveState::kQuickStopActive && bus_sync_ns_ >= 0 &&
      now_ns - bus_sync_ns_ >= kSyncLostNs && now_ns - last_sync_ns_ >= kOwnTickNs) {
    tick(now_ns);
  }
}

std::int64_t SimCia402Drive::wake_hint_ns() const noexcept {
  // The fault reaction ends at the next step, whenever that is; a quick stop without
  // SYNC goes on at the drive's own tick.
  if (state_ == DriveState::kFaultReactionActive) return 0;
  if (state_ == DriveState::kQuickStopActive && bus_sync_ns_ >= 0)
    return std::max(bus_sync_ns_ + kSyncLostNs, last_sync_ns_ + kOwnTickNs);
  return std::numeric_limits<std::int64_t>::max();
}

void SimCia402Drive::on_written(std::uint16_t index, std::uint8_t, std::uint32_t) {
  if (index == od402::kModesOfOperation) mode_reads_ = 0;
}

void SimCia402Drive::on_read(std::uint16_t index, std::uint8_t) {
  if (index != od402::kModesOfOperationDisplay) return;
  if (refuse_mode_) return;
  if (mode_reads_ < mode_delay_reads_) {
    ++mode_reads_;
    return;
  }
  set(od402::kModesOfOperationDisplay, 0, get(od402::kModesOfOperation, 0));
}

void SimCia402Drive::run_state_machine(std::uint16_t c) {
  if ((cw_history_.empty() || cw_history_.back() != c) && cw_history_.size() < kMaxRecords)
    cw_history_.push_back(c);
  const bool reset_edge = (c & 0x80) != 0 && (prev_cw_ & 0x80) == 0;
  const bool new_command = c != prev_cw_;
  prev_cw_ = c;
  if (ignore_cw_) return;
  // CiA 402 Table 28: the commands, by the bits that define them.
  const bool shutdown = (c & 0x87) == 0x06;
  const bool switch_on = (c & 0x8F) == 0x07;
  const bool enable_op = (c & 0x8F) == 0x0F;
  const bool disable_voltage = (c & 0x82) == 0x00;
  const bool quick_stop = (c & 0x86) == 0x02;
  switch (state_) {
    case DriveState::kNotReadyToSwitchOn:
      state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kSwitchOnDisabled:
      if (shutdown) state_ = DriveState::kReadyToSwitchOn;
      break;
    case DriveState::kReadyToSwitchOn:
      if (switch_on)
        state_ = DriveState::kSwitchedOn;
      else if (disable_voltage || quick_stop)
        state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kSwitchedOn:
      if (enable_op)
        state_ = DriveState::kOperationEnabled;
      else if (shutdown)
        state_ = DriveState::kReadyToSwitchOn;
      else if (disable_voltage || quick_stop)
        state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kOperationEnabled:
      if (switch_on)
        state_ = DriveState::kSwitchedOn;
      else if (shutdown)
        state_ = DriveState::kReadyToSwitchOn;
      else if (disable_voltage)
        state_ = DriveState::kSwitchOnDisabled;
      else if (quick_stop)
        begin_quick_stop();
      break;
    case DriveState::kQuickStopActive:
      // The ramp ends by itself (quick_stop_permille); disable voltage ends it at once,
      // and an option that stays in quick stop active goes back on an enable operation the
      // host sends (transition 16). The controlword a dead master left in 0x6040 is no
      // such command: a quick stop the drive began by itself (0x6007) holds.
      if (disable_voltage)
        state_ = DriveState::kSwitchOnDisabled;
      else if (enable_op && new_command && quick_stop_option() >= 5)
        state_ = DriveState::kOperationEnabled;
      break;
    case DriveState::kFaultReactionActive:
      state_ = DriveState::kFault;
      break;
    case DriveState::kFault:
      if (reset_edge && !stay_in_fault_) {
        state_ = DriveState::kSwitchOnDisabled;
        set(0x603F, 0, 0);
        send_emcy(emcy::kNoError, 0);
      }
      break;
    case DriveState::kUnknown:
      break;
  }
}

std::int16_t SimCia402Drive::quick_stop_option() const {
  return static_cast<std::int16_t>(get(od402::kQuickStopOption, 0));
}

void SimCia402Drive::begin_quick_stop() {
  const std::int16_t option = quick_stop_option();
  const bool ramps = ramps_in_torque_mode_ && option >= 1 && option <= 8;
  state_ = ramps ? DriveState::kQuickStopActive : DriveState::kSwitchOnDisabled;
  ramp_speed_rad_s_ = speed_rad_s_;
  qs_standstill_ = false;
  // A PI loop takes over bumplessly: its integral starts at the torque the drive was
  // making (a gravity-loaded axis does not lose its holding torque at the switch).
  const double tau_nm = applied_permille_ / 1000.0 * plant_.rated_torque_nm;
  speed_error_integral_rad_ = plant_.speed_integral_s > 0.0
                                  ? tau_nm * plant_.speed_integral_s / plant_.speed_gain_nms
                                  : 0.0;
}

std::int16_t SimCia402Drive::quick_stop_permille(double dt_s) {
  const double decel_counts_s2 = has(kQuickStopDeceleration, 0)
                                     ? static_cast<double>(get(kQuickStopDeceleration, 0))
                                     : 2147483647.0;
  const double decel_rad_s2 = decel_counts_s2 * 2.0 * std::numbers::pi / plant_.counts_per_rev;
  const double step = decel_rad_s2 * dt_s;
  ramp_speed_rad_s_ = std::abs(ramp_speed_rad_s_) <= step
                          ? 0.0
                          : ramp_speed_rad_s_ - std::copysign(step, ramp_speed_rad_s_);
  if (ramp_speed_rad_s_ == 0.0 && quick_stop_option() <= 4) {
    state_ = DriveState::kSwitchOnDisabled;  // at standstill: torque off, the brake closes
    return 0;
  }
  qs_standstill_ =
      ramp_speed_rad_s_ == 0.0 && std::abs(speed_rad_s_) <= plant_.standstill_window_rad_s;
  const double error = ramp_speed_rad_s_ - speed_rad_s_;
  double integral_nm = 0.0;
  if (plant_.speed_integral_s > 0.0) {
    speed_error_integral_rad_ += error * dt_s;
    integral_nm = plant_.speed_gain_nms * speed_error_integral_rad_ / plant_.speed_integral_s;
  }
  const auto limit = static_cast<double>(max_torque_permille());
  const double limit_nm = limit / 1000.0 * plant_.rated_torque_nm;
  // At the torque limit the integral stops growing (anti-windup).
  if (std::abs(integral_nm) > limit_nm) {
    integral_nm = std::copysign(limit_nm, integral_nm);
    speed_error_integral_rad_ = integral_nm * plant_.speed_integral_s / plant_.speed_gain_nms;
  }
  const double tau_nm = plant_.speed_gain_nms * error + integral_nm;
  return static_cast<std::int16_t>(
      std::lround(std::clamp(tau_nm / plant_.rated_torque_nm * 1000.0, -limit, limit)));
}

void SimCia402Drive::publish() {
  std::uint16_t s = 0;
  switch (state_) {
    case DriveState::kNotReadyToSwitchOn:
      s = 0x0000;
      break;
    case DriveState::kSwitchOnDisabled:
      s = 0x0040;
      break;
    case DriveState::kReadyToSwitchOn:
      s = 0x0031;
      break;
    case DriveState::kSwitchedOn:
      s = 0x0033;
      break;
    case DriveState::kOperationEnabled:
      s = 0x0037;
      break;
    case DriveState::kQuickStopActive:
      s = 0x0017;
      break;
    case DriveState::kFaultReactionActive:
      s = 0x001F;
      break;
    case DriveState::kFault:
      s = 0x0018;
      break;
    case DriveState::kUnknown:
      break;
  }
  if (nmt_state() == NmtState::kOperational) s |= sw::kRemote;
  if (state_ == DriveState::kOperationEnabled && following_) s |= sw::kFollowsCommand;
  if (state_ == DriveState::kQuickStopActive && qs_standstill_) s |= sw::kTargetReached;
  set(od402::kStatusword, 0, s);
  const double counts = motor_angle_rad() * plant_.counts_per_rev / (2.0 * std::numbers::pi);
  set(od402::kPositionActual, 0,
      static_cast<std::uint32_t>(static_cast<std::int32_t>(std::llround(counts))));
  // 16 or 32 bits: set() keeps the entry's size of the two's complement.
  set(od402::kTorqueActual, 0,
      static_cast<std::uint32_t>(static_cast<std::int32_t>(applied_permille_)));
}

void SimCia402Drive::on_sync(std::int64_t now_ns) {
  bus_sync_ns_ = now_ns;
  tick(now_ns);
}

void SimCia402Drive::tick(std::int64_t now_ns) {
  const bool first = last_sync_ns_ < 0;
  double dt = first ? 0.001 : rt::ns_to_s(now_ns - last_sync_ns_);
  last_sync_ns_ = now_ns;
  dt = std::clamp(dt, 0.0, 0.1);
  const double angle_rad = motor_angle_rad();
  speed_rad_s_ = first || dt <= 0.0 ? 0.0 : (angle_rad - last_angle_rad_) / dt;
  last_angle_rad_ = angle_rad;
  // The ramp starts on the SYNC after the quick stop: the one that starts it shows quick
  // stop active with the speed it starts from as the ramp's reference.
  const bool ramping = state_ == DriveState::kQuickStopActive;
  run_state_machine(controlword());
  if (state_ == DriveState::kFault && auto_clear_after_ > 0 &&
      ++syncs_in_fault_ >= auto_clear_after_) {
    state_ = DriveState::kSwitchOnDisabled;
    set(0x603F, 0, 0);
    send_emcy(emcy::kNoError, 0);
  }
  std::int16_t pm = 0;
  syncs_enabled_ = state_ == DriveState::kOperationEnabled ? syncs_enabled_ + 1 : 0;
  // Profile torque (4) follows as cyclic synchronous torque does (the header says what a
  // real drive adds).
  const auto mode = static_cast<std::int8_t>(get(od402::kModesOfOperation, 0));
  following_ = state_ == DriveState::kOperationEnabled &&
               (mode == od402::kModeCyclicSyncTorque || mode == kModeProfileTorque) &&
               !ignore_command_value_ && syncs_enabled_ > follow_delay_syncs_;
  if (following_) {
    const int limit = std::min(max_torque_permille(), 32767);
    pm = static_cast<std::int16_t>(std::clamp(target_permille(), -limit, limit));
  } else if (state_ == DriveState::kQuickStopActive && ramping) {
    pm = quick_stop_permille(dt);
  }
  applied_permille_ = pm;
  const double tau = pm / 1000.0 * plant_.rated_torque_nm;
  const bool powered =
      state_ == DriveState::kOperationEnabled || state_ == DriveState::kQuickStopActive;
  if (load_ != nullptr) {
    load_->command(tau, powered, brake_commanded());
    publish();
    return;
  }
  omega_rad_s_ += (tau - plant_.damping_nms * omega_rad_s_) / plant_.inertia_kgm2 * dt;
  theta_rad_ += omega_rad_s_ * dt;
  publish();
}

}  // namespace rtms::drivers::canopen
