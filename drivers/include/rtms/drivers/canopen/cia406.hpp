#pragma once
// CiA 406 encoder driver: six absolute encoders, one CANopen node each, sampled on SYNC.
//
// Start-up per encoder (startup.hpp, device_setup.hpp): NMT reset communication,
// boot-up, SDO: identity (0x1000 must say CiA 406; 0x1018 against the config's expected
// values; name and versions logged) and checked before anything is written; the
// operating parameters 0x6000 written where the config sets code_sequence or scaling
// (read, the configured bits changed, written) and read back; 0x6000 read and logged
// every start-up; then the counts the encoder reports: with scaling on (0x6000 bit 2
// set) 0x6001 (measuring units per revolution) and 0x6002 (total measuring range), with
// scaling off its native resolution 0x6501 (steps per revolution) and 0x6502
// (distinguishable revolutions; range 0x6501 × 0x6502) — used where the config leaves
// counts_per_rev or range_counts out, else they must agree with it, so the wrap point is
// the encoder's own (an encoder without 0x6000 is taken to scale, as CiA 406's class 1
// does not have to); TPDO1 = {position value 0x6004 u32} on every SYNC (with map_alarms,
// also alarms 0x6503 and warnings 0x6505 where the encoder can map them; an encoder with
// a fixed mapping is used as it is when it carries the position); the cyclic timer
// 0x6200 set to 0 and read back, always (encoders ship it on: ASM's at 100 ms, a TPDO1
// on a timer of its own the budget does not count); every other PDO (RPDO1–4, TPDO2–4)
// switched off (each optional: an encoder without it skips it), so only the TPDO1 on
// SYNC the budget counts is sent; heartbeat producer 0x1017 — or, for an encoder
// without one (its EDS has no 0x1017, or the write is refused as absent: 0x06020000,
// 0x06090011), node guarding: guard time 0x100C and life time factor 0x100D written;
// NMT start. A failed start-up is logged with the fix and tried again after a backoff
// that doubles from retry_initial_ms up to retry_max_ms.
//
// The code sequence (0x6000 bit 0: 0 counts up clockwise seen on the shaft, 1
// counter-clockwise) and `direction` both turn the sign: the encoder's count is what
// the code sequence makes it, `direction` then maps that count onto the joint. Pick one
// of them to match a joint's sense — code_sequence for every encoder of a rig alike
// (so a spare with another factory setting counts the same way), direction per joint —
// never both for one inversion.
//
// Alarms and warnings not in the TPDO are read by SDO, one object every
// alarm_poll_ms / 2, between the cycle's frames (the cycle never waits for them).
//
// read() drains the bus and returns the positions the encoders latched at the SYNC due
// (t_ns = that SYNC; CanopenBus::syncs_due()). The servo driver sends the SYNC when it
// shares the bus; alone on a bus the encoder driver sends it itself, where the bus's
// sync_placement says (bus.hpp): after_rpdo at the end of read(), after its poll;
// cycle_start from cycle_start(), before read(). Either way read() returns the positions
// of the previous cycle's SYNC: the TPDOs of a SYNC sent at the cycle's start are still
// on the wire when read() runs right after it, and count the next cycle.
//
// Health, per encoder (the worst one is what read() returns):
// - a TPDO missing for one or two SYNCs: the last position is held (kStale); for
//   tpdo_fault_cycles (3) SYNCs: kFault until TPDOs come back;
// - an alarm bit (0x6503), or an EMCY classified an error (classify_emcy, canopen.hpp:
//   the generic bit of its error register set, its code not in emcy_warnings) until the
//   EMCY error reset (code 0x0000 with the generic bit clear; a reset that still shows
//   the generic bit leaves other errors active): kFault;
// - warnings (0x6505, and EMCYs classified warnings) are reported and counted, the
//   reading stays good; a warning EMCY is logged when its code changes (at most one line
//   per kEmcyLogGapNs per encoder), an error EMCY at once;
// - heartbeat loss, an unexpected boot-up or a non-operational heartbeat — for a guarded
//   encoder: no valid guarding answer (state operational, toggle alternated) within the
//   life time, or an answer of another state — : kDown, and the start-up runs again by itself (an
//   encoder has no fault to reset; the supervisor latches what it must from the readings);
// - bus-off: kDown.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/device_setup.hpp"
#include "rtms/drivers/canopen/eds.hpp"
#include "rtms/drivers/canopen/pdo.hpp"
#include "rtms/drivers/canopen/startup.hpp"
#include "rtms/drivers/interfaces.hpp"

