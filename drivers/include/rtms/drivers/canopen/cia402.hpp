#pragma once
// CiA 402 servo driver: six drives, one CANopen node each, in cyclic synchronous torque
// mode (mode 10), or profile torque (mode 4) on a drive without it.
//
// Start-up, per drive, stepped from the cycle calls (startup.hpp, device_setup.hpp):
// NMT reset communication, boot-up, then SDO:
// 1. identity: 0x1000 must say CiA 402; 0x1018 against the config's expected values;
//    0x1008/0x1009/0x100A read (segmented) and logged — checked before anything is
//    written, so that a wrong device (another node id, another vendor) never gets the
//    config's vendor writes, whose meaning is that vendor's alone;
// 2. the config's extra SDO writes (sdo_writes, each read back), before anything rtms
//    reads to scale with: a config can set 0x6076 on a drive that ships it 0 (Elmo) and
//    other vendor settings the rest of the start-up depends on; rtms's own writes
//    follow and win where a config writes the same object;
// 3. 0x6076 read: it must agree with rated_torque_nm within the tolerance, or, when the
//    config leaves it out, it is used;
// 4. RPDO1 = {controlword 0x6040, target torque 0x6071}, TPDO1 = {statusword 0x6041,
//    position actual 0x6064, torque actual 0x6077} on every SYNC, COB-IDs by
//    read-modify-write (bit 30 as the drive reports it); a drive that refuses the remap
//    runs on its own mapping when it carries what is needed (a fixed RPDO may also carry
//    0x6060, which gets the mode), otherwise the start-up fails naming the object; a drive
//    that takes the remap but refuses an entry fails naming that entry and its abort;
//    the RPDO deadline (0x1400:05, read back; optional: a drive without it starts with
//    a warning naming what guards it then); every other PDO (RPDO2–4, TPDO2–4) switched
//    off (bit 31, read back);
// 5. what the drive does by itself when the master dies: 0x6007 (abort connection
//    option, quick stop), 0x1029:1 (error behaviour), 0x605B/0x605C (shutdown and
//    disable operation options), each read back, each optional (a drive without it logs
//    a line and keeps its own);
// 6. max torque 0x6072, target torque 0, the mode 0x6060 and its confirmation in 0x6061,
//    cycle 0x1006 and 0x60C2 (a drive without 0x60C2 skips it), fault reactions
//    0x605A, 0x605E, 0x6087, 0x6080, the quick-stop deceleration 0x6085 and the brake
//    output's mask 0x60FE:2 (optional), heartbeat producer 0x1017 and consumer of the
//    master's heartbeat 0x1016;
// — then NMT start. Each refusal is logged (DriverLog) with the node, the object, what
// was expected and what the drive has.
//
// What the start-up adapts to (AxisPlan, plan(); what was used: AxisStatus after it):
// - the mode: cyclic synchronous torque (10) where 0x6502 offers it (bit 9), else
//   profile torque (4, bit 3; the RPDO is synchronous either way, so the drive takes the
//   target torque at each SYNC), else a refusal naming 0x6502 and its value. With an EDS
//   whose 0x6502 has a value, that decides at construction; otherwise the start-up reads
//   0x6502 (optional) and decides there, and a drive without 0x6502 gets mode 10 tried
//   and mode 4 on its refusal. Statusword bit 12 (follows the command value) is checked
//   in mode 10 only: in profile torque it means nothing;
// - 0x6071/0x6077 of the size the drive has: from its EDS's DataType (INTEGER16 or
//   INTEGER32), else 16 bit with 32 bit as the fallback when the drive refuses the entry.
//   A 32-bit torque actual value does not fit TPDO1 beside the statusword and the
//   position (80 bits): the TPDO then carries those two and the torque actual value is
//   not read (AxisStatus shows 0);
// - 0x60C2: with an EDS, the value/index pair its LowLimit/HighLimit allow (the coarsest
//   index first), none → std::invalid_argument at construction naming the node and the
//   periods the drive takes (accepted_periods); without one, the coarsest exact pair,
//   and when the drive refuses it, index −3 (whole ms) if the period is a whole number
//   of ms, else a refusal naming the fix.
//
// Each command(): drain the bus, account for the TPDOs that answered the SYNC due
// (CanopenBus::syncs_due()), run the state machine, send RPDO1 to every drive. Where the
// SYNC goes, which the drives act on, is the bus's sync_placement (bus.hpp):
// - after_rpdo: command() sends it after the six RPDOs; the drives apply this cycle's
//   torques at it, and the TPDOs it releases are read the next cycle;
// - cycle_start: cycle_start() sends it, first thing in the cycle, before the encoder
//   read and the compute; the drives apply at it the RPDOs of the previous cycle. The
//   TPDOs it releases arrive during this cycle; one that comes before this command()'s
//   poll is taken (its values, sample_ns = this SYNC) but counted the next cycle.
// enable() walks every drive through 0x06 → 0x07 → 0x0F (shutdown, switch on, enable
// operation), each step with a timeout, once every brake rtms set is released.
// set_brakes() writes 0x60FE:1 bit 0 to each drive by a run-time SDO (one transfer per
// axis at a time, polled from command(), never waited for); quick_stop() sends
// controlword quick stop to every enabled drive, which stops by its 0x605A/0x6085 and,
// with the default 6, holds in quick stop active until disable() (drivers::ServoStop
// sequences these into a stop that holds the arm).
//
// Fault rules:
// - an EMCY classified an error (classify_emcy, canopen.hpp: the generic bit of its
//   error register set and its code not in emcy_warnings), or the fault bit in the
//   statusword: the axis latches a fault; every axis gets torque 0 and quick stop until
//   disable() (a drive in fault gets controlword 0, so the reset edge can follow: it has
//   stopped by its own fault reaction, 0x605E);
// - an EMCY classified a warning (a code in emcy_warnings, or the generic bit clear) is
//   counted (emcy_warnings, last_warning_code) and logged, never latched: the arm keeps
//   running. The log takes an EMCY when its code differs from the last one logged for
//   the axis (a drive repeating a warning every cycle gives one line), warnings at most
//   one line per kEmcyLogGapNs per axis (a drive alternating two warnings cannot fill
//   the 512-line ring); an error EMCY is logged at once;
// - in operation enabled, statusword bit 12 ("drive follows the command value" in
//   mode 10) clear in follow_fault_cycles fresh statuswords in a row: the axis latches
//   kNotFollowing (the drive reports operation enabled but ignores the target torque);
// - a latched fault is reset only by reset_fault() (the supervisor): a rising edge of
//   controlword bit 7 (one cycle 0x00, then 0x80 until the drive leaves fault or the
//   step times out); a drive that stays in fault keeps the axis latched;
// - a TPDO missing for one or two cycles: the last value is held (kStale); for
//   tpdo_fault_cycles (3) cycles in a row: the axis faults;
// - heartbeat loss, an unexpected boot-up or another NMT state mid-run: the axis is lost;
//   its reset re-runs the start-up;
// - bus-off (or the interface down): every axis on that bus is lost and faulted (and,
//   as any fault, the whole arm stopped); the drives stop on their own RPDO-deadline and
//   heartbeat monitoring; the cycle goes on without blocking and reports kDown.
//
// Several buses. The drives may sit on up to six interfaces (the config's per-axis
// `interface`: a 1 kHz cycle carries two drives per 1 Mbit/s bus, docs/can-canopen.md
// "Bus budget"). Each distinct bus gets its own SYNC from this driver, its axes' RPDOs
// followed by that SYNC (after_rpdo) or the SYNC first (cycle_start), its own TPDO
// accounting and its own bus-off handling; the cycle is still one: every bus is polled
// before any axis steps, and a fault on any axis stops all six.
//
// The drives' own positions (0x6064, in every TPDO) can be the joint feedback:
// Cia402PositionEncoder reads them through sample() and positions(), as strictly as the
// CiA 406 encoder judges its own (cia406.hpp).
//
// Counts ↔ rad and N·m ↔ per-mille of rated torque come from AxisScale.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/device_setup.hpp"
#include "rtms/drivers/canopen/eds.hpp"
#include "rtms/drivers/canopen/pdo.hpp"
#include "rtms/drivers/canopen/startup.hpp"
#include "rtms/drivers/interfaces.hpp"

