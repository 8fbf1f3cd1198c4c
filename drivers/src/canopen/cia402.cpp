#include "rtms/drivers/canopen/cia402.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <tuple>

namespace rtms::drivers::canopen {

DriveState decode_statusword(std::uint16_t v) noexcept {
  // CiA 402 Table 30: the state is in bits 0–3, 5 and 6; "x" bits are masked out.
  if ((v & 0x4F) == 0x00) return DriveState::kNotReadyToSwitchOn;
  if ((v & 0x4F) == 0x40) return DriveState::kSwitchOnDisabled;
  if ((v & 0x6F) == 0x21) return DriveState::kReadyToSwitchOn;
  if ((v & 0x6F) == 0x23) return DriveState::kSwitchedOn;
  if ((v & 0x6F) == 0x27) return DriveState::kOperationEnabled;
  if ((v & 0x6F) == 0x07) return DriveState::kQuickStopActive;
  if ((v & 0x4F) == 0x0F) return DriveState::kFaultReactionActive;
  if ((v & 0x4F) == 0x08) return DriveState::kFault;
  return DriveState::kUnknown;
}

std::string_view to_string(DriveState s) noexcept {
  switch (s) {
    case DriveState::kNotReadyToSwitchOn:
      return "not ready to switch on";
    case DriveState::kSwitchOnDisabled:
      return "switch on disabled";
    case DriveState::kReadyToSwitchOn:
      return "ready to switch on";
    case DriveState::kSwitchedOn:
      return "switched on";
    case DriveState::kOperationEnabled:
      return "operation enabled";
    case DriveState::kQuickStopActive:
      return "quick stop active";
    case DriveState::kFaultReactionActive:
      return "fault reaction active";
    case DriveState::kFault:
      return "fault";
    case DriveState::kUnknown:
      return "unknown";
  }
  return "?";
}

std::string_view to_string(AxisPhase p) noexcept {
  switch (p) {
    case AxisPhase::kStartup:
      return "startup";
    case AxisPhase::kReady:
      return "ready";
    case AxisPhase::kEnabling:
      return "enabling";
    case AxisPhase::kEnabled:
      return "enabled";
    case AxisPhase::kResetting:
      return "resetting";
  }
  return "?";
}

std::string_view to_string(AxisFault f) noexcept {
  switch (f) {
    case AxisFault::kNone:
      return "none";
    case AxisFault::kEmcy:
      return "emcy";
    case AxisFault::kDriveFault:
      return "drive-fault";
    case AxisFault::kLeftOperation:
      return "left-operation";
    case AxisFault::kTpdoMissing:
      return "tpdo-missing";
    case AxisFault::kHeartbeatLost:
      return "heartbeat-lost";
    case AxisFault::kUnexpectedBootUp:
      return "unexpected-boot-up";
    case AxisFault::kNmtStateChanged:
      return "nmt-state-changed";
    case AxisFault::kBusOff:
      return "bus-off";
    case AxisFault::kStartupFailed:
      return "startup-failed";
    case AxisFault::kEnableTimeout:
      return "enable-timeout";
    case AxisFault::kNotFollowing:
      return "not-following";
  }
  return "?";
}

const PdoLayout& cia402_rpdo_layout() {
  static const PdoLayout layout{{od402::kControlword, 0, 16}, {od402::kTargetTorque, 0, 16}};
  return layout;
}

const PdoLayout& cia402_tpdo_layout() {
  static const PdoLayout layout{
      {od402::kStatusword, 0, 16}, {od402::kPositionActual, 0, 32}, {od402::kTorqueActual, 0, 16}};
  return layout;
}

const PdoLayout& cia402_rpdo_layout_32() {
  static const PdoLayout layout{{od402::kControlword, 0, 16}, {od402::kTargetTorque, 0, 32}};
  return layout;
}

const PdoLayout& cia402_tpdo_layout_32() {
  static const PdoLayout layout{{od402::kStatusword, 0, 16}, {od402::kPositionActual, 0, 32}};
  return layout;
}

double AxisScale::q_rad(std::int64_t c) const noexcept {
  return direction * static_cast<double>(c - offset_counts) * 2.0 * std::numbers::pi /
         (counts_per_rev * gear_ratio);
}

std::int64_t AxisScale::counts(double q) const noexcept {
  return offset_counts +
         std::llround(direction * q * counts_per_rev * gear_ratio / (2.0 * std::numbers::pi));
}

double AxisScale::permille(double joint_torque_nm) const noexcept {
  if (!std::isfinite(joint_torque_nm)) return 0.0;
  return direction * joint_torque_nm / (gear_ratio * rated_torque_nm) * 1000.0;
}

double AxisScale::joint_torque_nm(double pm) const noexcept {
  return direction * pm / 1000.0 * rated_torque_nm * gear_ratio;
}

void Cia402Config::validate() const {
  const auto bad = [](const std::string& m) { throw std::invalid_argument("cia402: " + m); };
  for (std::size_t i = 0; i < kAxes; ++i) {
    const std::string axis = "axis " + std::to_string(i + 1) + ": ";
    if (node_ids[i] < 1 || node_ids[i] > kMaxNodeId) bad(axis + "node id outside 1…127");
    for (std::size_t j = 0; j < i; ++j)
      if (node_ids[j] == node_ids[i])
        bad(axis + "node id " + std::to_string(node_ids[i]) + " is also axis " +
            std::to_string(j + 1) + "'s");
    const AxisScale& s = scale[i];
    if (!(s.counts_per_rev > 0)) bad(axis + "counts_per_rev must be > 0");
    if (!(s.gear_ratio > 0)) bad(axis + "gear_ratio must be > 0");
    if (!(s.rated_torque_nm > 0)) bad(axis + "rated_torque_nm must be > 0");
    if (s.direction != 1.0 && s.direction != -1.0) bad(axis + "direction must be +1 or -1");
  }
  if (max_torque_permille < 1 || max_torque_permille > 32767)
    bad("max_torque_permille must be within 1…32767");
  if (sdo_timeout_ns <= 0 || boot_timeout_ns <= 0 || state_timeout_ns <= 0 ||
      enable_step_timeout_ns <= 0)
    bad("the SDO, boot, state and enable-step timeouts must be > 0");
  if (heartbeat_period_ms == 0)
    bad("heartbeat_period_ms must be > 0 (the axis-lost rule needs it)");
  if (heartbeat_timeout_ns <= static_cast<std::int64_t>(heartbeat_period_ms) * rt::kNsPerMs)
    bad("heartbeat_timeout_ms must be longer than heartbeat_period_ms");
  if (tpdo_fault_cycles < 2) bad("tpdo_fault_cycles must be at least 2 (one missing TPDO holds)");
  if (cycle_period_us == 0) bad("cycle_period_us must be > 0");
  if (!interpolation_period(cycle_period_us))
    bad("the loop period " + std::to_string(cycle_period_us) +
        " us cannot be written to 0x60C2 (value 1…255 × 10^index s): use a period such as " +
        "1000, 2000, 2500 or 250 us");
  if (!(rated_torque_tolerance >= 0 && rated_torque_tolerance < 1))
    bad("rated_torque_tolerance must be within 0 … 1 (a fraction)");
  for (const std::uint16_t code : emcy_warnings)
    if (code == emcy::kNoError) bad("emcy_warnings: 0x0000 is the error reset, not a warning");
  for (const ExtraSdoWrite& w : sdo_writes) {
    if (w.size != 1 && w.size != 2 && w.size != 4) bad("sdo_writes: size must be 1, 2 or 4");
    if (w.size < 4 && w.value >= (1U << (8U * w.size)))
      bad("sdo_writes: value " + std::to_string(w.value) + " does not fit " +
          std::to_string(w.size) + " bytes");
    if (w.axes == 0 || w.axes > 0x3F) bad("sdo_writes: axes must name axes 1…6");
  }
  // CiA 402 §6.3.1 and §6.3.4–6.3.5: the standard values, or the vendor's (negative).
  if (abort_connection_option == 0 || abort_connection_option > 3)
    bad("abort_connection_option must be 1 (fault), 2 (disable voltage), 3 (quick stop) or a "
        "vendor's negative code: 0 leaves the last torque on the arm when the master dies");
  if (comm_error_behaviour > 2)
    bad("comm_error_behaviour must be 0 (pre-operational), 1 (no change) or 2 (stopped)");
  if (shutdown_option > 1 || disable_operation_option > 1)
    bad("shutdown_option and disable_operation_option must be 0, 1 or a vendor's negative code");
  std::size_t no_brake = 0;
  for (std::size_t i = 0; i < kAxes; ++i) {
    const std::string axis = "axis " + std::to_string(i + 1) + ": ";
    if (!(quick_stop_decel_rad_s2[i] >= 0) || !std::isfinite(quick_stop_decel_rad_s2[i]) ||
        quick_stop_decel_counts_s2(i) > 4294967295.0)
      bad(axis + "quick_stop_decel_rad_s2 must be >= 0 and fit 0x6085 (u32 counts/s²)");
    if (!std::isfinite(brake_engage_ms[i]) || brake_engage_ms[i] > 10000)
      bad(axis + "brake_engage_ms must be at most 10000");
    if (brake_engage_ms[i] < 0) ++no_brake;
  }
  if (no_brake != 0 && no_brake != kAxes)
    bad("brake_engage_ms: negative (rtms does not command the brakes) for every axis or none");
  if (brake_write_tries == 0) bad("brake_write_tries must be at least 1");
}

void Cia402Config::validate(std::int64_t master_heartbeat_ns) const {
  validate();
  if (drive_master_timeout_ms == 0) return;
  if (master_heartbeat_ns <= 0)
    throw std::invalid_argument(
        "cia402: drive_master_timeout_ms " + std::to_string(drive_master_timeout_ms) +
        " watches the master's heartbeat, but the bus sends none (master_heartbeat_ms 0)");
  // One heartbeat late or lost on a busy bus is no dead master: the drives must wait for
  // the second one.
  if (static_cast<std::int64_t>(drive_master_timeout_ms) * rt::kNsPerMs < 2 * master_heartbeat_ns)
    throw std::invalid_argument("cia402: drive_master_timeout_ms " +
                                std::to_string(drive_master_timeout_ms) +
                                " must be at least twice master_heartbeat_ms (" +
                                std::to_string(master_heartbeat_ns / rt::kNsPerMs) + ")");
}

std::uint32_t Cia402Config::dead_master_bound_ms(bool drive_has_deadline) const noexcept {
  // The drive's heartbeat consumer runs out at most its time after the last heartbeat,
  // which came before the master died; the RPDO deadline likewise after the last RPDO.
  std::uint32_t bound = drive_master_timeout_ms;
  if (drive_has_deadline && rpdo_deadline_ms > 0 && (bound == 0 || rpdo_deadline_ms < bound))
    bound = rpdo_deadline_ms;
  return bound;
}

double Cia402Config::quick_stop_decel_counts_s2(std::size_t axis) const noexcept {
  const AxisScale& s = scale[axis];
  return quick_stop_decel_rad_s2[axis] * s.gear_ratio * s.counts_per_rev / (2.0 * std::numbers::pi);
}

namespace {
// What 0x60C2 takes: sub 1 (UNSIGNED8) within value_min…value_max, sub 2 within
// index_min…index_max; rtms writes indices 0 down to −6 (1 s … 1 µs).
struct PeriodLimits {
  int index_min = -6, index_max = 0;
  std::int64_t value_min = 1, value_max = 255;
};

std::optional<InterpolationPeriod> pick_period(std::uint32_t period_us,
                                               const PeriodLimits& l) noexcept {
  // period = value · 10^index s = period_us · 10^-6 s: the first index from 0 down to −6
  // within the limits at which value is a whole number within them.
  std::uint64_t scale = 1'000'000;  // 10^-index µs per unit of value
  for (int index = 0; index >= -6; --index, scale /= 10) {
    if (index > l.index_max || index < l.index_min || period_us % scale != 0) continue;
    const auto value = static_cast<std::int64_t>(period_us / scale);
    if (value >= std::max<std::int64_t>(l.value_min, 1) &&
        value <= std::min<std::int64_t>(l.value_max, 255))
      return InterpolationPeriod{static_cast<std::uint8_t>(value), static_cast<std::int8_t>(index)};
  }
  return std::nullopt;
}

// An EDS writes an INTEGER8's limit as a byte ("0xFD" for −3: maxon's EPOS2).
std::int64_t limit_of(const EdsEntry& e, const EdsValue& v) noexcept {
  if (e.data_type == 0x0002 && v.number > 127 && v.number <= 255) return v.number - 256;
  return v.number;
}

std::optional<PeriodLimits> eds_period_limits(const EdsDevice& eds) {
  if (!eds.has_object(od402::kInterpolationTimePeriod)) return std::nullopt;
  PeriodLimits l;
  if (const EdsEntry* v = eds.find(od402::kInterpolationTimePeriod, 1)) {
    if (v->low_limit) l.value_min = std::max<std::int64_t>(1, limit_of(*v, *v->low_limit));
    if (v->high_limit) l.value_max = std::min<std::int64_t>(255, limit_of(*v, *v->high_limit));
  }
  if (const EdsEntry* i = eds.find(od402::kInterpolationTimePeriod, 2)) {
    if (i->low_limit)
      l.index_min = static_cast<int>(std::max<std::int64_t>(-6, limit_of(*i, *i->low_limit)));
    if (i->high_limit)
      l.index_max = static_cast<int>(std::min<std::int64_t>(0, limit_of(*i, *i->high_limit)));
  }
  return l;
}

std::string pair_text(const InterpolationPeriod& p) {
  return std::to_string(p.value) + " × 10^" + std::to_string(p.index) + " s";
}
}  // namespace

std::optional<InterpolationPeriod> interpolation_period(std::uint32_t period_us) noexcept {
  return pick_period(period_us, PeriodLimits{});
}

std::optional<InterpolationPeriod> interpolation_period(std::uint32_t period_us,
                                                        const EdsDevice& eds) {
  const auto l = eds_period_limits(eds);
  if (!l) return std::nullopt;
  return pick_period(period_us, *l);
}

std::optional<std::vector<InterpolationRange>> accepted_interpolation_ranges(const EdsDevice& eds) {
  const auto l = eds_period_limits(eds);
  if (!l) return std::nullopt;
  std::vector<InterpolationRange> out;
  if (l->value_min > l->value_max) return out;
  for (int index = l->index_max; index >= l->index_min; --index)
    out.push_back({static_cast<std::int8_t>(index), static_cast<std::uint8_t>(l->value_min),
                   static_cast<std::uint8_t>(l->value_max)});
  return out;
}

std::string accepted_periods(const EdsDevice& eds) {
  const auto ranges = accepted_interpolation_ranges(eds);
  if (!ranges) return "any (no 0x60C2 in its EDS: the drive's cycle is 0x1006's)";
  if (ranges->empty()) return "none (0x60C2's limits in its EDS leave no pair)";
  std::string out;
  for (const InterpolationRange& r : *ranges) {
    std::uint64_t step_us = 1;
    for (int k = r.index; k > -6; --k) step_us *= 10;
    if (!out.empty()) out += "; ";
    out += std::to_string(r.value_min * step_us) + "…" + std::to_string(r.value_max * step_us) +
           " us in steps of " + std::to_string(step_us) + " us (index " + std::to_string(r.index) +
           ")";
  }
  return out;
}

std::string describe(const AxisPlan& p) {
  std::string out = p.mode_at_start_up ? "mode 10 (cyclic synchronous torque), or 4 (profile "
                                         "torque) when 0x6502 or the drive's refusal says so"
                    : p.mode == od402::kModeCyclicSyncTorque ? "mode 10 (cyclic synchronous torque)"
                                                             : "mode 4 (profile torque)";
  out += ", target torque " + std::to_string(p.target_torque_bits) + " bit";
  out += p.torque_actual_bits == 0
             ? ", torque actual not mapped"
             : ", torque actual " + std::to_string(p.torque_actual_bits) + " bit";
  if (p.torque_size_at_start_up) out += " (32 bit / left out on the drive's refusal)";
  if (!p.period) {
    out += ", 0x60C2 left out (not in the EDS)";
  } else {
    out += ", 0x60C2 = " + pair_text(*p.period);
    if (p.period_fallback) out += " (" + pair_text(*p.period_fallback) + " on a refusal)";
  }
  out += p.from_eds ? " (from the EDS)" : " (no EDS: the drive's answers decide)";
  return out;
}

namespace {
constexpr std::uint8_t kCheckIdentity = 1;
constexpr std::uint8_t kCheckRpdo = 2;
constexpr std::uint8_t kCheckTpdo = 3;
constexpr std::uint8_t kCheckScaling = 4;
constexpr std::uint8_t kCheckMode = 5;          // 0x6502 read: mode 10, 4 (branch) or none
constexpr std::uint8_t kCheckNoTorqueMode = 6;  // reached when the drive refused 10 and 4
constexpr std::uint8_t kCheckPeriod = 7;        // reached when the drive refused 0x60C2
constexpr std::uint8_t kSlotRatedTorque = slot::kFirstFree;
constexpr std::uint8_t kSlotRpdoMapping = kSlotRatedTorque + 1;
constexpr std::uint8_t kSlotTpdoMapping = kSlotRpdoMapping + slot::kMappingSlots;
constexpr std::uint8_t kSlotDriveModes = kSlotTpdoMapping + slot::kMappingSlots;
static_assert(kSlotDriveModes < NodeStartup::kSlots);

PdoSetup rpdo_setup(std::uint8_t node, std::uint16_t deadline_ms = 0) {
  PdoSetup p;
  p.communication = od301::kRpdo1Communication;
  p.mapping = od301::kRpdo1Mapping;
  p.cob_id = cob::kRpdo1 + node;
  p.layout = &cia402_rpdo_layout();
  p.deadline_ms = deadline_ms;
  p.slot_base = kSlotRpdoMapping;
  p.check_tag = kCheckRpdo;
  return p;
}

PdoSetup tpdo_setup(std::uint8_t node) {
  PdoSetup p;
  p.communication = od301::kTpdo1Communication;
  p.mapping = od301::kTpdo1Mapping;
  p.cob_id = cob::kTpdo1 + node;
  p.layout = &cia402_tpdo_layout();
  p.slot_base = kSlotTpdoMapping;
  p.check_tag = kCheckTpdo;
  return p;
}

bool same_object(const PdoEntry& a, std::uint16_t index) noexcept {
  return a.index == index && a.sub == 0;
}

std::string hex32(std::uint32_t v) {
  static constexpr char kDigits[] = "0123456789ABCDEF";
  std::string out = "0x";
  for (int k = 28; k >= 0; k -= 4) out += kDigits[(v >> k) & 0xF];
  return out;
}

// The torque objects' widths, the mode and 0x60C2's pair as the drive's EDS gives them;
// what it cannot do is refused here, before any bus traffic, naming the fix.
void plan_from_eds(AxisPlan& plan, const EdsDevice& eds, std::uint32_t period_us,
                   const std::string& who) {
  const auto bad = [&](const std::string& m) { throw std::invalid_argument(who + m); };
  const EdsEntry* target = eds.find(od402::kTargetTorque, 0);
  if (target == nullptr || !target->pdo_mapping ||
      (target->size_bytes() != 2 && target->size_bytes() != 4))
    bad("0x6071 (target torque) is " +
        std::string(target == nullptr      ? "not in its EDS"
                    : !target->pdo_mapping ? "not PDO-mappable in its EDS"
                                           : "neither 16 nor 32 bit in its EDS") +
        ": rtms commands torque through RPDO1, so this drive cannot run it (use a drive "
        "with a mappable target torque)");
  plan.target_torque_bits = static_cast<std::uint8_t>(8 * target->size_bytes());
  // The torque actual value is shown, not needed: a drive that has none, cannot map it
  // or has it 32 bit (no room beside the statusword and position) runs without it.
  const EdsEntry* actual = eds.find(od402::kTorqueActual, 0);
  plan.torque_actual_bits =
      actual != nullptr && actual->pdo_mapping && actual->size_bytes() == 2 ? 16 : 0;
  plan.torque_size_at_start_up = false;
  const EdsEntry* modes = eds.find(od402::kSupportedDriveModes, 0);
  if (modes != nullptr && modes->value()) {
    const auto v = static_cast<std::uint32_t>(modes->value()->number);
    plan.mode_at_start_up = false;
    if ((v & od402::kSupportsCyclicSyncTorque) != 0)
      plan.mode = od402::kModeCyclicSyncTorque;
    else if ((v & od402::kSupportsProfileTorque) != 0)
      plan.mode = od402::kModeProfileTorque;
    else
      bad("0x6502 (supported drive modes) = " + hex32(v) +
          " in its EDS offers neither cyclic synchronous torque (bit 9) nor profile torque "
          "(bit 3): rtms commands torque only (use a drive or firmware with mode 10 or 4)");
  }
  const auto ranges = accepted_interpolation_ranges(eds);
  if (!ranges) {
    plan.period.reset();  // no 0x60C2: the drive takes its cycle from 0x1006
    return;
  }
  plan.period = interpolation_period(period_us, eds);
  if (!plan.period)
    bad("0x60C2 (interpolation time period) cannot give the loop period " +
        std::to_string(period_us) + " us within its EDS's limits; the drive takes " +
        accepted_periods(eds) + ": set loop.period_us to one of these");
}

Cia402Servo::AxisBuses one_bus(std::shared_ptr<CanopenBus> bus) {
  Cia402Servo::AxisBuses all;
  all.fill(std::move(bus));
  return all;
}
}  // namespace

void Cia402Servo::plan_axis(Axis& a) {
  const std::size_t i = a.index;
  const EdsDevice* eds = config_.eds[i].get();
  AxisPlan& plan = a.plan;
  plan.from_eds = eds != nullptr;
  plan.period = interpolation_period(config_.cycle_period_us);
  if (eds != nullptr) {
    plan_from_eds(plan, *eds, config_.cycle_period_us,
                  "cia402: axis " + std::to_string(i + 1) + " (node " + std::to_string(a.node) +
                      ", EDS " + eds->file + "): ");
  } else if (config_.cycle_period_us % 1000 == 0 && plan.period->index != -3 &&
             config_.cycle_period_us / 1000 <= 255) {
    // Nanotec's and Delta's drives take whole milliseconds only (index −3).
    plan.period_fallback =
        InterpolationPeriod{static_cast<std::uint8_t>(config_.cycle_period_us / 1000), -3};
  }
  a.rpdo_want = plan.target_torque_bits == 32 ? cia402_rpdo_layout_32() : cia402_rpdo_layout();
  a.tpdo_want = plan.torque_actual_bits == 16 ? cia402_tpdo_layout() : cia402_tpdo_layout_32();
  a.rpdo_alt = cia402_rpdo_layout_32();
  a.tpdo_alt = cia402_tpdo_layout_32();
  a.rpdo_setup = rpdo_setup(a.node, config_.rpdo_deadline_ms);
  a.tpdo_setup = tpdo_setup(a.node);
  a.rpdo_setup.layout = &a.rpdo_want;
  a.tpdo_setup.layout = &a.tpdo_want;
  // Without an EDS the sizes are the drive's to say: 16 bit first, its refusal tries 32
  // (a torque actual value that is refused is left out).
  if (eds == nullptr) {
    a.rpdo_setup.fallback = &a.rpdo_alt;
    a.tpdo_setup.fallback = &a.tpdo_alt;
  }
  const std::string period = std::to_string(config_.cycle_period_us) + " us";
  a.period_fix =
      plan.period_fallback
          ? "the drive took the loop period " + period + " neither as " + pair_text(*plan.period) +
                " nor as " + pair_text(*plan.period_fallback) +
                ": set loop.period_us to one its manual lists for 0x60C2, or give the node's "
                "eds so that the start-up picks the pair its limits allow"
          : "the drive took the loop period " + period + " not as " + pair_text(*plan.period) +
                (config_.cycle_period_us % 1000 == 0
                     ? ""
                     : ", and it is not a whole number of ms (index -3, which drives such as "
                       "Nanotec's and Delta's take only)") +
                ": set loop.period_us to a whole number of ms (e.g. 1000 or 2000), or give "
                "the node's eds so that the start-up picks the pair its limits allow";
}

void Cia402Servo::add_mode_steps(Axis& a) {
  NodeStartup& st = a.startup;
  const auto write_mode = [&st](std::int8_t m) {
    const std::size_t at =
        st.add_write(od402::kModesOfOperation, 0, static_cast<std::uint8_t>(m), 1);
    st.add_verify(od402::kModesOfOperationDisplay, 0, static_cast<std::uint8_t>(m), 1);
    return at;
  };
  if (!a.plan.mode_at_start_up) {
    write_mode(a.plan.mode);
    return;
  }
  // 0x6502 (optional) says which; a drive without it gets 10 tried and 4 on a refusal.
  const EdsDevice* eds = config_.eds[a.index].get();
  if (eds == nullptr || eds->has_object(od402::kSupportedDriveModes))
    st.add_read(od402::kSupportedDriveModes, 0, kSlotDriveModes, true);
  a.mode_check = st.add_check(kCheckMode);
  a.mode_cst_write = write_mode(od402::kModeCyclicSyncTorque);
  const std::size_t over_pt = st.add_jump();
  const std::size_t pt = write_mode(od402::kModeProfileTorque);
  const std::size_t over_refusal = st.add_jump();
  const std::size_t refusal = st.add_check(kCheckNoTorqueMode);
  const std::size_t after = st.next_step();
  st.branch(a.mode_check, pt);
  st.branch(a.mode_cst_write, pt);
  st.branch(pt, refusal);
  st.branch(over_pt, after);
  st.branch(over_refusal, after);
}

void Cia402Servo::add_period_steps(Axis& a) {
  // Many drives take the cycle of the cyclic synchronous modes from 0x60C2 rather than
  // 0x1006; a drive without the object (it is optional) skips it.
  if (!a.plan.period) return;
  NodeStartup& st = a.startup;
  const auto write_pair = [&st](const InterpolationPeriod& p, bool optional) {
    const std::size_t at = st.add_write(od402::kInterpolationTimePeriod, 1, p.value, 1, optional);
    st.add_write(od402::kInterpolationTimePeriod, 2, static_cast<std::uint8_t>(p.index), 1,
                 optional);
    return at;
  };
  a.period_first = write_pair(*a.plan.period, true);
  if (a.plan.from_eds) return;  // a pair within its limits: a refusal is a failure
  const std::size_t over = st.add_jump();
  if (a.plan.period_fallback) {
    a.period_alt = write_pair(*a.plan.period_fallback, false);
    const std::size_t over_refusal = st.add_jump();
    const std::size_t refusal = st.add_check(kCheckPeriod);
    st.branch(a.period_alt, refusal);
    st.branch(a.period_alt + 1, refusal);
    st.branch(over_refusal, st.next_step());
    st.branch(a.period_first, a.period_alt);
    st.branch(a.period_first + 1, a.period_alt);
  } else {
    const std::size_t refusal = st.add_check(kCheckPeriod);
    st.branch(a.period_first, refusal);
    st.branch(a.period_first + 1, refusal);
  }
  st.branch(over, st.next_step());
}

Cia402Servo::Cia402Servo(std::shared_ptr<CanopenBus> bus, const Cia402Config& config)
    : Cia402Servo(one_bus(std::move(bus)), config) {}

Cia402Servo::Cia402Servo(const AxisBuses& buses, const Cia402Config& config) : config_(config) {
  // The distinct buses in the order of their first axis; each axis points at its own.
  for (std::size_t i = 0; i < kAxes; ++i) {
    if (!buses[i])
      throw std::invalid_argument("cia402: no CANopen bus for axis " + std::to_string(i + 1));
    std::size_t b = 0;
    while (b < bus_count_ && buses_[b].bus != buses[i]) ++b;
    if (b == bus_count_) {
      buses_[b].bus = buses[i];
      config_.validate(buses[i]->config().master_heartbeat_ns);
      ++bus_count_;
    }
    axes_[i].bus = b;
  }
  const StartupTimeouts timeouts{config_.boot_timeout_ns, config_.sdo_timeout_ns,
                                 config_.state_timeout_ns, config_.boot_retries};
  for (std::size_t i = 0; i < kAxes; ++i) {
    Axis& a = axes_[i];
    a.owner = this;
    a.index = i;
    a.node = config_.node_ids[i];
    a.startup = NodeStartup(a.node, timeouts);
    a.startup.set_hooks(&a);
    a.brake_sdo = SdoClient(a.node, config_.sdo_timeout_ns);
    plan_axis(a);
    build_startup(a);
  }
  std::size_t attached = 0;
  std::size_t claimed = 0;
  try {
    for (; attached < kAxes; ++attached)
      bus_of(axes_[attached])
          .attach(axes_[attached].node, axes_[attached],
                  "cia402 axis " + std::to_string(attached + 1));
    for (; claimed < bus_count_; ++claimed) buses_[claimed].bus->claim_sync("cia402");
  } catch (...) {
    for (std::size_t i = 0; i < attached; ++i) bus_of(axes_[i]).detach(axes_[i].node);
    for (std::size_t b = 0; b < claimed; ++b) buses_[b].bus->release_sync();
    throw;
  }
  for (std::size_t b = 0; b < bus_count_; ++b) {
    buses_[b].sync_checked = buses_[b].bus->sync_cycles();
    buses_[b].bus_off_seen = buses_[b].bus->health().bus_off_events;
  }
  for (Axis& a : axes_) a.startup.begin();
}

void Cia402Servo::build_startup(Axis& a) {
  const std::size_t i = a.index;
  a.rpdo = a.rpdo_want;
  a.tpdo = a.tpdo_want;
  NodeStartup& st = a.startup;
  add_identity_reads(st);
  st.add_check(kCheckIdentity);
  // The config's vendor settings, after the identity (a wrong device gets none of them)
  // and before the rated torque is read: a config can set 0x6076 on a drive that ships it
  // 0 (Elmo), and the rest of the start-up runs on what they set.
  for (const ExtraSdoWrite& w : config_.sdo_writes) {
    if ((w.axes & (1U << i)) == 0) continue;
    st.add_write(w.index, w.sub, w.value, w.size);
    st.add_verify(w.index, w.sub, w.value, w.size);
  }
  st.add_read(od402::kRatedTorque, 0, kSlotRatedTorque, true);
  st.add_check(kCheckScaling);
  a.rpdo_steps = add_pdo_setup(st, a.rpdo_setup);
  a.tpdo_steps = add_pdo_setup(st, a.tpdo_setup);
  // What the drive does by itself when the master dies, and on a shutdown or disable
  // operation: each read back; a drive without one keeps its own (logged, log_guards).
  if (config_.unused_pdos_off) add_unused_pdos_off(st, 1, 1);
  a.guards_first = st.next_step();
  for (const auto& [index, sub, value, size] :
       {std::tuple{od402::kAbortConnectionOption, std::uint8_t{0},
                   static_cast<std::uint16_t>(config_.abort_connection_option), std::uint8_t{2}},
        std::tuple{od301::kErrorBehaviour, std::uint8_t{1},
                   static_cast<std::uint16_t>(config_.comm_error_behaviour), std::uint8_t{1}},
        std::tuple{od402::kShutdownOption, std::uint8_t{0},
                   static_cast<std::uint16_t>(config_.shutdown_option), std::uint8_t{2}},
        std::tuple{od402::kDisableOperationOption, std::uint8_t{0},
                   static_cast<std::uint16_t>(config_.disable_operation_option),
                   std::uint8_t{2}}}) {
    st.add_write(index, sub, value, size, true);
    st.add_verify(index, sub, value, size, true);
  }
  a.guards_last = st.next_step() - 1;
  // 0x6072 is optional in CiA 402 (ZeroErr's eDriver and maxon's EPOS4 have none): rtms
  // limits every command to max_torque_permille itself, and a drive without the object
  // keeps its own limit (logged, log_guards).
  a.max_torque_step = st.add_write(od402::kMaxTorque, 0, config_.max_torque_permille, 2, true);
  // Target torque 0 in the size the drive has: 16 bit, or 32 (from the EDS, or on the
  // refusal of a 16-bit write by a drive without one).
  if (a.plan.torque_size_at_start_up) {
    const std::size_t w16 = st.add_write(od402::kTargetTorque, 0, 0, 2);
    const std::size_t over = st.add_jump();
    st.branch(w16, st.add_write(od402::kTargetTorque, 0, 0, 4));
    st.branch(over, st.next_step());
  } else {
    st.add_write(od402::kTargetTorque, 0, 0, a.plan.target_torque_bits / 8);
  }
  add_mode_steps(a);
  // 0x1006 is optional in CiA 301: a drive without it (maxon's EPOS4) takes the cycle from
  // 0x60C2 or from the SYNCs themselves.
  st.add_write(od301::kCyclePeriod, 0, config_.cycle_period_us, 4, true);
  add_period_steps(a);
  // A drive without 0x605A (ZeroErr's eDriver) quick-stops as its firmware does (logged,
  // log_guards): rtms's held stop does not need it, its fault stop may end disabled.
  a.quick_stop_option_step = st.add_write(
      od402::kQuickStopOption, 0, static_cast<std::uint16_t>(config_.quick_stop_option), 2, true);
  st.add_write(od402::kFaultReactionOption, 0,
               static_cast<std::uint16_t>(config_.fault_reaction_option), 2);
  if (config_.torque_slope_permille_s > 0)
    st.add_write(od402::kTorqueSlope, 0, config_.torque_slope_permille_s, 4);
  if (config_.max_motor_speed_rpm[i] > 0)
    st.add_write(od402::kMaxMotorSpeed, 0, config_.max_motor_speed_rpm[i], 4);
  // The stop: the quick stop's ramp, and the brake output's mask so that rtms's
  // 0x60FE:1 "set brake" acts (a drive without 0x60FE skips it; its brake commands
  // then fail and a stop waits brake_timeout, logged).
  if (config_.quick_stop_decel_rad_s2[i] > 0)
    st.add_write(od402::kQuickStopDeceleration, 0,
                 static_cast<std::uint32_t>(std::lround(config_.quick_stop_decel_counts_s2(i))), 4);
  if (config_.brake_engage_ms[i] >= 0)
    st.add_write(od402::kDigitalOutputs, 2, od402::kOutputSetBrake, 4, true);
  st.add_write(od301::kProducerHeartbeat, 0, config_.heartbeat_period_ms, 2);
  if (config_.drive_master_timeout_ms > 0)
    st.add_write(od301::kConsumerHeartbeat, 1,
                 (static_cast<std::uint32_t>(bus_of(a).config().master_node_id) << 16) |
                     config_.drive_master_timeout_ms,
                 4);
}

Cia402Servo::~Cia402Servo() {
  if (positions_link_ && positions_link_->servo == this) positions_link_->servo = nullptr;
  for (const Axis& a : axes_) bus_of(a).detach(a.node);
  for (std::size_t b = 0; b < bus_count_; ++b) buses_[b].bus->release_sync();
}

void Cia402Servo::Axis::on_frame(const can::TimedFrame& f) noexcept {
  owner->on_axis_frame(*this, f);
}

CheckResult Cia402Servo::Axis::check(NodeStartup&, std::uint8_t tag) noexcept {
  return owner->check_axis(*this, tag);
}

CheckResult Cia402Servo::check_scaling(Axis& a) noexcept {
  const NodeStartup& st = a.startup;
  const std::uint32_t found = st.slot(kSlotRatedTorque).value_or(0);
  a.s.rated_torque_mnm = found;
  AxisScale& scale = config_.scale[a.index];
  if (config_.rated_torque_from_drive[a.index]) {
    // Nothing to scale torques with: refuse rather than guess.
    if (found == 0)
      return CheckResult::fail(StartupError::kWrongScaling, od402::kRatedTorque, 0, 0, found);
    scale.rated_torque_nm = found / config_.rated_torque_units_per_nm;
    return CheckResult::pass();
  }
  const double units = config_.rated_torque_units_per_nm;
  const auto configured = static_cast<std::uint32_t>(std::lround(scale.rated_torque_nm * units));
  // A drive without a readable 0x6076 keeps the config's value (logged).
  if (st.slot(kSlotRatedTorque) &&
      std::fabs(scale.rated_torque_nm * units - found) >
          config_.rated_torque_tolerance * std::max<double>(found, 1.0))
    return CheckResult::fail(StartupError::kWrongScaling, od402::kRatedTorque, 0, configured,
                             found);
  return CheckResult::pass();
}

CheckResult Cia402Servo::check_mode(const Axis& a) const noexcept {
  const auto modes = a.startup.slot(kSlotDriveModes);
  if (!modes || (*modes & od402::kSupportsCyclicSyncTorque) != 0) return CheckResult::pass();
  if ((*modes & od402::kSupportsProfileTorque) != 0) return CheckResult::take_branch();
  CheckResult r =
      CheckResult::fail(StartupError::kUnsupported, od402::kSupportedDriveModes, 0, 0, *modes);
  r.fix =
      "the drive offers neither cyclic synchronous torque (bit 9) nor profile torque (bit 3): "
      "rtms commands torque only (use a drive or firmware with mode 10 or 4)";
  return r;
}

CheckResult Cia402Servo::check_axis(Axis& a, std::uint8_t tag) noexcept {
  const NodeStartup& st = a.startup;
  switch (tag) {
    case kCheckIdentity:
      return check_identity(st, od301::kProfileDrive, config_.identity);
    case kCheckScaling:
      return check_scaling(a);
    case kCheckMode:
      return check_mode(a);
    case kCheckNoTorqueMode: {
      CheckResult r = CheckResult::fail(StartupError::kUnsupported, od402::kModesOfOperation, 0,
                                        static_cast<std::uint8_t>(od402::kModeProfileTorque), 0);
      r.abort_code = st.branch_abort_code();
      r.fix =
          "the drive took neither mode 10 (cyclic synchronous torque) nor mode 4 (profile "
          "torque): rtms commands torque only (use a drive or firmware with one of them)";
      return r;
    }
    case kCheckPeriod: {
      CheckResult r = CheckResult::fail(StartupError::kUnsupported, od402::kInterpolationTimePeriod,
                                        2, config_.cycle_period_us, 0);
      r.abort_code = st.branch_abort_code();
      for (std::size_t at = a.period_first; at < st.step_count(); ++at)
        if (st.branched(at) && st.step_at(at).index == od402::kInterpolationTimePeriod)
          r.sub = st.step_at(at).sub;
      r.fix = a.period_fix;
      return r;
    }
    case kCheckRpdo: {
      const PdoSetup& p = a.rpdo_setup;
      if (const CheckResult r = mapping_refused(st, p, a.rpdo_steps); !r.ok) return r;
      const auto l = read_back_mapping(st, p.slot_base);
      if (!l) return mapping_lacks(st, p, p.layout->entry(0));
      // rtms fills the controlword, the target torque and the mode.
      for (std::size_t k = 0; k < l->size(); ++k) {
        const PdoEntry& e = l->entry(k);
        if (!same_object(e, od402::kControlword) && !same_object(e, od402::kTargetTorque) &&
            !same_object(e, od402::kModesOfOperation)) {
          CheckResult r = mapping_lacks(st, p, e);
          r.carries = true;
          return r;
        }
      }
      for (std::size_t k = 0; k < p.layout->size(); ++k)
        if (!l->find(p.layout->entry(k).index)) return mapping_lacks(st, p, p.layout->entry(k));
      return CheckResult::pass();
    }
    case kCheckTpdo: {
      const PdoSetup& p = a.tpdo_setup;
      if (const CheckResult r = mapping_refused(st, p, a.tpdo_steps); !r.ok) return r;
      const auto l = read_back_mapping(st, p.slot_base);
      // The statusword and the position are needed; the torque actual value is shown
      // when it is there.
      if (!l) return mapping_lacks(st, p, p.layout->entry(0));
      for (std::size_t k = 0; k < 2; ++k)
        if (!l->find(p.layout->entry(k).index)) return mapping_lacks(st, p, p.layout->entry(k));
      return CheckResult::pass();
    }
    default:
      return CheckResult::pass();
  }
}

LogLine Cia402Servo::axis_line(const Axis& a) const noexcept {
  LogLine line;
  line.t_ns = bus_of(a).clock().now_ns();
  line.add("cia402 axis ").dec(a.index + 1).add(" (node ").dec(a.node).add("): ");
  return line;
}

void Cia402Servo::log_axis(const Axis&, bool warning, LogLine& line) noexcept {
  line.warning = warning;
  if (log_) log_->push(line);
}

void Cia402Servo::on_started(Axis& a) noexcept {
  const NodeStartup& st = a.startup;
  AxisStatus& s = a.s;
  // A drive that booted again has its outputs at their power-on value (brake not set);
  // the brake command is sent again if one is wanted.
  s.brake_closed = false;
  s.brake_failed = false;
  a.brake_out = false;
  a.brake_tries = 0;
  a.brake_sdo.reset();
  note_plan(a);
  LogLine line = axis_line(a);
  describe_identity(line, st);
  line.add(", rated torque ");
  if (config_.rated_torque_from_drive[a.index])
    line.fixed(config_.scale[a.index].rated_torque_nm, 3).add(" N·m from 0x6076");
  else if (st.slot(kSlotRatedTorque))
    line.dec(s.rated_torque_mnm)
        .add(config_.rated_torque_units_per_nm == 1e6 ? " µN·m" : " mN·m")
        .add(" (0x6076) agrees with the config");
  else
    line.fixed(config_.scale[a.index].rated_torque_nm, 3)
        .add(" N·m from the config (0x6076 not readable)");
  for (const auto& [m, name, n] : {std::tuple{s.rpdo_mapping, "RPDO1", a.rpdo.size()},
                                   std::tuple{s.tpdo_mapping, "TPDO1", a.tpdo.size()}})
    if (m == PdoMapping::kFixed)
      line.add(", ").add(name).add(" mapping fixed by the drive (").dec(n).add(" objects)");
  log_plan(a, line);
  log_axis(a, false, line);
  log_guards(a);
}

// What the start-up used, as it ran: the mappings the drive took (the layouts the cycle
// packs and unpacks by), the mode and 0x60C2's pair.
void Cia402Servo::note_plan(Axis& a) noexcept {
  const NodeStartup& st = a.startup;
  AxisStatus& s = a.s;
  s.rpdo_mapping = mapping_in_use(st, a.rpdo_steps);
  s.tpdo_mapping = mapping_in_use(st, a.tpdo_steps);
  a.rpdo = s.rpdo_mapping == PdoMapping::kFallback ? a.rpdo_alt : a.rpdo_want;
  a.tpdo = s.tpdo_mapping == PdoMapping::kFallback ? a.tpdo_alt : a.tpdo_want;
  if (s.rpdo_mapping == PdoMapping::kFixed)
    a.rpdo = read_back_mapping(st, kSlotRpdoMapping).value_or(a.rpdo);
  if (s.tpdo_mapping == PdoMapping::kFixed)
    a.tpdo = read_back_mapping(st, kSlotTpdoMapping).value_or(a.tpdo);
  a.rpdo_cw = a.rpdo.find(od402::kControlword).value_or(kAbsent);
  a.rpdo_torque = a.rpdo.find(od402::kTargetTorque).value_or(kAbsent);
  a.rpdo_mode = a.rpdo.find(od402::kModesOfOperation).value_or(kAbsent);
  a.tpdo_sw = a.tpdo.find(od402::kStatusword).value_or(kAbsent);
  a.tpdo_pos = a.tpdo.find(od402::kPositionActual).value_or(kAbsent);
  a.tpdo_torque = a.tpdo.find(od402::kTorqueActual).value_or(kAbsent);
  s.target_torque_bits = a.rpdo_torque == kAbsent ? 0 : a.rpdo.entry(a.rpdo_torque).bits;
  s.torque_actual_bits = a.tpdo_torque == kAbsent ? 0 : a.tpdo.entry(a.tpdo_torque).bits;
  const bool pt = a.plan.mode_at_start_up
                      ? st.branched(a.mode_check) || st.branched(a.mode_cst_write)
                      : a.plan.mode == od402::kModeProfileTorque;
  s.mode = pt ? od402::kModeProfileTorque : od402::kModeCyclicSyncTorque;
  s.period_written = a.plan.period && !st.skipped(a.period_first);
  const bool alt = a.period_alt != PdoSteps::kNoStep &&
                   (st.branched(a.period_first) || st.branched(a.period_first + 1));
  if (a.plan.period) s.period = alt ? *a.plan.period_fallback : *a.plan.period;
}

void Cia402Servo::log_plan(const Axis& a, LogLine& line) const noexcept {
  const AxisStatus& s = a.s;
  line.add(", mode ").sdec(s.mode).add(s.mode == od402::kModeCyclicSyncTorque
                                           ? " (cyclic synchronous torque)"
                                           : " (profile torque, on the synchronous RPDO)");
  line.add(", target torque ").dec(s.target_torque_bits).add(" bit, torque actual ");
  if (s.torque_actual_bits == 0)
    line.add("not mapped (shown as 0)");
  else
    line.dec(s.torque_actual_bits).add(" bit");
  if (s.period_written)
    line.add(", 0x60C2 = ").dec(s.period.value).add(" × 10^").sdec(s.period.index).add(" s");
  else
    line.add(", no 0x60C2");
  line.add(a.plan.from_eds ? " (planned from its EDS)" : "");
}

namespace {
std::string_view abort_connection_text(std::int16_t option) noexcept {
  switch (option) {
    case 0:
      return "no action";
    case 1:
      return "fault";
    case 2:
      return "disable voltage";
    case 3:
      return "quick stop";
    default:
      return "the vendor's";
  }
}
}  // namespace

void Cia402Servo::log_guards(const Axis& a) noexcept {
  // What stops this drive when rtms dies: its RPDO deadline if it has one, its heartbeat
  // watch on the master either way, reacting by 0x6007.
  const NodeStartup& st = a.startup;
  const bool deadline = config_.rpdo_deadline_ms > 0 && !st.skipped(a.rpdo_steps.deadline);
  const bool own_reaction = st.skipped(a.guards_first);
  LogLine line = axis_line(a);
  const bool warn = config_.rpdo_deadline_ms > 0 && !deadline;
  if (warn)
    line.add(
        "no RPDO deadline (0x1400:05 not on the drive): a dead master is caught only by "
        "its heartbeat consumer 0x1016, ");
  else
    line.add("a dead master is caught by ");
  if (deadline)
    line.add("the RPDO deadline 0x1400:05 after ").dec(config_.rpdo_deadline_ms).add(" ms and ");
  if (config_.drive_master_timeout_ms > 0)
    line.add("the heartbeat consumer 0x1016 watching the master's heartbeat (node ")
        .dec(bus_of(a).config().master_node_id)
        .add(", every ")
        .dec(static_cast<std::uint64_t>(bus_of(a).config().master_heartbeat_ns / rt::kNsPerMs))
        .add(" ms) after ")
        .dec(config_.drive_master_timeout_ms)
        .add(" ms");
  else
    line.add("nothing (drive_master_timeout_ms 0)");
  line.add(", reacting by 0x6007 = ");
  if (own_reaction)
    line.add("the drive's own (0x6007 not on the drive)");
  else
    line.sdec(config_.abort_connection_option)
        .add(" (")
        .add(abort_connection_text(config_.abort_connection_option))
        .add(')');
  line.add(": it stops by itself within ").dec(config_.dead_master_bound_ms(deadline)).add(" ms");
  log_axis(a, warn || own_reaction, line);
  if (st.skipped(a.max_torque_step)) {
    LogLine limit = axis_line(a);
    limit.add("0x6072 (max torque) not on the drive: its own torque limit applies; rtms limits ")
        .add("its commands to max_torque_permille ")
        .dec(config_.max_torque_permille);
    log_axis(a, true, limit);
  }
  if (st.skipped(a.quick_stop_option_step)) {
    LogLine qs = axis_line(a);
    qs.add("0x605A (quick stop option code) not on the drive: its quick stop (a fault stop, ")
        .add("a dead master) acts as its firmware does, and may end disabled, dropping a ")
        .add("gravity-loaded axis onto its brake");
    log_axis(a, true, qs);
  }
  for (std::size_t at = a.guards_first; at <= a.guards_last; at += 2) {
    if (at == a.guards_first || !st.skipped(at)) continue;
    const SdoStep& s = st.step_at(at);
    LogLine skip = axis_line(a);
    skip.object(s.index, s.sub)
        .add(" (")
        .add(object_name(s.index, s.sub))
        .add(") not on the drive: its own setting applies");
    log_axis(a, false, skip);
  }
}

void Cia402Servo::on_axis_frame(Axis& a, const can::TimedFrame& tf) noexcept {
  const can::CanFrame& f = tf.frame;
  AxisStatus& s = a.s;
  switch (function_of(f.id)) {
    case cob::kHeartbeat: {
      const auto state = decode_heartbeat(f);
      if (!state) return;
      if (s.phase == AxisPhase::kStartup) {
        a.startup.on_frame(tf);
        return;
      }
      a.heartbeat.on_heartbeat(*state, tf.t_ns);
      if (*state == NmtState::kBootUp)
        latch(a, AxisFault::kUnexpectedBootUp, emcy::kHeartbeat, true);
      else if (*state != NmtState::kOperational)
        latch(a, AxisFault::kNmtStateChanged, emcy::kHeartbeat, true);
      return;
    }
    case cob::kSdoTx:
      if (s.phase == AxisPhase::kStartup)
        a.startup.on_frame(tf);
      else if (a.brake_out)
        (void)a.brake_sdo.on_frame(f);
      return;
    case cob::kEmcy: {
      const auto e = decode_emcy(f);
      if (e) on_emcy(a, *e, tf.t_ns);
      return;
    }
    case cob::kTpdo1: {
      if (s.phase == AxisPhase::kStartup) return;
      const PdoLayout& layout = a.tpdo;
      if (f.len != layout.bytes()) {
        ++s.bad_tpdos;
        return;
      }
      // At the cycle's start, a TPDO that answers this cycle's SYNC came before its SYNC
      // was due: it counts in the next cycle's accounting (step_axis).
      if (bus_of(a).answers_current_sync(tf.t_ns)) {
        if (a.tpdo_next) ++s.late_tpdos;
        a.tpdo_next = true;
      } else {
        if (a.tpdo_new) ++s.late_tpdos;
        a.tpdo_new = true;
        a.tpdo_account.on_tpdo();
      }
      ++s.tpdos;
      s.statusword = static_cast<std::uint16_t>(layout.get(f, a.tpdo_sw));
      s.position_counts = layout.get_signed(f, a.tpdo_pos);
      s.torque_actual_permille =
          a.tpdo_torque == kAbsent
              ? std::int16_t{0}
              : static_cast<std::int16_t>(std::clamp(layout.get_signed(f, a.tpdo_torque),
                                                     std::int32_t{-32768}, std::int32_t{32767}));
      const AxisScale& scale = config_.scale[a.index];
      s.q_rad = scale.q_rad(s.position_counts);
      s.torque_actual_nm = scale.joint_torque_nm(s.torque_actual_permille);
      s.drive_state = decode_statusword(s.statusword);
      s.have_tpdo = true;
      s.sample_ns = bus_of(a).sync_before_ns(tf.t_ns);
      return;
    }
    default:
      return;
  }
}

void Cia402Servo::on_emcy(Axis& a, const Emcy& e, std::int64_t t_ns) noexcept {
  AxisStatus& s = a.s;
  ++s.emcys;
  s.last_emcy_code = e.error_code;
  s.last_error_register = e.error_register;
  const EmcyClass c = classify_emcy(e, config_.emcy_warnings);
  // One line per change of code: a drive that repeats an EMCY (some do, every cycle)
  // does not fill the log; warnings of changing codes at most every kEmcyLogGapNs.
  bool log = false;
  switch (c) {
    case EmcyClass::kReset:
      log = a.emcy_logged != emcy::kNoError;
      break;
    case EmcyClass::kWarning:
      ++s.emcy_warnings;
      s.last_warning_code = e.error_code;
      s.last_warning_register = e.error_register;
      log = e.error_code != a.emcy_logged &&
            (!a.warning_logged || t_ns - a.warning_logged_ns >= kEmcyLogGapNs);
      if (log) {
        a.warning_logged = true;
        a.warning_logged_ns = t_ns;
      }
      break;
    case EmcyClass::kError:
      log = e.error_code != a.emcy_logged;
      break;
  }
  // During start-up a drive reports what it stored before the reset; the fault bit of
  // its first statusword is what counts then.
  const bool latches = c == EmcyClass::kError && s.phase != AxisPhase::kStartup;
  if (log) {
    a.emcy_logged = e.error_code;
    LogLine line = axis_line(a);
    describe_emcy(line, e, c);
    if (c == EmcyClass::kWarning)
      line.add(": counted, not latched");
    else if (latches)
      line.add(": the axis faults");
    else if (c == EmcyClass::kError)
      line.add(": during the start-up, not latched");
    log_axis(a, c != EmcyClass::kReset, line);
  }
  if (latches) latch(a, AxisFault::kEmcy, e.error_code, false);
}

bool Cia402Servo::any_fault() const noexcept {
  for (const Axis& a : axes_)
    if (a.s.fault != AxisFault::kNone) return true;
  return false;
}

void Cia402Servo::latch(Axis& a, AxisFault why, std::uint32_t code, bool lost) noexcept {
  AxisStatus& s = a.s;
  if (s.fault == AxisFault::kNone) {
    if (!any_fault()) {
      first_fault_code_ = code;
      fault_quick_stop_ = true;
    }
    s.fault = why;
    s.fault_code = code;
    ++s.faults;
  }
  if (lost) {
    s.lost = true;
    // A lost node's start-up cannot go on; its reset starts it again.
    if (s.phase == AxisPhase::kStartup) a.startup.abort();
  }
  // Any fault stops the arm, not only the axis: torque goes to zero everywhere and a
  // new enable() is needed after the reset.
  enable_requested_ = false;
  for (Axis& b : axes_)
    if (b.s.phase == AxisPhase::kEnabling || b.s.phase == AxisPhase::kEnabled)
      b.s.phase = AxisPhase::kReady;
}

void Cia402Servo::clear(Axis& a) noexcept {
  a.s.fault = AxisFault::kNone;
  a.s.fault_code = 0;
  a.s.lost = false;
  a.s.reset_failed = false;
  a.emcy_logged = emcy::kNoError;  // the same error again after a reset is news
  if (!any_fault()) first_fault_code_ = 0;
}

// step_axis()'s stages, in the order of a cycle. Each works on one axis, noexcept and
// allocation-free as the cycle is; a fault is latch()'s, which stops the whole arm.

// The fault reset's first cycle. A lost node is started again from its boot (not on a bus
// that is off: nothing can start there); a drive that still talks begins the bit-7 edge,
// with the controlword's bit 7 low this cycle. True when that edge began now, so that the
// sequence's next step waits for the next cycle.
bool Cia402Servo::begin_reset(Axis& a) noexcept {
  AxisStatus& s = a.s;
  if (s.fault == AxisFault::kNone) return false;
  s.reset_failed = false;
  if (s.lost) {
    if (buses_[a.bus].off_now) {
      s.reset_failed = true;  // nothing can be started on a bus that is off
    } else {
      s.phase = AxisPhase::kStartup;
      a.startup.begin();
      a.heartbeat.stop();
      a.tpdo_new = false;
      a.tpdo_next = false;
      s.have_tpdo = false;
      s.fresh = false;
    }
    return false;
  }
  if (s.phase == AxisPhase::kStartup) return false;
  s.phase = AxisPhase::kResetting;
  a.reset_step = ResetStep::kLow;
  return true;
}

// The start-up (NodeStartup: the SDO steps, the checks): one step a cycle. Done, the axis
// is ready, its TPDO accounting and heartbeat start afresh; failed, why is kept in the
// status and logged, and the axis faults as lost (its reset starts it again).
void Cia402Servo::step_startup(Axis& a, std::int64_t now) noexcept {
  AxisStatus& s = a.s;
  a.startup.step(bus_of(a), now);
  if (a.startup.boot_retries() != a.boot_retries_logged) {
    a.boot_retries_logged = a.startup.boot_retries();
    if (a.boot_retries_logged > 0) {
      LogLine line = axis_line(a);
      describe_boot_retry(line, a.startup, config_.boot_timeout_ns, config_.boot_retries);
      log_axis(a, true, line);
    }
  }
  if (a.startup.done()) {
    on_started(a);
    s.phase = AxisPhase::kReady;
    s.missed_cycles = 0;
    s.fresh = false;
    a.tpdo_new = false;
    a.tpdo_next = false;
    a.tpdo_account.restart();
    a.heartbeat.start(now, config_.heartbeat_timeout_ns);
    // latch() aborts a start-up, so a faulted axis that gets here was restarted by
    // its reset. Communication is back; the reset goes on with the bit-7 edge, since
    // a drive cut off from its master has most likely faulted on its own.
    if (s.fault != AxisFault::kNone) {
      s.lost = false;
      s.phase = AxisPhase::kResetting;
      a.reset_step = ResetStep::kLow;
    }
  } else if (a.startup.failed()) {
    s.startup_error = a.startup.error();
    s.startup_abort_code = a.startup.abort_code();
    s.startup_failed_index = a.startup.current_step().index;
    s.startup_failed_sub = a.startup.current_step().sub;
    if (a.startup.error() == StartupError::kWrongDevice ||
        a.startup.error() == StartupError::kWrongScaling ||
        a.startup.error() == StartupError::kMappingUnusable ||
        a.startup.error() == StartupError::kMappingRefused ||
        a.startup.error() == StartupError::kUnsupported) {
      s.startup_failed_index = a.startup.check_result().index;
      s.startup_failed_sub = a.startup.check_result().sub;
    }
    LogLine line = axis_line(a);
    describe_startup_failure(line, a.startup);
    log_axis(a, true, line);
    if (s.fault == AxisFault::kNone)
      latch(a, AxisFault::kStartupFailed, emcy::kMasterStartupFailed, true);
    else
      s.reset_failed = true;
    a.startup.abort();
  }
}

// The TPDO against the SYNC that was due: fresh or missed, counted for the bus, and
// tpdo_fault_cycles missed in a row fault the axis. What answered this cycle's SYNC
// (sent at cycle_start) is the next accounting's news.
void Cia402Servo::account_tpdo(Axis& a, bool sync_was_due) noexcept {
  AxisStatus& s = a.s;
  if (sync_was_due) {
    s.fresh = a.tpdo_new;
    s.missed_cycles = a.tpdo_new ? 0 : s.missed_cycles + 1;
    if (!a.tpdo_new) bus_of(a).note_tpdo_late();
    if (a.tpdo_account.on_sync_due()) bus_of(a).note_tpdo_missing();
    if (s.missed_cycles >= config_.tpdo_fault_cycles)
      latch(a, AxisFault::kTpdoMissing, emcy::kRpdoTimeout, false);
  }
  a.tpdo_new = a.tpdo_next;
  if (a.tpdo_next) a.tpdo_account.on_tpdo();
  a.tpdo_next = false;
}

// The drive's supervision: its heartbeat, the statusword's fault bit, and while enabled
// a fresh statusword that left operation enabled or does not follow the command.
void Cia402Servo::supervise_drive(Axis& a, std::int64_t now) noexcept {
  AxisStatus& s = a.s;
  if (a.heartbeat.check(now) == HeartbeatConsumer::Verdict::kExpired)
    latch(a, AxisFault::kHeartbeatLost, emcy::kHeartbeat, true);
  if (s.have_tpdo && (s.statusword & sw::kFault) != 0)
    latch(a, AxisFault::kDriveFault, s.last_emcy_code != 0 ? s.last_emcy_code : emcy::kGeneric,
          false);
  // In a quick stop rtms asked for, the drive leaves operation enabled and stops following.
  if (quick_stop_requested_) return;
  if (s.phase == AxisPhase::kEnabled && s.fresh && s.drive_state != DriveState::kOperationEnabled)
    latch(a, AxisFault::kLeftOperation, emcy::kMasterLeftOperation, false);
  // Bit 12 means "follows the command value" in the cyclic synchronous modes only.
  if (s.phase == AxisPhase::kEnabled && s.fresh && s.drive_state == DriveState::kOperationEnabled &&
      config_.follow_fault_cycles > 0 && s.mode == od402::kModeCyclicSyncTorque)
    check_following(a);
}

// Operation enabled but bit 12 clear: the drive ignores the target torque (CiA 402,
// cyclic synchronous modes). Only fresh statuswords count; a held one says nothing new.
void Cia402Servo::check_following(Axis& a) noexcept {
  AxisStatus& s = a.s;
  s.not_following_cycles =
      (s.statusword & sw::kFollowsCommand) != 0 ? 0 : s.not_following_cycles + 1;
  if (s.not_following_cycles < config_.follow_fault_cycles) return;
  LogLine line = axis_line(a);
  line.add("operation enabled but statusword ")
      .hex(s.statusword, 4)
      .add(" has bit 12 clear (the target torque is ignored) for ")
      .dec(s.not_following_cycles)
      .add(" cycles: the axis faults (")
      .hex(emcy::kMasterNotFollowing, 4)
      .add(')');
  log_axis(a, true, line);
  latch(a, AxisFault::kNotFollowing, emcy::kMasterNotFollowing, false);
}

// The fault reset's bit-7 edge after its first cycle (compute_outputs writes the
// controlword): the rising edge, then the wait for a fresh statusword without the fault
// bit, which clears the fault, or for the state timeout, which leaves it. A node lost
// meanwhile ends the reset failed.
void Cia402Servo::step_fault_reset(Axis& a, std::int64_t now) noexcept {
  AxisStatus& s = a.s;
  if (s.lost) {
    s.phase = AxisPhase::kReady;
    s.reset_failed = true;
    return;
  }
  switch (a.reset_step) {
    case ResetStep::kLow:
      // Bit 7 was low for a cycle; now the rising edge.
      a.reset_step = ResetStep::kHigh;
      a.step_start_ns = now;
      break;
    case ResetStep::kHigh:
    case ResetStep::kWait:
      a.reset_step = ResetStep::kWait;
      if (s.fresh && s.missed_cycles == 0 && (s.statusword & sw::kFault) == 0) {
        clear(a);
        s.phase = AxisPhase::kReady;
      } else if (now - a.step_start_ns > config_.state_timeout_ns) {
        s.reset_failed = true;
        s.phase = AxisPhase::kReady;
      }
      break;
  }
}

void Cia402Servo::step_axis(Axis& a, std::int64_t now, bool sync_was_due, bool reset) noexcept {
  const bool reset_started = reset && begin_reset(a);
  if (a.s.phase == AxisPhase::kStartup) {
    step_startup(a, now);
    return;
  }
  account_tpdo(a, sync_was_due);
  supervise_drive(a, now);
  if (a.s.phase == AxisPhase::kResetting && !reset_started) step_fault_reset(a, now);
}

void Cia402Servo::step_enable(std::int64_t now) noexcept {
  if (!enable_requested_ || any_fault()) return;
  // An axis whose brake is still set waits for its release (bounded by its tries).
  for (const Axis& a : axes_)
    if (a.s.phase == AxisPhase::kStartup || a.s.phase == AxisPhase::kResetting ||
        (a.s.brake_closed && !a.s.brake_failed))
      return;
  for (Axis& a : axes_) {
    AxisStatus& s = a.s;
    if (s.phase == AxisPhase::kReady) {
      s.phase = AxisPhase::kEnabling;
      a.enable_seen = DriveState::kUnknown;
      a.step_start_ns = now;
    }
    if (s.phase != AxisPhase::kEnabling) continue;
    const DriveState ds = s.have_tpdo ? s.drive_state : DriveState::kUnknown;
    if (ds != a.enable_seen) {
      // Progress: each state of the walk gets its own timeout.
      a.enable_seen = ds;
      a.step_start_ns = now;
    }
    if (ds == DriveState::kOperationEnabled) {
      s.phase = AxisPhase::kEnabled;
      s.not_following_cycles = 0;
    } else if (now - a.step_start_ns > config_.enable_step_timeout_ns) {
      latch(a, AxisFault::kEnableTimeout, emcy::kMasterEnableTimeout, false);
      return;
    }
  }
}

void Cia402Servo::compute_outputs(const JointVec& torque_nm) noexcept {
  const bool fault = any_fault();
  bool all_enabled = !fault;
  for (const Axis& a : axes_) all_enabled = all_enabled && a.s.phase == AxisPhase::kEnabled;
  const double max_pm = config_.max_torque_permille;
  for (std::size_t i = 0; i < kAxes; ++i) {
    Axis& a = axes_[i];
    AxisStatus& s = a.s;
    std::uint16_t c = cw::kDisableVoltage;
    if (s.phase == AxisPhase::kStartup) {
      c = cw::kDisableVoltage;
    } else if (s.fault != AxisFault::kNone) {
      if (s.phase == AxisPhase::kResetting)
        c = a.reset_step == ResetStep::kLow ? cw::kDisableVoltage : cw::kFaultReset;
      else
        // A drive in fault waits with bit 7 low for a reset edge (it stopped by its own
        // fault reaction, 0x605E); any other drive of a faulted axis is brought to a stop
        // by its own quick-stop ramp, until disable() once the stop has closed the brakes.
        c = (s.have_tpdo && (s.statusword & sw::kFault) != 0) || !fault_quick_stop_
                ? cw::kDisableVoltage
                : cw::kQuickStop;
    } else if (fault) {
      c = fault_quick_stop_ ? cw::kQuickStop : cw::kDisableVoltage;
    } else if (quick_stop_requested_ && s.phase == AxisPhase::kEnabled) {
      c = cw::kQuickStop;
    } else {
      switch (s.phase) {
        case AxisPhase::kEnabling:
          switch (a.enable_seen) {
            case DriveState::kSwitchOnDisabled:
              c = cw::kShutdown;
              break;
            case DriveState::kReadyToSwitchOn:
              c = cw::kSwitchOn;
              break;
            case DriveState::kSwitchedOn:
            case DriveState::kOperationEnabled:
              c = cw::kEnableOperation;
              break;
            default:
              c = cw::kDisableVoltage;
              break;
          }
          break;
        case AxisPhase::kEnabled:
          c = cw::kEnableOperation;
          break;
        default:
          c = cw::kDisableVoltage;
          break;
      }
    }
    s.controlword = c;
    double pm = 0.0;
    if (all_enabled && !quick_stop_requested_)
      pm = std::clamp(config_.scale[i].permille(torque_nm[static_cast<Eigen::Index>(i)]), -max_pm,
                      max_pm);
    s.target_permille = static_cast<std::int16_t>(std::lround(pm));
  }
}

void Cia402Servo::cycle_start() noexcept {
  // The SYNC first, before anything whose duration varies (the poll, the encoder read,
  // the compute): its timing is the wake-up's alone.
  for (std::size_t b = 0; b < bus_count_; ++b)
    if (buses_[b].bus->sync_placement() == SyncPlacement::kCycleStart) buses_[b].bus->send_sync();
}

// Every bus drained before any axis steps; a bus-off that began and ended between two
// cycles still stopped its drives' PDOs, so it latches too. A SYNC is due on a bus once
// per cycle: a second call in the same cycle (sample(), then command()) finds none.
void Cia402Servo::poll_buses() noexcept {
  for (std::size_t b = 0; b < bus_count_; ++b) {
    BusSlot& slot = buses_[b];
    slot.bus->poll();
    const BusHealth& h = slot.bus->health();
    slot.off_now = h.off();
    if (slot.off_now || h.bus_off_events != slot.bus_off_seen) {
      slot.bus_off_seen = h.bus_off_events;
      for (Axis& a : axes_)
        if (a.bus == b) latch(a, AxisFault::kBusOff, emcy::kBusOffRecovered, true);
    }
    slot.sync_due = slot.bus->syncs_due() != slot.sync_checked;
    slot.sync_checked = slot.bus->syncs_due();
  }
}

bool Cia402Servo::any_bus_off() const noexcept {
  for (std::size_t b = 0; b < bus_count_; ++b)
    if (buses_[b].off_now) return true;
  return false;
}

void Cia402Servo::sample() noexcept {
  poll_buses();
  for (Axis& a : axes_)
    if (a.s.phase != AxisPhase::kStartup) account_tpdo(a, buses_[a.bus].sync_due);
}

IoStatus Cia402Servo::command(const JointVec& torque_nm) noexcept {
  poll_buses();
  const std::int64_t now = bus().clock().now_ns();
  const bool reset = reset_requested_;
  reset_requested_ = false;
  brake_sent_this_cycle_ = false;
  for (Axis& a : axes_) {
    step_axis(a, now, buses_[a.bus].sync_due, reset);
    step_brake(a, now);
  }
  step_enable(now);
  compute_outputs(torque_nm);

  // Bus by bus, its axes' RPDOs and then (after_rpdo) its SYNC.
  for (std::size_t b = 0; b < bus_count_; ++b) {
    CanopenBus& bus = *buses_[b].bus;
    for (const Axis& a : axes_) {
      if (a.bus != b || a.s.phase == AxisPhase::kStartup) continue;  // PDOs not configured
      can::CanFrame f = a.rpdo.frame(cob::kRpdo1 + a.node);
      a.rpdo.put(f, a.rpdo_cw, a.s.controlword);
      // Sign-extended, then cut to the entry's width (16 or 32 bit).
      a.rpdo.put(f, a.rpdo_torque,
                 static_cast<std::uint32_t>(static_cast<std::int32_t>(a.s.target_permille)));
      if (a.rpdo_mode != kAbsent) a.rpdo.put(f, a.rpdo_mode, static_cast<std::uint8_t>(a.s.mode));
      bus.send(f);
    }
    if (bus.sync_placement() == SyncPlacement::kAfterRpdo) bus.send_sync();
  }

  if (any_bus_off()) return IoStatus::kDown;
  if (any_fault()) return IoStatus::kFault;
  for (const Axis& a : axes_)
    if (!a.s.fresh) return IoStatus::kStale;
  return IoStatus::kOk;
}

void Cia402Servo::enable() noexcept {
  if (any_fault()) return;
  enable_requested_ = true;
  quick_stop_requested_ = false;
  brakes_wanted_ = false;  // an enabled arm moves: step_enable waits for the release
}

void Cia402Servo::disable() noexcept {
  enable_requested_ = false;
  quick_stop_requested_ = false;
  fault_quick_stop_ = false;
  for (Axis& a : axes_)
    if (a.s.phase == AxisPhase::kEnabling || a.s.phase == AxisPhase::kEnabled)
      a.s.phase = AxisPhase::kReady;
}

void Cia402Servo::reset_fault() noexcept { reset_requested_ = true; }

void Cia402Servo::set_brakes(bool closed) noexcept {
  if (brake_engage_ns() >= 0) brakes_wanted_ = closed;
}

std::int64_t Cia402Servo::brake_engage_ns() const noexcept {
  double ms = -1.0;
  for (const double m : config_.brake_engage_ms) ms = std::max(ms, m);
  return ms < 0 ? -1 : rt::ms_to_ns(ms);
}

void Cia402Servo::quick_stop() noexcept {
  for (const Axis& a : axes_)
    if (a.s.phase == AxisPhase::kEnabled) quick_stop_requested_ = true;
  enable_requested_ = false;
}

// The brake command of one axis: a run-time SDO write of 0x60FE:1 whenever what the
// drive confirmed differs from what is wanted, one transfer at a time, each bounded by
// the SDO timeout; brake_write_tries refusals or timeouts leave the axis's brake
// uncontrolled (logged once), so a stop waits its brake timeout rather than forever.
void Cia402Servo::step_brake(Axis& a, std::int64_t now) noexcept {
  AxisStatus& s = a.s;
  if (s.phase == AxisPhase::kStartup) return;  // the SDO channel is the start-up's
  if (a.brake_out) {
    if (const auto abort = a.brake_sdo.poll(now)) bus_of(a).send(*abort);
    const SdoStatus st = a.brake_sdo.status();
    if (st == SdoStatus::kBusy) return;
    a.brake_out = false;
    a.brake_sdo.reset();
    if (st == SdoStatus::kDone) {
      s.brake_closed = (a.brake_sdo.value() & od402::kOutputSetBrake) != 0;
      a.brake_tries = 0;
    } else if (++a.brake_tries >= config_.brake_write_tries) {
      s.brake_failed = true;
      LogLine line = axis_line(a);
      line.add("the brake command 0x60FE:1 was not taken (")
          .add(to_string(st))
          .add(", abort code ")
          .hex(a.brake_sdo.abort_code(), 8)
          .add(") ")
          .dec(a.brake_tries)
          .add(" times: rtms does not control this axis's brake");
      log_axis(a, true, line);
    }
    return;
  }
  if (s.brake_failed || s.brake_closed == brakes_wanted_) return;
  // One new brake command a cycle: six at once would put twelve SDO frames (the requests
  // and the answers) beside the cycle's PDOs and overrun a bus that the budget filled to
  // its limit; one at a time adds two, and the last axis's brake is sent 5 cycles later.
  if (brake_sent_this_cycle_) return;
  const std::uint32_t v = brakes_wanted_ ? od402::kOutputSetBrake : 0;
  if (bus_of(a).send(a.brake_sdo.start_download(od402::kDigitalOutputs, 1, v, 4, now)) ==
      can::SendResult::kOk) {
    a.brake_out = true;
    brake_sent_this_cycle_ = true;
  } else {
    a.brake_sdo.reset();  // refused (queue full, bus off): again next cycle
  }
}

// Stopped by its quick stop: quick stop active at standstill (bit 10), or the state its
// option ends in (switch on disabled), or in fault (its own fault reaction stopped it);
// a lost axis stops by its own watch of the master and is not waited for.
bool Cia402Servo::axis_quick_stopped(const Axis& a) const noexcept {
  const AxisStatus& s = a.s;
  if (s.lost || !s.have_tpdo) return true;
  switch (s.drive_state) {
    case DriveState::kQuickStopActive:
      return (s.statusword & sw::kTargetReached) != 0;
    case DriveState::kOperationEnabled:
    case DriveState::kFaultReactionActive:
    case DriveState::kUnknown:
      return false;
    default:
      return true;
  }
}

ServoStatus Cia402Servo::status() const noexcept {
  ServoStatus st;
  bool all_enabled = true;
  for (std::size_t i = 0; i < kAxes; ++i) {
    if (axes_[i].s.fault != AxisFault::kNone) st.fault_axes |= 1U << i;
    all_enabled = all_enabled && axes_[i].s.phase == AxisPhase::kEnabled;
  }
  st.fault = st.fault_axes != 0;
  st.fault_code = st.fault ? first_fault_code_ : 0;
  st.enabled = !st.fault && all_enabled && !quick_stop_requested_;
  st.enabling = !st.fault && enable_requested_ && !st.enabled;
  bool closed = brakes_wanted_, stopped = quick_stop_requested_ || fault_quick_stop_;
  for (const Axis& a : axes_) {
    closed = closed && a.s.brake_closed;
    stopped = stopped && axis_quick_stopped(a);
  }
  st.brakes_closed = closed;
  st.quick_stopped = stopped;
  return st;
}

IoStatus Cia402Servo::positions(JointReading& out) const noexcept {
  out.qdot_valid = false;
  out.qdot_rad_s = JointVec::Zero();
  std::int64_t t = 0;
  IoStatus worst = IoStatus::kOk;
  for (std::size_t i = 0; i < kAxes; ++i) {
    const AxisStatus& s = axes_[i].s;
    IoStatus h = IoStatus::kOk;
    if (buses_[axes_[i].bus].off_now || s.phase == AxisPhase::kStartup || s.lost || !s.have_tpdo)
      h = IoStatus::kDown;
    else if (s.missed_cycles >= config_.tpdo_fault_cycles)
      h = IoStatus::kFault;
    else if (!s.fresh)
      h = IoStatus::kStale;
    if (static_cast<int>(h) > static_cast<int>(worst)) worst = h;
    out.q_rad[static_cast<Eigen::Index>(i)] = s.q_rad;
    t = std::max(t, s.sample_ns);
  }
  out.t_ns = static_cast<std::uint64_t>(t < 0 ? 0 : t);
  return worst;
}

void Cia402Servo::serve_positions(std::shared_ptr<Cia402PositionLink> link) noexcept {
  positions_link_ = std::move(link);
  if (positions_link_) positions_link_->servo = this;
}

IoStatus Cia402PositionEncoder::read(JointReading& out) noexcept {
  Cia402Servo* servo = link_ ? link_->servo : nullptr;
  if (servo == nullptr) {
    out.q_rad = JointVec::Zero();
    out.qdot_valid = false;
    out.qdot_rad_s = JointVec::Zero();
    out.t_ns = 0;
    return IoStatus::kDown;
  }
  servo->sample();
  return servo->positions(out);
}

bool Cia402Servo::started() const noexcept {
  for (const Axis& a : axes_)
    if (a.s.phase == AxisPhase::kStartup) return false;
  return true;
}

}  // namespace rtms::drivers::canopen