namespace rtms::drivers::canopen {

inline constexpr std::size_t kEncoders = 6;

namespace od406 {
/// Operating parameters (u16): bit 0 code sequence (1: counter-clockwise), bit 2
/// scaling function (1: the position in 0x6001/0x6002 units).
inline constexpr std::uint16_t kOperatingParameters = 0x6000;
inline constexpr std::uint16_t kCodeSequenceBit = 0x0001;
inline constexpr std::uint16_t kScalingBit = 0x0004;
inline constexpr std::uint16_t kMeasuringUnitsPerRevolution = 0x6001;
inline constexpr std::uint16_t kTotalMeasuringRange = 0x6002;
inline constexpr std::uint16_t kPositionValue = 0x6004;
/// Cyclic timer (u16, ms): TPDO1 sent on a timer of its own besides the SYNC (0: off).
inline constexpr std::uint16_t kCyclicTimer = 0x6200;
/// The native resolution, what the encoder counts with scaling off: steps per
/// revolution (u32) and distinguishable revolutions (u16).
inline constexpr std::uint16_t kSingleturnResolution = 0x6501;
inline constexpr std::uint16_t kRevolutions = 0x6502;
inline constexpr std::uint16_t kAlarms = 0x6503;
inline constexpr std::uint16_t kWarnings = 0x6505;
}  // namespace od406

const PdoLayout& cia406_tpdo_layout(bool with_alarms);

/// Joint angle = direction · wrap(raw − offset) · 2π / (counts_per_rev · gear_ratio),
/// where wrap maps into [−range/2, range/2) so a multi-turn value crossing its end (or
/// zero) stays continuous around the joint's zero.
struct EncoderScale {
  double counts_per_rev = 262144.0;  ///< measuring units per encoder revolution (0x6001)
  double gear_ratio = 1.0;           ///< encoder revolutions per joint revolution
  double direction = 1.0;            ///< +1 or −1
  std::int64_t offset_counts = 0;    ///< raw value at joint angle 0
  /// Total measuring range (0x6002) in counts; 0 means the full 32-bit range.
  std::uint64_t range_counts = 0;