namespace rtms::drivers::canopen {

inline constexpr std::size_t kAxes = 6;

// --- The CiA 402 device profile ----------------------------------------------------------

namespace od402 {
inline constexpr std::uint16_t kControlword = 0x6040;
inline constexpr std::uint16_t kStatusword = 0x6041;
inline constexpr std::uint16_t kModesOfOperation = 0x6060;
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;
inline constexpr std::uint16_t kPositionActual = 0x6064;
inline constexpr std::uint16_t kTargetTorque = 0x6071;
inline constexpr std::uint16_t kMaxTorque = 0x6072;
inline constexpr std::uint16_t kRatedTorque = 0x6076;  ///< mN·m
inline constexpr std::uint16_t kTorqueActual = 0x6077;
/// Abort connection option code (i16): what the drive does on a communication error (the
/// heartbeat consumer's timeout, the RPDO deadline, bus-off): 0 nothing (the last torque
/// stays on), 1 fault, 2 disable voltage, 3 quick stop (by 0x605A).
inline constexpr std::uint16_t kAbortConnectionOption = 0x6007;
inline constexpr std::int16_t kAbortQuickStop = 3;
inline constexpr std::uint16_t kQuickStopOption = 0x605A;         ///< i16
inline constexpr std::uint16_t kShutdownOption = 0x605B;          ///< i16: 0 disable, 1 ramp first
inline constexpr std::uint16_t kDisableOperationOption = 0x605C;  ///< i16: 0 disable, 1 ramp
inline constexpr std::uint16_t kFaultReactionOption = 0x605E;     ///< i16
inline constexpr std::uint16_t kMaxMotorSpeed = 0x6080;           ///< u32, rpm
inline constexpr std::uint16_t kTorqueSlope = 0x6087;             ///< u32, per mille of rated / s
inline constexpr std::uint16_t kQuickStopDeceleration = 0x6085;   ///< u32, counts/s²
/// Digital outputs: sub 1 the outputs (bit 0 "set brake"), sub 2 their bit mask.
inline constexpr std::uint16_t kDigitalOutputs = 0x60FE;
inline constexpr std::uint32_t kOutputSetBrake = 0x0000'0001;
/// Interpolation time period: sub 1 the value (u8), sub 2 the index (i8): value · 10^index s.
inline constexpr std::uint16_t kInterpolationTimePeriod = 0x60C2;
inline constexpr std::int8_t kModeCyclicSyncTorque = 10;
inline constexpr std::int8_t kModeProfileTorque = 4;
/// Supported drive modes (u32): bit 3 profile torque, bit 9 cyclic synchronous torque.
inline constexpr std::uint16_t kSupportedDriveModes = 0x6502;
inline constexpr std::uint32_t kSupportsProfileTorque = 1U << 3;
inline constexpr std::uint32_t kSupportsCyclicSyncTorque = 1U << 9;
}  // namespace od402

namespace cw {
inline constexpr std::uint16_t kDisableVoltage = 0x0000;
inline constexpr std::uint16_t kQuickStop = 0x0002;
inline constexpr std::uint16_t kShutdown = 0x0006;
inline constexpr std::uint16_t kSwitchOn = 0x0007;
inline constexpr std::uint16_t kEnableOperation = 0x000F;
inline constexpr std::uint16_t kFaultReset = 0x0080;  ///< acts on its rising edge
}  // namespace cw

namespace sw {
inline constexpr std::uint16_t kReadyToSwitchOn = 0x0001;
inline constexpr std::uint16_t kSwitchedOn = 0x0002;
inline constexpr std::uint16_t kOperationEnabled = 0x0004;
inline constexpr std::uint16_t kFault = 0x0008;
inline constexpr std::uint16_t kVoltageEnabled = 0x0010;
inline constexpr std::uint16_t kQuickStop = 0x0020;  ///< 0 = quick stop active
inline constexpr std::uint16_t kSwitchOnDisabled = 0x0040;
inline constexpr std::uint16_t kWarning = 0x0080;
inline constexpr std::uint16_t kRemote = 0x0200;
inline constexpr std::uint16_t kTargetReached = 0x0400;
inline constexpr std::uint16_t kInternalLimit = 0x0800;
/// Bit 12 in the cyclic synchronous modes: the drive follows the command value (CST:
/// the target torque); clear, the target torque is ignored.
inline constexpr std::uint16_t kFollowsCommand = 0x1000;
}  // namespace sw

enum class DriveState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,
};
/// The drive state a statusword shows (CiA 402 Table 30). rt-safe.
[[nodiscard]] DriveState decode_statusword(std::uint16_t statusword) noexcept;
std::string_view to_string(DriveState s) noexcept;