  [[nodiscard]] double q_rad(std::uint32_t raw) const noexcept;
  /// The raw value an encoder reports at joint angle q (for test devices).
  [[nodiscard]] std::uint32_t raw(double q_rad) const noexcept;
};

/// A bit of 0x6000 the config sets, or leaves as the encoder has it.
enum class CodeSequence : std::uint8_t { kDevice, kCw, kCcw };
enum class Scaling : std::uint8_t { kDevice, kOn, kOff };

struct Cia406Config {
  std::array<std::uint8_t, kEncoders> node_ids{11, 12, 13, 14, 15, 16};
  std::array<EncoderScale, kEncoders> scale{};
  ExpectedIdentity identity{};
  /// Each encoder's Electronic Data Sheet (the config's `eds`), or null (see Cia402Config).
  std::array<std::shared_ptr<const EdsDevice>, kEncoders> eds{};
  /// Take counts_per_rev from 0x6001 / range_counts from 0x6002 (the config left them
  /// out); otherwise the encoder's values must agree with the config.
  std::array<bool, kEncoders> counts_per_rev_from_device{};
  std::array<bool, kEncoders> range_from_device{};
  /// Map 0x6503/0x6505 into the TPDO (encoders that allow it; 4 more bytes a cycle).
  /// Off: they are read by SDO every alarm_poll_ns.
  bool map_alarms = false;
  std::int64_t alarm_poll_ns = 100 * rt::kNsPerMs;
  /// Back-off of a failed start-up: the first retry after this, doubling up to the max.
  std::int64_t retry_initial_ns = 100 * rt::kNsPerMs;
  std::int64_t retry_max_ns = 5 * rt::kNsPerS;
  std::int64_t sdo_timeout_ns = 100 * rt::kNsPerMs;
  /// Reset → boot-up; a node silent that long gets the reset again, boot_retries times,
  /// before its start-up fails (and backs off). 10 s, as the drives'.
  std::int64_t boot_timeout_ns = 10 * rt::kNsPerS;
  std::uint32_t boot_retries = 2;
  std::uint16_t heartbeat_period_ms = 100;
  std::int64_t heartbeat_timeout_ns = 350 * rt::kNsPerMs;
  /// Node guarding, for an encoder without a heartbeat producer: a guarding request
  /// every guard_time_ms (0x100C); no valid answer within guard_time_ms ×
  /// life_time_factor (0x100D) is a lost heartbeat. 0: no guarding (such an encoder is
  /// refused).
  std::uint16_t guard_time_ms = 100;
  std::uint8_t life_time_factor = 3;
  /// 0x6000 bits 0 and 2 written at start-up (kDevice: left as the encoder has them).
  CodeSequence code_sequence = CodeSequence::kDevice;
  Scaling scaling = Scaling::kDevice;
  std::uint32_t tpdo_fault_cycles = 3;
  /// EMCY codes that are warnings whatever their error register says (classify_emcy);
  /// empty by default, from the encoder's manual.
  std::vector<std::uint16_t> emcy_warnings;
  /// Every PDO but TPDO1 switched off at start-up. false only for a bus where another
  /// device consumes them (the budget does not count them). The cyclic timer 0x6200 is
  /// set to 0 either way: its TPDO1s are no one's.
  bool unused_pdos_off = true;
  void validate() const;
};

struct EncoderStatus {
  bool running = false;  ///< start-up done, node operational
  IoStatus health = IoStatus::kDown;
  std::uint32_t raw = 0;
  double q_rad = 0.0;
  std::uint16_t alarms = 0;
  std::uint16_t warnings = 0;
  bool emcy_active = false;  ///< an EMCY classified an error, not yet reset
  std::uint16_t last_emcy_code = 0;
  std::uint64_t emcys = 0;
  std::uint64_t emcy_warnings = 0;      ///< EMCYs classified warnings
  std::uint16_t last_warning_code = 0;  ///< the last of them
  bool have_tpdo = false;
  bool fresh = false;
  std::uint32_t missed_cycles = 0;
  std::int64_t sample_ns = 0;
  StartupError startup_error = StartupError::kNone;
  std::uint32_t startup_abort_code = 0;
  std::uint64_t tpdos = 0;
  std::uint64_t bad_tpdos = 0;
  std::uint64_t losses = 0;           ///< heartbeat losses and unexpected boot-ups
  std::uint64_t startups = 0;         ///< start-ups begun (1 + restarts)
  std::uint64_t warning_reports = 0;  ///< TPDOs (or SDO reads) that carried a warning bit
  std::uint64_t startup_failures = 0;
  std::int64_t retry_at_ns = 0;  ///< a failed start-up's next try (0: none waiting)
  PdoMapping tpdo_mapping = PdoMapping::kWanted;
  bool alarms_in_tpdo = false;    ///< else read by SDO
  std::uint64_t alarm_polls = 0;  ///< SDO reads of 0x6503/0x6505 answered
  /// 0x6000 as the start-up read it back (absent: the encoder has none).
  std::optional<std::uint16_t> operating_parameters;
  bool scaling_on = true;  ///< counts in 0x6001/0x6002 units (else 0x6501/0x6502)
  bool guarded = false;    ///< node guarding instead of its heartbeat
  std::uint64_t guard_requests = 0;
  std::uint64_t guard_answers = 0;        ///< valid ones
  std::uint64_t guard_toggle_errors = 0;  ///< answers whose toggle did not alternate
};

class Cia406Encoder final : public Encoder {
 public:
  /// A warning EMCY of a new code is logged at most this often per encoder.
  static constexpr std::int64_t kEmcyLogGapNs = 100 * rt::kNsPerMs;

  /// Attaches the six nodes to `bus`. Throws std::invalid_argument for a bad config or
  /// a node id in use. Set-up.
  Cia406Encoder(std::shared_ptr<CanopenBus> bus, const Cia406Config& config);
  ~Cia406Encoder() override;
  Cia406Encoder(const Cia406Encoder&) = delete;
  Cia406Encoder& operator=(const Cia406Encoder&) = delete;

  /// Alone on its bus in cycle_start placement: sends the SYNC. rt-safe.
  void cycle_start() noexcept override;
  IoStatus read(JointReading& out) noexcept override;
  [[nodiscard]] std::string_view name() const noexcept override { return "cia406"; }
  [[nodiscard]] const EncoderStatus& encoder(std::size_t i) const noexcept { return units_[i].s; }
  [[nodiscard]] const Cia406Config& config() const noexcept { return config_; }
  /// Where start-up lines go (identity, refusals, retries); none by default. Set-up.
  void set_log(std::shared_ptr<DriverLog> log) noexcept { log_ = std::move(log); }
  [[nodiscard]] const NodeStartup& startup(std::size_t i) const noexcept {
    return units_[i].startup;
  }

 private:
  static constexpr std::size_t kAbsent = PdoLayout::kMaxEntries;
  static constexpr std::size_t kNoStep = static_cast<std::size_t>(-1);
  struct Unit final : NodeSink, StartupHooks {
    Cia406Encoder* owner = nullptr;
    std::size_t index = 0;
    std::uint8_t node = 0;
    NodeStartup startup;
    PdoSteps tpdo_steps;
    /// The 0x1017 write (kNoStep: none, the EDS has no heartbeat producer) and where
    /// node guarding's steps begin (kNoStep: none).
    std::size_t heartbeat_step = kNoStep, guard_step = kNoStep;
    NodeGuard guard;
    PdoLayout tpdo;
    std::size_t pos_at = 0, alarms_at = kAbsent, warnings_at = kAbsent;
    SdoClient poll_sdo;                     // 0x6503/0x6505 when not mapped
    std::uint32_t boot_retries_logged = 0;  // the start-up's boot_retries() last logged
    std::int64_t next_poll_ns = 0;
    bool poll_warnings_next = false;
    bool poll_out = false;
    std::uint8_t poll_missing = 0;  // bit 0: 0x6503, bit 1: 0x6505 refused
    CheckResult check(NodeStartup& st, std::uint8_t tag) noexcept override;
    HeartbeatConsumer heartbeat;
    EncoderStatus s;
    bool tpdo_new = false;
    bool tpdo_next = false;  ///< a TPDO answered this cycle's SYNC (cycle_start): counts next
    TpdoAccount tpdo_account;
    bool lost = false;
    std::uint16_t emcy_logged = 0;  ///< the code of the last EMCY line (0: none since a reset)
    std::int64_t warning_logged_ns = 0;
    bool warning_logged = false;
    void on_frame(const can::TimedFrame& f) noexcept override;
  };
  void add_plan(Unit& u);
  void add_operating_parameters(NodeStartup& st) const;
  void add_liveness(Unit& u);
  /// Whether the start-up took (or takes) node guarding rather than the heartbeat.
  [[nodiscard]] bool guarding_in_plan(const Unit& u) const noexcept;
  void step_guard(Unit& u, std::int64_t now) noexcept;
  void on_guard_answer(Unit& u, const can::TimedFrame& f) noexcept;
  CheckResult check_scaling(Unit& u) noexcept;
  void describe_fix(LogLine& line, const Unit& u) const noexcept;
  void describe_counts(LogLine& line, const Unit& u) const noexcept;
  void on_unit_frame(Unit& u, const can::TimedFrame& f) noexcept;
  void on_emcy(Unit& u, const Emcy& e, std::int64_t t_ns) noexcept;
  void restart(Unit& u) noexcept;
  CheckResult check_unit(Unit& u, std::uint8_t tag) noexcept;
  void on_started(Unit& u, std::int64_t now) noexcept;
  void on_failed(Unit& u, std::int64_t now) noexcept;
  void log_boot_retry(Unit& u) noexcept;
  void poll_alarms(Unit& u, std::int64_t now) noexcept;
  [[nodiscard]] LogLine unit_line(const Unit& u) const noexcept;
  [[nodiscard]] std::int64_t guard_ns() const noexcept {
    return static_cast<std::int64_t>(config_.guard_time_ms) * rt::kNsPerMs;
  }

  std::shared_ptr<CanopenBus> bus_;
  Cia406Config config_;
  std::shared_ptr<DriverLog> log_;
  const PdoLayout& layout_;
  std::array<Unit, kEncoders> units_{};
  std::uint64_t sync_checked_ = 0;
  std::int64_t poll_origin_ns_ = 0;  ///< the alarm reads' grid
};

}  // namespace rtms::drivers::canopen