/// The layouts rtms maps (one classic frame each).
const PdoLayout& cia402_rpdo_layout();  ///< controlword u16, target torque i16
const PdoLayout& cia402_tpdo_layout();  ///< statusword u16, position i32, torque i16
/// With 32-bit torque objects (Kollmorgen AKD2G): target torque i32; statusword and
/// position only (a 32-bit torque actual value does not fit beside them).
const PdoLayout& cia402_rpdo_layout_32();
const PdoLayout& cia402_tpdo_layout_32();

// --- Units ---------------------------------------------------------------------------------

/// One axis's conversions. Joint angle = direction · (counts − offset) · 2π /
/// (counts_per_rev · gear_ratio); motor torque in per-mille of the rated torque =
/// direction · joint torque / (gear_ratio · rated_torque_nm) · 1000 (gear losses ignored).
struct AxisScale {
  double counts_per_rev = 131072.0;  ///< motor encoder counts per motor revolution
  double gear_ratio = 1.0;           ///< motor revolutions per joint revolution
  double rated_torque_nm = 1.0;      ///< motor rated torque (the drive's 0x6076)
  double direction = 1.0;            ///< +1 or −1: joint sign relative to the drive's
  std::int64_t offset_counts = 0;    ///< counts at joint angle 0

  [[nodiscard]] double q_rad(std::int64_t counts) const noexcept;
  [[nodiscard]] std::int64_t counts(double q_rad) const noexcept;
  /// Unclamped per-mille for a joint torque (non-finite: 0).
  [[nodiscard]] double permille(double joint_torque_nm) const noexcept;
  [[nodiscard]] double joint_torque_nm(double permille) const noexcept;
};

// --- The driver ----------------------------------------------------------------------------

/// 0x60C2 for a cycle: value · 10^index s, the value within 1…255, the coarsest index
/// that represents the period exactly; nothing when none does (e.g. 1234 µs).
struct InterpolationPeriod {
  std::uint8_t value = 1;
  std::int8_t index = -3;
};
[[nodiscard]] std::optional<InterpolationPeriod> interpolation_period(
    std::uint32_t period_us) noexcept;
/// The pairs a drive takes in 0x60C2, as its EDS's limits say: value value_min…value_max
/// × 10^index s, for each index its sub 2 allows within −6…0.
struct InterpolationRange {
  std::int8_t index = -3;
  std::uint8_t value_min = 1;
  std::uint8_t value_max = 255;
};
/// 0x60C2's ranges from `eds` (sub 1 UNSIGNED8 1…255 and sub 2 −6…0 where it gives no
/// limits); nothing when the EDS has no 0x60C2 (the drive takes its cycle from 0x1006).
/// Set-up.
[[nodiscard]] std::optional<std::vector<InterpolationRange>> accepted_interpolation_ranges(
    const EdsDevice& eds);
/// The periods a drive takes, for messages and --check-config: "1…255 ms (index −3)",
/// "2.5 ms = 25 × 10^-4 s …"; "any (no 0x60C2 in its EDS: the cycle is 0x1006's)". Set-up.
[[nodiscard]] std::string accepted_periods(const EdsDevice& eds);
/// The coarsest exact pair for `period_us` within the EDS's limits; nothing when none
/// (or, without 0x60C2 in the EDS, nothing to write: see accepted_interpolation_ranges).
[[nodiscard]] std::optional<InterpolationPeriod> interpolation_period(std::uint32_t period_us,
                                                                      const EdsDevice& eds);

/// What the start-up of one drive is planned to do where drives differ (cia402.hpp's
/// "What the start-up adapts to"): from its EDS when the config gives one, else decided by
/// the drive's answers at start-up. AxisStatus says what was used once it ran.
struct AxisPlan {
  bool from_eds = false;
  /// The mode planned: 10 or 4 (mode_at_start_up: 10 first, 4 when 0x6502 or the
  /// drive's refusal says so).
  std::int8_t mode = od402::kModeCyclicSyncTorque;
  bool mode_at_start_up = true;
  std::uint8_t target_torque_bits = 16;  ///< 0x6071's mapping, 16 or 32
  std::uint8_t torque_actual_bits = 16;  ///< 0x6077's; 0: not mapped (see the header)
  /// 16 bit first, 32 on the drive's refusal of the entry (no EDS).
  bool torque_size_at_start_up = true;
  /// 0x60C2's pair; nothing: 0x60C2 left out (not in the EDS).
  std::optional<InterpolationPeriod> period;
  /// Index −3 tried when the drive refuses `period` (no EDS, a whole number of ms).
  std::optional<InterpolationPeriod> period_fallback;
};
/// "mode 10 (cyclic synchronous torque), target torque 16 bit, torque actual 16 bit,
/// 0x60C2 = 1 × 10^-3 s (from the EDS)". Set-up.
[[nodiscard]] std::string describe(const AxisPlan& plan);

/// A vendor object the start-up writes and then reads back (the config's sdo_writes).
struct ExtraSdoWrite {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t size = 4;  ///< 1, 2 or 4 bytes
  std::uint32_t value = 0;
  std::uint32_t axes = 0x3F;  ///< bit i: axis i+1 gets it
};

struct Cia402Config {
  std::array<std::uint8_t, kAxes> node_ids{1, 2, 3, 4, 5, 6};
  std::array<AxisScale, kAxes> scale{};
  /// The drives' identity (0x1018) the config expects; absent values are not checked.
  ExpectedIdentity identity{};
  /// Each drive's Electronic Data Sheet (the config's `eds`), or null: the start-up's plan
  /// then takes what the device has from its dictionary (modes, object sizes, 0x60C2's
  /// range), and the config check holds the plan against it.
  std::array<std::shared_ptr<const EdsDevice>, kAxes> eds{};
  /// Axis i takes its rated torque from the drive's 0x6076 (the config left it out);
  /// otherwise 0x6076 is read and must agree with scale[i].rated_torque_nm within
  /// rated_torque_tolerance (relative).
  std::array<bool, kAxes> rated_torque_from_drive{};
  double rated_torque_tolerance = 0.02;
  /// The unit of the drives' 0x6076: CiA 402's mN·m (1000 a N·m), or the µN·m of maxon's
  /// EPOS4 (1e6; the config's rated_torque_unit: uNm).
  double rated_torque_units_per_nm = 1000.0;
  /// Fault reactions written at start-up (CiA 402): 0x605A, 0x605E, 0x6087, 0x6080 (0:
  /// not written: the drive's own). The defaults stop a gravity-loaded arm under control
  /// rather than let it fall onto its brakes: docs/can-canopen.md, "Fault reactions".
  /// 6: slow down on the quick-stop ramp and stay in quick stop active. A drive that
  /// stays powered at standstill holds the arm while rtms closes the brakes and waits
  /// their engage time; 1–4 would disable at the ramp's end and drop the axis for the
  /// brake's engage time (docs/can-canopen.md, "Fault reactions").
  std::int16_t quick_stop_option = 6;
  std::int16_t fault_reaction_option = 2;  ///< slow down on the quick-stop ramp
  std::uint32_t torque_slope_permille_s = 10000;
  /// What the drive does by itself on a communication error — a dead master: its
  /// heartbeat gone (0x1016) or its RPDOs (0x1400:05). 0x6007 = 3: quick stop by 0x605A,
  /// the arm brought to standstill rather than left with its last torque (0) or dropped.
  std::int16_t abort_connection_option = od402::kAbortQuickStop;
  /// 0x1029:1: the NMT state the error sends the drive to. 0 (pre-operational): the drive
  /// stops acting on PDOs, so a master that comes back half-alive cannot drive it until
  /// the start-up has run again (1 = stay operational, 2 = stopped: no SDO either).
  std::uint8_t comm_error_behaviour = 0;
  /// 0x605B / 0x605C: a shutdown (controlword 0x06) and a disable operation (0x07) from
  /// operation enabled: 1 slows down on the ramp first, then disables (0 disables at once:
  /// the arm falls onto its brakes).
  std::int16_t shutdown_option = 1;
  std::int16_t disable_operation_option = 1;
  /// Every PDO of 1…4 but RPDO1/TPDO1 switched off at start-up. false only for a bus
  /// where another device consumes a drive's second PDO (the budget does not count it).
  bool unused_pdos_off = true;
  std::array<std::uint32_t, kAxes> max_motor_speed_rpm{6000, 6000, 6000, 6000, 6000, 6000};
  /// The quick-stop deceleration of each joint (rad/s², joint side; 0: 0x6085 not
  /// written, the drive's own), written to 0x6085 in counts/s² of the motor (the axis's
  /// counts_per_rev and gear_ratio).
  std::array<double, kAxes> quick_stop_decel_rad_s2{10, 10, 10, 10, 10, 10};
  /// Each axis's brake engage time as the config believes it (ms): a stop holds the
  /// torque this long after the brakes are confirmed closed (0: no wait). Negative for
  /// every axis: rtms does not command the brakes (no 0x60FE), a stop disables at once.
  std::array<double, kAxes> brake_engage_ms{50, 50, 50, 50, 50, 50};
  /// Tries of each brake command (0x60FE:1 SDO write, sdo_timeout_ns each) before the
  /// axis's brake counts as not controllable.
  std::uint32_t brake_write_tries = 3;
  /// quick_stop_decel_rad_s2 of `axis` in the drive's counts/s² (0x6085).
  [[nodiscard]] double quick_stop_decel_counts_s2(std::size_t axis) const noexcept;
  std::vector<ExtraSdoWrite> sdo_writes;
  /// Clamp of the commanded torque, and the drives' own limit (0x6072), per-mille.
  std::uint16_t max_torque_permille = 1000;
  std::int64_t sdo_timeout_ns = 100 * rt::kNsPerMs;
  /// Reset → boot-up (and start → operational); a node silent that long gets the reset
  /// again, boot_retries times, before its start-up fails. 10 s: drives powered up with
  /// the PC are still booting when rtms starts.
  std::int64_t boot_timeout_ns = 10 * rt::kNsPerS;
  std::uint32_t boot_retries = 2;
  /// Each reset step and the mode-10 confirmation.
  std::int64_t state_timeout_ns = 100 * rt::kNsPerMs;
  /// Each enable step (shutdown → switch on → enable operation): a drive may wait there
  /// for its brake to release or its DC bus to charge.
  std::int64_t enable_step_timeout_ns = 2 * rt::kNsPerS;
  std::uint16_t heartbeat_period_ms = 100;                 ///< the drives' heartbeat (0x1017)
  std::int64_t heartbeat_timeout_ns = 350 * rt::kNsPerMs;  ///< our consumer's timeout
  /// The drives watch our heartbeat (0x1016; 0 off): a dead master is caught within this
  /// time of its last heartbeat. At least twice the bus's master_heartbeat_ms (one late
  /// or lost heartbeat is no death): 30 ms at the default 10 ms.
  std::uint16_t drive_master_timeout_ms = 30;
  std::uint16_t rpdo_deadline_ms = 10;  ///< the drives' RPDO deadline (0 off)
  std::uint32_t tpdo_fault_cycles = 3;  ///< missing TPDOs in a row that fault
  /// Fresh statuswords in a row in operation enabled with bit 12 (follows the command
  /// value) clear that fault the axis (0: not checked, for a drive without bit 12). 5 at
  /// 1 kHz: a drive may take a cycle or two after enable operation to start following
  /// (the sim's set_follow_delay_syncs); an axis that ignores its torque for 5 ms has not
  /// yet moved far under gravity. A drive that holds bit 12 clear while its brake opens
  /// needs the brake-release time in cycles here.
  std::uint32_t follow_fault_cycles = 5;
  /// EMCY codes that are warnings whatever their error register says (classify_emcy).
  /// Empty by default: which codes a drive means as warnings is the drive's own choice
  /// (Kollmorgen's AKD reports 0x3210 and 0x4210 as faults and has separate warning
  /// codes, 0x3283 and 0x4390…), so they come from its manual into the rig's config.
  std::vector<std::uint16_t> emcy_warnings;
  std::uint32_t cycle_period_us = 1000;  ///< 0x1006, the loop period
  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
  /// The same, and against the bus: the drives' consumer time must be at least twice the
  /// master's heartbeat period (master_heartbeat_ns, 0: none).
  void validate(std::int64_t master_heartbeat_ns) const;
  /// How long after the master dies a drive begins its own stop, at the worst (ms): the
  /// RPDO deadline where the drive has it, else the heartbeat consumer's time; 0: neither.
  [[nodiscard]] std::uint32_t dead_master_bound_ms(bool drive_has_deadline) const noexcept;
};

enum class AxisPhase : std::uint8_t { kStartup, kReady, kEnabling, kEnabled, kResetting };
enum class AxisFault : std::uint8_t {
  kNone,
  kEmcy,           ///< the drive sent an EMCY (code in fault_code)
  kDriveFault,     ///< the statusword shows fault without an EMCY first
  kLeftOperation,  ///< the drive left operation enabled by itself
  kTpdoMissing,    ///< no TPDO for tpdo_fault_cycles cycles
  kHeartbeatLost,
  kUnexpectedBootUp,
  kNmtStateChanged,  ///< the heartbeat reports stopped or pre-operational
  kBusOff,
  kStartupFailed,  ///< see startup_error
  kEnableTimeout,
  kNotFollowing,  ///< operation enabled, statusword bit 12 clear (code kMasterNotFollowing)
};
std::string_view to_string(AxisPhase p) noexcept;
std::string_view to_string(AxisFault f) noexcept;

/// One axis as the driver sees it: loggable, compared field by field in the golden test.
struct AxisStatus {
  AxisPhase phase = AxisPhase::kStartup;
  DriveState drive_state = DriveState::kUnknown;
  std::uint16_t statusword = 0;
  std::int32_t position_counts = 0;
  std::int16_t torque_actual_permille = 0;
  double q_rad = 0.0;
  double torque_actual_nm = 0.0;
  std::uint16_t controlword = 0;     ///< sent this cycle
  std::int16_t target_permille = 0;  ///< sent this cycle
  bool have_tpdo = false;            ///< a TPDO arrived since the start-up
  bool fresh = false;                ///< a TPDO answered the last SYNC
  std::uint32_t missed_cycles = 0;   ///< TPDOs missing in a row
  std::int64_t sample_ns = 0;        ///< the SYNC the held values answer
  AxisFault fault = AxisFault::kNone;
  std::uint32_t fault_code = 0;
  bool lost = false;          ///< communication lost: a reset re-runs the start-up
  bool reset_failed = false;  ///< the last reset left the fault in place
  std::uint16_t last_emcy_code = 0;
  std::uint8_t last_error_register = 0;
  StartupError startup_error = StartupError::kNone;
  std::uint32_t startup_abort_code = 0;
  std::uint16_t startup_failed_index = 0;
  std::uint8_t startup_failed_sub = 0;
  /// The mappings the drive took (kFixed: its own, refusing rtms's).
  PdoMapping rpdo_mapping = PdoMapping::kWanted;
  PdoMapping tpdo_mapping = PdoMapping::kWanted;
  std::uint32_t rated_torque_mnm = 0;  ///< 0x6076 as read (0: not readable)
  /// What the start-up used (AxisPlan: what it planned): the mode (0 before the first
  /// start-up), the torque objects' widths in the PDOs (0: not mapped), and 0x60C2's pair
  /// (period_written false: the drive has no 0x60C2).
  std::int8_t mode = 0;
  std::uint8_t target_torque_bits = 0;
  std::uint8_t torque_actual_bits = 0;
  InterpolationPeriod period{};
  bool period_written = false;
  std::uint64_t tpdos = 0;
  std::uint64_t late_tpdos = 0;  ///< TPDOs superseded by a newer one in the same cycle
  std::uint64_t bad_tpdos = 0;   ///< TPDOs of the wrong length (treated as missing)
  std::uint64_t emcys = 0;
  std::uint64_t emcy_warnings = 0;      ///< EMCYs classified warnings (none latched)
  std::uint16_t last_warning_code = 0;  ///< the last of them
  std::uint8_t last_warning_register = 0;
  std::uint32_t not_following_cycles = 0;  ///< bit 12 clear in operation enabled, in a row
  std::uint64_t faults = 0;                ///< times the axis latched a fault
  bool brake_closed = false;               ///< the drive confirmed 0x60FE:1 with "set brake"
  bool brake_failed = false;  ///< brake_write_tries writes of 0x60FE:1 refused or unanswered
};

class Cia402Servo;

/// Where a Cia402PositionEncoder finds the servo whose drives it reads: the encoder opens
/// first and makes it (DriverContext, kPositionsContextKey), the servo registers itself
/// (serve_positions()) and leaves it empty again when it goes.
struct Cia402PositionLink {
  Cia402Servo* servo = nullptr;
};
inline constexpr const char* kPositionsContextKey = "cia402-positions";

class Cia402Servo final : public Servo {
 public:
  /// Each axis's bus, the same one for axes that share an interface.
  using AxisBuses = std::array<std::shared_ptr<CanopenBus>, kAxes>;

  /// A warning EMCY of a new code is logged at most this often per axis.
  static constexpr std::int64_t kEmcyLogGapNs = 100 * rt::kNsPerMs;

  /// Attaches the six nodes to `bus` and takes over its SYNC. Throws
  /// std::invalid_argument for a bad config or a node id already in use. Set-up.
  Cia402Servo(std::shared_ptr<CanopenBus> bus, const Cia402Config& config);
  /// Axis i on buses[i]: each node attached to its own bus, the SYNC of every distinct bus
  /// taken over. Throws std::invalid_argument as above, for a missing bus, or when a bus's
  /// master heartbeat does not suit the drives' watch (Cia402Config::validate). Set-up.
  Cia402Servo(const AxisBuses& buses, const Cia402Config& config);
  ~Cia402Servo() override;
  Cia402Servo(const Cia402Servo&) = delete;
  Cia402Servo& operator=(const Cia402Servo&) = delete;

  void enable() noexcept override;
  void disable() noexcept override;
  void reset_fault() noexcept override;
  /// 0x60FE:1 bit 0 by a run-time SDO write to each axis (one transfer at a time per
  /// axis, never blocking); status().brakes_closed once every axis confirmed it.
  void set_brakes(bool closed) noexcept override;
  /// The longest axis's brake_engage_ms; −1 when the config gives none (rtms does not
  /// command the brakes).
  [[nodiscard]] std::int64_t brake_engage_ns() const noexcept override;
  /// Controlword quick stop to every enabled axis (0x605A says how the drive stops);
  /// status().quick_stopped at standstill. disable() ends it.
  void quick_stop() noexcept override;
  /// Sends the SYNC in cycle_start placement (nothing else: the poll is command()'s).
  void cycle_start() noexcept override;
  IoStatus command(const JointVec& torque_nm) noexcept override;
  [[nodiscard]] ServoStatus status() const noexcept override;
  [[nodiscard]] std::string_view name() const noexcept override { return "cia402"; }

  /// The input half of a cycle, ahead of command(): every bus polled (bus-off noted) and
  /// each started axis's TPDO accounted against the SYNC that was due, so that positions()
  /// is this cycle's. command() polls again and does not count a SYNC twice. rt-safe.
  void sample() noexcept;
  /// Joint positions from the drives' TPDOs (0x6064 by gear ratio, direction and offset;
  /// held while stale), each axis judged as the CiA 406 encoder judges a unit: kDown while
  /// its bus is off, it is starting or lost, or before its first TPDO; kFault once
  /// tpdo_fault_cycles TPDOs in a row are missing; kStale for one missing; the worst of
  /// the six. The drive's own faults are the servo's (status()), not the position's. rt-safe.
  IoStatus positions(JointReading& out) const noexcept;
  /// Registers this servo in `link` for a Cia402PositionEncoder (emptied by the
  /// destructor). Set-up.
  void serve_positions(std::shared_ptr<Cia402PositionLink> link) noexcept;
  [[nodiscard]] const AxisStatus& axis(std::size_t i) const noexcept { return axes_[i].s; }
  /// Every drive has finished its start-up.
  [[nodiscard]] bool started() const noexcept;
  [[nodiscard]] const Cia402Config& config() const noexcept { return config_; }
  /// The first axis's bus (every axis's, on one interface).
  [[nodiscard]] const CanopenBus& bus() const noexcept { return *buses_[0].bus; }
  [[nodiscard]] const CanopenBus& bus_of(std::size_t axis) const noexcept {
    return *buses_[axes_[axis].bus].bus;
  }
  /// The distinct buses, in the order of their first axis.
  [[nodiscard]] std::size_t bus_count() const noexcept { return bus_count_; }
  /// Where start-up lines go (identity, refusals); none by default. Set-up.
  void set_log(std::shared_ptr<DriverLog> log) noexcept { log_ = std::move(log); }
  /// The axis's start-up (its steps, what it read). For tests and diagnostics.
  [[nodiscard]] const NodeStartup& startup(std::size_t i) const noexcept {
    return axes_[i].startup;
  }
  /// What axis i's start-up adapts to, as planned (from its EDS, or left to the drive's
  /// answers). Set-up and after.
  [[nodiscard]] const AxisPlan& plan(std::size_t i) const noexcept { return axes_[i].plan; }

 private:
  enum class ResetStep : std::uint8_t { kLow, kHigh, kWait };
  static constexpr std::size_t kAbsent = PdoLayout::kMaxEntries;  // an object not mapped
  struct Axis final : NodeSink, StartupHooks {
    Cia402Servo* owner = nullptr;
    std::size_t index = 0;
    std::size_t bus = 0;  ///< into buses_
    std::uint8_t node = 0;
    NodeStartup startup;
    AxisPlan plan;
    PdoSteps rpdo_steps;
    PdoSteps tpdo_steps;
    // The mappings this drive is asked for (and the 32-bit fallbacks: no EDS).
    PdoLayout rpdo_want, rpdo_alt, tpdo_want, tpdo_alt;
    PdoSetup rpdo_setup, tpdo_setup;
    // The start-up's branch points: the mode's (kNoStep: not planned), 0x60C2's.
    std::size_t mode_check = PdoSteps::kNoStep;
    std::size_t mode_cst_write = PdoSteps::kNoStep;
    std::size_t period_first = PdoSteps::kNoStep;  // sub 1 of the preferred pair
    std::size_t period_alt = PdoSteps::kNoStep;    // sub 1 of the −3 pair
    std::string period_fix;        // the refusal's fix (built at set-up, read by the check)
    std::size_t guards_first = 0;  // the start-up steps of 0x6007, 0x1029, 0x605B/C
    std::size_t guards_last = 0;
    std::size_t max_torque_step = 0;         // 0x6072's write (optional)
    std::size_t quick_stop_option_step = 0;  // 0x605A's write (optional)
    PdoLayout rpdo;                          // what the drive takes and sends, after its start-up
    PdoLayout tpdo;
    std::size_t rpdo_cw = 0, rpdo_torque = 1, rpdo_mode = kAbsent;
    std::size_t tpdo_sw = 0, tpdo_pos = 1, tpdo_torque = 2;
    CheckResult check(NodeStartup& st, std::uint8_t tag) noexcept override;
    HeartbeatConsumer heartbeat;
    AxisStatus s;
    bool tpdo_new = false;
    bool tpdo_next = false;  ///< a TPDO answered this cycle's SYNC (cycle_start): counts next
    TpdoAccount tpdo_account;
    ResetStep reset_step = ResetStep::kLow;
    DriveState enable_seen = DriveState::kUnknown;
    std::int64_t step_start_ns = 0;
    std::uint32_t boot_retries_logged = 0;  ///< the start-up's boot_retries() last logged
    std::uint16_t emcy_logged = 0;  ///< the code of the last EMCY line (0: none since a reset)
    std::int64_t warning_logged_ns = 0;
    bool warning_logged = false;
    SdoClient brake_sdo;  ///< the run-time writes of 0x60FE:1
    bool brake_out = false;
    std::uint32_t brake_tries = 0;
    void on_frame(const can::TimedFrame& f) noexcept override;
  };

  /// One distinct bus and what the cycle keeps of it.
  struct BusSlot {
    std::shared_ptr<CanopenBus> bus;
    std::uint64_t sync_checked = 0;
    std::uint64_t bus_off_seen = 0;
    bool off_now = false;
    bool sync_due = false;  ///< a SYNC became due since the last poll_buses()
  };
  [[nodiscard]] CanopenBus& bus_of(const Axis& a) const noexcept { return *buses_[a.bus].bus; }
  void poll_buses() noexcept;
  [[nodiscard]] bool any_bus_off() const noexcept;
  void on_axis_frame(Axis& a, const can::TimedFrame& f) noexcept;
  void on_emcy(Axis& a, const Emcy& e, std::int64_t t_ns) noexcept;
  CheckResult check_axis(Axis& a, std::uint8_t tag) noexcept;
  CheckResult check_scaling(Axis& a) noexcept;
  CheckResult check_mode(const Axis& a) const noexcept;
  // The constructor's plan of one axis, in its parts.
  void plan_axis(Axis& a);
  void add_mode_steps(Axis& a);
  void add_period_steps(Axis& a);
  void build_startup(Axis& a);
  void note_plan(Axis& a) noexcept;
  void log_plan(const Axis& a, LogLine& line) const noexcept;
  void on_started(Axis& a) noexcept;
  void log_guards(const Axis& a) noexcept;
  void log_axis(const Axis& a, bool warning, LogLine& line) noexcept;
  [[nodiscard]] LogLine axis_line(const Axis& a) const noexcept;
  void latch(Axis& a, AxisFault why, std::uint32_t code, bool lost) noexcept;
  void clear(Axis& a) noexcept;
  void step_axis(Axis& a, std::int64_t now, bool sync_was_due, bool reset) noexcept;
  // step_axis()'s stages (cia402.cpp says what each one owns).
  bool begin_reset(Axis& a) noexcept;
  void step_startup(Axis& a, std::int64_t now) noexcept;
  void account_tpdo(Axis& a, bool sync_was_due) noexcept;
  void supervise_drive(Axis& a, std::int64_t now) noexcept;
  void check_following(Axis& a) noexcept;
  void step_fault_reset(Axis& a, std::int64_t now) noexcept;
  void step_enable(std::int64_t now) noexcept;
  void compute_outputs(const JointVec& torque_nm) noexcept;
  void step_brake(Axis& a, std::int64_t now) noexcept;
  [[nodiscard]] bool axis_quick_stopped(const Axis& a) const noexcept;
  [[nodiscard]] bool any_fault() const noexcept;

  std::array<BusSlot, kAxes> buses_{};
  std::size_t bus_count_ = 0;
  Cia402Config config_;
  std::shared_ptr<Cia402PositionLink> positions_link_;
  std::shared_ptr<DriverLog> log_;
  std::array<Axis, kAxes> axes_{};
  bool enable_requested_ = false;
  bool reset_requested_ = false;
  bool brake_sent_this_cycle_ = false;  ///< a brake SDO went out in this command()
  bool brakes_wanted_ = false;
  bool quick_stop_requested_ = false;
  /// A fault's quick stop of the other axes goes on until disable() (5–8 hold there).
  bool fault_quick_stop_ = false;
  std::uint32_t first_fault_code_ = 0;
};

/// The joint feedback from the drives' own position 0x6064 (the registry's `cia402`
/// encoder): no encoder bus, no encoder nodes. Its read() samples the servo's buses
/// (Cia402Servo::sample) and returns Cia402Servo::positions(); kDown until the servo has
/// opened (the executive opens the encoder first). Needs drives whose 0x6064 is the
/// joint's after power-up: a multi-turn absolute motor encoder (docs/can-canopen.md).
class Cia402PositionEncoder final : public Encoder {
 public:
  explicit Cia402PositionEncoder(std::shared_ptr<Cia402PositionLink> link) noexcept
      : link_(std::move(link)) {}
  IoStatus read(JointReading& out) noexcept override;
  [[nodiscard]] std::string_view name() const noexcept override { return "cia402"; }

 private:
  std::shared_ptr<Cia402PositionLink> link_;
};

}  // namespace rtms::drivers::canopen
