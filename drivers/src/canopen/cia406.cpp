#include "rtms/drivers/canopen/cia406.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "rtms/drivers/canopen/cia402.hpp"

namespace rtms::drivers::canopen {

const PdoLayout& cia406_tpdo_layout(bool with_alarms) {
  static const PdoLayout full{
      {od406::kPositionValue, 0, 32}, {od406::kAlarms, 0, 16}, {od406::kWarnings, 0, 16}};
  static const PdoLayout position_only{{od406::kPositionValue, 0, 32}};
  return with_alarms ? full : position_only;
}

namespace {
constexpr double kTwoPow32 = 4294967296.0;
}  // namespace

double EncoderScale::q_rad(std::uint32_t raw_value) const noexcept {
  const double range = range_counts == 0 ? kTwoPow32 : static_cast<double>(range_counts);
  double d = std::fmod(static_cast<double>(raw_value) - static_cast<double>(offset_counts), range);
  if (d < 0) d += range;
  if (d >= range / 2) d -= range;
  return direction * d * 2.0 * std::numbers::pi / (counts_per_rev * gear_ratio);
}

std::uint32_t EncoderScale::raw(double q) const noexcept {
  const double range = range_counts == 0 ? kTwoPow32 : static_cast<double>(range_counts);
  double c = std::round(direction * q * counts_per_rev * gear_ratio / (2.0 * std::numbers::pi)) +
             static_cast<double>(offset_counts);
  c = std::fmod(c, range);
  if (c < 0) c += range;
  return static_cast<std::uint32_t>(c);
}

void Cia406Config::validate() const {
  const auto bad = [](const std::string& m) { throw std::invalid_argument("cia406: " + m); };
  for (std::size_t i = 0; i < kEncoders; ++i) {
    const std::string unit = "encoder " + std::to_string(i + 1) + ": ";
    if (node_ids[i] < 1 || node_ids[i] > kMaxNodeId) bad(unit + "node id outside 1…127");
    for (std::size_t j = 0; j < i; ++j)
      if (node_ids[j] == node_ids[i])
        bad(unit + "node id " + std::to_string(node_ids[i]) + " is also encoder " +
            std::to_string(j + 1) + "'s");
    const EncoderScale& s = scale[i];
    if (!(s.counts_per_rev > 0)) bad(unit + "counts_per_rev must be > 0");
    if (!(s.gear_ratio > 0)) bad(unit + "gear_ratio must be > 0");
    if (s.direction != 1.0 && s.direction != -1.0) bad(unit + "direction must be +1 or -1");
    if (s.range_counts > (std::uint64_t{1} << 32)) bad(unit + "range_counts is at most 2^32");
  }
  if (sdo_timeout_ns <= 0 || boot_timeout_ns <= 0) bad("the SDO and boot timeouts must be > 0");
  if (heartbeat_period_ms == 0) bad("heartbeat_period_ms must be > 0");
  if (heartbeat_timeout_ns <= static_cast<std::int64_t>(heartbeat_period_ms) * rt::kNsPerMs)
    bad("heartbeat_timeout_ms must be longer than heartbeat_period_ms");
  // A factor of 1 expires between a request and its answer: every guarded encoder lost.
  if (guard_time_ms > 0 && life_time_factor < 2)
    bad("life_time_factor must be at least 2 (the life time is guard_time_ms × it)");
  if (tpdo_fault_cycles < 2) bad("tpdo_fault_cycles must be at least 2");
  if (alarm_poll_ns <= 0) bad("alarm_poll_ms must be > 0");
  for (const std::uint16_t code : emcy_warnings)
    if (code == emcy::kNoError) bad("emcy_warnings: 0x0000 is the error reset, not a warning");
  if (retry_initial_ns <= 0 || retry_max_ns < retry_initial_ns)
    bad("retry_initial_ms must be > 0 and retry_max_ms at least as long");
}

namespace {
constexpr std::uint8_t kCheckIdentity = 1;
constexpr std::uint8_t kCheckTpdo = 2;
constexpr std::uint8_t kCheckScaling = 3;
constexpr std::uint8_t kSlotUnitsPerRev = slot::kFirstFree;
constexpr std::uint8_t kSlotRange = kSlotUnitsPerRev + 1;
constexpr std::uint8_t kSlotOperating = kSlotRange + 1;
constexpr std::uint8_t kSlotResolution = kSlotOperating + 1;
constexpr std::uint8_t kSlotRevolutions = kSlotResolution + 1;
constexpr std::uint8_t kSlotTpdoMapping = kSlotRevolutions + 1;
constexpr std::uint16_t kGuardTime = 0x100C;       ///< u16, ms
constexpr std::uint16_t kLifeTimeFactor = 0x100D;  ///< u8
static_assert(kSlotTpdoMapping + slot::kMappingSlots <= NodeStartup::kSlots);
constexpr double kTwoPow32Range = 4294967296.0;

PdoSetup tpdo_setup(std::uint8_t node, bool map_alarms) {
  PdoSetup p;
  p.communication = od301::kTpdo1Communication;
  p.mapping = od301::kTpdo1Mapping;
  p.cob_id = cob::kTpdo1 + node;
  p.layout = &cia406_tpdo_layout(map_alarms);
  // An encoder that cannot map its alarms still gives its position.
  p.fallback = map_alarms ? &cia406_tpdo_layout(false) : nullptr;
  p.slot_base = kSlotTpdoMapping;
  p.check_tag = kCheckTpdo;
  return p;
}

/// 0x6002 as a range: 0 stands for the full 32 bits.
double device_range(std::uint32_t v) noexcept { return v == 0 ? kTwoPow32Range : v; }

/// With scaling off: 0x6501 steps a turn over 0x6502 turns (0: a single-turn encoder),
/// at most the 32 bits the position value has.
double native_range(std::uint32_t per_rev, std::uint32_t revolutions) noexcept {
  return std::min(kTwoPow32Range,
                  static_cast<double>(per_rev) * std::max<std::uint32_t>(revolutions, 1));
}

/// 0x6000's bits the config sets, and their values.
struct OperatingBits {
  std::uint16_t mask = 0;
  std::uint16_t value = 0;
};
OperatingBits operating_bits(const Cia406Config& c) noexcept {
  OperatingBits b;
  if (c.code_sequence != CodeSequence::kDevice) b.mask |= od406::kCodeSequenceBit;
  if (c.code_sequence == CodeSequence::kCcw) b.value |= od406::kCodeSequenceBit;
  if (c.scaling != Scaling::kDevice) b.mask |= od406::kScalingBit;
  if (c.scaling == Scaling::kOn) b.value |= od406::kScalingBit;
  return b;
}
}  // namespace

Cia406Encoder::Cia406Encoder(std::shared_ptr<CanopenBus> bus, const Cia406Config& config)
    : bus_(std::move(bus)), config_(config), layout_(cia406_tpdo_layout(config.map_alarms)) {
  if (!bus_) throw std::invalid_argument("cia406: no CANopen bus");
  config_.validate();
  const StartupTimeouts timeouts{config_.boot_timeout_ns, config_.sdo_timeout_ns,
                                 config_.sdo_timeout_ns, config_.boot_retries};
  for (std::size_t i = 0; i < kEncoders; ++i) {
    Unit& u = units_[i];
    u.owner = this;
    u.index = i;
    u.node = config_.node_ids[i];
    u.startup = NodeStartup(u.node, timeouts);
    u.startup.set_hooks(&u);
    u.poll_sdo = SdoClient(u.node, config_.sdo_timeout_ns);
    u.tpdo = layout_;
    add_plan(u);
  }
  std::size_t attached = 0;
  try {
    for (; attached < kEncoders; ++attached)
      bus_->attach(units_[attached].node, units_[attached],
                   "cia406 encoder " + std::to_string(attached + 1));
  } catch (...) {
    for (std::size_t i = 0; i < attached; ++i) bus_->detach(units_[i].node);
    throw;
  }
  sync_checked_ = bus_->sync_cycles();
  poll_origin_ns_ = bus_->clock().now_ns();
  for (Unit& u : units_) restart(u);
}

void Cia406Encoder::add_plan(Unit& u) {
  NodeStartup& st = u.startup;
  add_identity_reads(st);
  // The identity first: a wrong device gets no write.
  st.add_check(kCheckIdentity);
  add_operating_parameters(st);
  // Both pairs, whatever 0x6000 says: the check takes the pair scaling selects.
  st.add_read(od406::kMeasuringUnitsPerRevolution, 0, kSlotUnitsPerRev, true);
  st.add_read(od406::kTotalMeasuringRange, 0, kSlotRange, true);
  st.add_read(od406::kSingleturnResolution, 0, kSlotResolution, true);
  st.add_read(od406::kRevolutions, 0, kSlotRevolutions, true);
  st.add_check(kCheckScaling);
  u.tpdo_steps = add_pdo_setup(st, tpdo_setup(u.node, config_.map_alarms));
  if (config_.unused_pdos_off) add_unused_pdos_off(st, 0, 1);
  st.add_write(od406::kCyclicTimer, 0, 0, 2, true);
  st.add_verify(od406::kCyclicTimer, 0, 0, 2, true);
  add_liveness(u);
}

// Read, the configured bits changed, written, read back. An encoder that refuses the
// write (read-only 0x6000) passes when it already has the bits.
void Cia406Encoder::add_operating_parameters(NodeStartup& st) const {
  const OperatingBits b = operating_bits(config_);
  if (b.mask != 0) {
    const std::size_t write = st.add_modify(od406::kOperatingParameters, 0,
                                            static_cast<std::uint16_t>(~b.mask), b.value, 2);
    st.branch(write, st.add_verify(od406::kOperatingParameters, 0, b.value, 2, false, b.mask));
  }
  // Logged every start-up; optional where the config asks nothing of it.
  st.add_read(od406::kOperatingParameters, 0, kSlotOperating, b.mask == 0);
}

// The heartbeat producer, or node guarding for an encoder without one. Without an EDS
// the 0x1017 write decides: refused as absent, it is skipped and its read-back's abort
// takes the branch to guarding; accepted, the read-back passes and jumps past it.
void Cia406Encoder::add_liveness(Unit& u) {
  NodeStartup& st = u.startup;
  const EdsDevice* eds = config_.eds[u.index].get();
  const bool heartbeat = eds == nullptr || eds->has_object(od301::kProducerHeartbeat);
  const bool guarding = config_.guard_time_ms > 0 && (eds == nullptr || !heartbeat);
  if (!heartbeat && !guarding)
    throw std::invalid_argument("cia406: encoder " + std::to_string(u.index + 1) +
                                ": its EDS has no heartbeat producer 0x1017 and guard_time_ms "
                                "is 0; give guard_time_ms (node guarding) to use it");
  std::size_t read_back = kNoStep, past = kNoStep;
  if (heartbeat) {
    u.heartbeat_step =
        st.add_write(od301::kProducerHeartbeat, 0, config_.heartbeat_period_ms, 2, guarding);
    if (guarding) {
      read_back = st.add_verify(od301::kProducerHeartbeat, 0, config_.heartbeat_period_ms, 2);
      past = st.add_jump();
    }
  }
  if (!guarding) return;
  u.guard_step = st.next_step();
  if (read_back != kNoStep) st.branch(read_back, u.guard_step);
  st.add_write(kGuardTime, 0, config_.guard_time_ms, 2);
  st.add_write(kLifeTimeFactor, 0, config_.life_time_factor, 1);
  if (past != kNoStep) st.branch(past, st.next_step());
}

bool Cia406Encoder::guarding_in_plan(const Unit& u) const noexcept {
  if (u.guard_step == kNoStep) return false;
  return u.heartbeat_step == kNoStep || u.startup.skipped(u.heartbeat_step);
}

Cia406Encoder::~Cia406Encoder() {
  for (const Unit& u : units_) bus_->detach(u.node);
}

void Cia406Encoder::Unit::on_frame(const can::TimedFrame& f) noexcept {
  owner->on_unit_frame(*this, f);
}

CheckResult Cia406Encoder::Unit::check(NodeStartup&, std::uint8_t tag) noexcept {
  return owner->check_unit(*this, tag);
}

CheckResult Cia406Encoder::check_unit(Unit& u, std::uint8_t tag) noexcept {
  const NodeStartup& st = u.startup;
  if (tag == kCheckTpdo) {
    const PdoSetup p = tpdo_setup(u.node, config_.map_alarms);
    const auto l = read_back_mapping(st, p.slot_base);
    if (!l || !l->find(od406::kPositionValue)) return mapping_lacks(st, p, p.layout->entry(0));
    return CheckResult::pass();
  }
  if (tag == kCheckScaling) return check_scaling(u);
  return check_identity(st, od301::kProfileEncoder, config_.identity);
}

// The counts the encoder reports: 0x6001/0x6002's units with scaling on, its native
// 0x6501/0x6502 with scaling off (0x6001 then means nothing for the value).
CheckResult Cia406Encoder::check_scaling(Unit& u) noexcept {
  const NodeStartup& st = u.startup;
  EncoderStatus& s = u.s;
  const auto op = st.slot(kSlotOperating);
  s.operating_parameters.reset();
  if (op) s.operating_parameters = static_cast<std::uint16_t>(*op);
  // An encoder without 0x6000 is taken to scale (0x6001 is what it offers).
  s.scaling_on = !op || (*op & od406::kScalingBit) != 0;
  const std::uint16_t per_rev_index =
      s.scaling_on ? od406::kMeasuringUnitsPerRevolution : od406::kSingleturnResolution;
  const std::uint16_t range_index =
      s.scaling_on ? od406::kTotalMeasuringRange : od406::kRevolutions;
  const auto per_rev = st.slot(s.scaling_on ? kSlotUnitsPerRev : kSlotResolution);
  const auto range_value = st.slot(s.scaling_on ? kSlotRange : kSlotRevolutions);
  // The range in counts; absent (no 0x6002, or no 0x6501/0x6502): the whole 32 bits.
  std::optional<double> range;
  if (s.scaling_on && range_value) range = device_range(*range_value);
  if (!s.scaling_on && range_value && per_rev) range = native_range(*per_rev, *range_value);
  EncoderScale& scale = config_.scale[u.index];
  if (config_.counts_per_rev_from_device[u.index]) {
    if (!per_rev || *per_rev == 0)
      return CheckResult::fail(StartupError::kWrongScaling, per_rev_index, 0, 0,
                               per_rev.value_or(0));
    scale.counts_per_rev = *per_rev;
  } else if (per_rev && static_cast<double>(*per_rev) != scale.counts_per_rev) {
    return CheckResult::fail(StartupError::kWrongScaling, per_rev_index, 0,
                             static_cast<std::uint32_t>(scale.counts_per_rev), *per_rev);
  }
  if (config_.range_from_device[u.index]) {
    scale.range_counts = static_cast<std::uint64_t>(range.value_or(kTwoPow32Range));
  } else if (range) {
    const double configured =
        scale.range_counts == 0 ? kTwoPow32Range : static_cast<double>(scale.range_counts);
    // The object's own terms: a range for 0x6002, revolutions for 0x6502.
    const double expected =
        s.scaling_on ? static_cast<double>(scale.range_counts) : configured / *per_rev;
    if (*range != configured)
      return CheckResult::fail(StartupError::kWrongScaling, range_index, 0,
                               static_cast<std::uint32_t>(std::min(expected, 4294967295.0)),
                               *range_value);
  }
  return CheckResult::pass();
}

LogLine Cia406Encoder::unit_line(const Unit& u) const noexcept {
  LogLine line;
  line.t_ns = bus_->clock().now_ns();
  line.add("cia406 encoder ").dec(u.index + 1).add(" (node ").dec(u.node).add("): ");
  return line;
}

void Cia406Encoder::on_started(Unit& u, std::int64_t now) noexcept {
  EncoderStatus& s = u.s;
  s.tpdo_mapping = mapping_in_use(u.startup, u.tpdo_steps);
  switch (s.tpdo_mapping) {
    case PdoMapping::kWanted:
      u.tpdo = layout_;
      break;
    case PdoMapping::kFallback:
      u.tpdo = cia406_tpdo_layout(false);
      break;
    case PdoMapping::kFixed:
      u.tpdo = read_back_mapping(u.startup, kSlotTpdoMapping).value_or(layout_);
      break;
  }
  u.pos_at = u.tpdo.find(od406::kPositionValue).value_or(0);
  u.alarms_at = u.tpdo.find(od406::kAlarms).value_or(kAbsent);
  u.warnings_at = u.tpdo.find(od406::kWarnings).value_or(kAbsent);
  s.alarms_in_tpdo = u.alarms_at != kAbsent && u.warnings_at != kAbsent;
  u.poll_out = false;
  u.poll_missing = 0;
  u.poll_sdo.reset();
  // The encoders' reads keep to one grid, each its own slot of it, so no two are on
  // the bus in one cycle however the start-ups fell.
  const std::int64_t every = config_.alarm_poll_ns / 2;
  const std::int64_t phase = poll_origin_ns_ + every * static_cast<std::int64_t>(u.index) /
                                                   static_cast<std::int64_t>(kEncoders);
  u.next_poll_ns = phase + (now > phase ? (now - phase + every - 1) / every * every : 0);
  s.startup_failures = 0;
  s.retry_at_ns = 0;
  s.guarded = guarding_in_plan(u);
  if (s.guarded) {
    // Started while waiting for operational; keeps its cadence and its toggle.
    if (!u.guard.started()) u.guard.start(now, guard_ns(), config_.life_time_factor);
  } else {
    u.heartbeat.start(now, config_.heartbeat_timeout_ns);
  }
  if (!log_) return;
  LogLine line = unit_line(u);
  describe_identity(line, u.startup);
  describe_counts(line, u);
  if (s.guarded)
    line.add(", no heartbeat producer: node guarding every ")
        .dec(config_.guard_time_ms)
        .add(" ms (life time ")
        .dec(static_cast<std::uint64_t>(config_.guard_time_ms) * config_.life_time_factor)
        .add(" ms)");
  if (s.tpdo_mapping == PdoMapping::kFixed)
    line.add(", TPDO1 mapping fixed by the encoder (").dec(u.tpdo.size()).add(" objects)");
  if (!s.alarms_in_tpdo) line.add(", alarms and warnings read by SDO");
  log_->push(line);
}

// "operating parameters 0x6000 = 0x0004 (code sequence cw, scaling on), 262144 counts/rev
// (0x6001), range 4294967296 (0x6002)".
void Cia406Encoder::describe_counts(LogLine& line, const Unit& u) const noexcept {
  const EncoderStatus& s = u.s;
  if (s.operating_parameters) {
    const std::uint16_t op = *s.operating_parameters;
    line.add(", operating parameters ").object(od406::kOperatingParameters, 0).add(" = ");
    line.hex(op, 4).add(" (code sequence ");
    line.add((op & od406::kCodeSequenceBit) != 0 ? "ccw" : "cw").add(", scaling ");
    line.add(s.scaling_on ? "on)" : "off)");
  } else {
    line.add(", no operating parameters 0x6000 (taken to scale)");
  }
  const EncoderScale& scale = config_.scale[u.index];
  line.add(", ").fixed(scale.counts_per_rev, 0).add(" counts/rev (");
  line.add(s.scaling_on ? "0x6001" : "0x6501, native").add("), range ");
  line.fixed(scale.range_counts == 0 ? kTwoPow32Range : static_cast<double>(scale.range_counts), 0);
}

// The fix a refused start-up needs, after describe_startup_failure's what and where.
void Cia406Encoder::describe_fix(LogLine& line, const Unit& u) const noexcept {
  const NodeStartup& st = u.startup;
  const CheckResult& c = st.check_result();
  const std::uint16_t at = st.current_step().index;
  switch (st.error()) {
    case StartupError::kWrongScaling:
      if (c.index == od406::kMeasuringUnitsPerRevolution)
        line.add("; fix: counts_per_rev: ")
            .dec(c.found)
            .add(" as the encoder scales, or leave counts_per_rev out to take the encoder's");
      else if (c.index == od406::kSingleturnResolution)
        line.add("; fix: with scaling off (0x6000 bit 2 clear) the encoder counts its native ")
            .add("resolution 0x6501, not 0x6001: counts_per_rev: ")
            .dec(c.found)
            .add(", or scaling: on to have it count in 0x6001's units");
      else if (c.index == od406::kTotalMeasuringRange)
        line.add("; fix: range_counts: ")
            .dec(c.found == 0 ? (std::uint64_t{1} << 32) : c.found)
            .add(" as the encoder counts, or leave range_counts out");
      else if (c.index == od406::kRevolutions)
        line.add("; fix: with scaling off the range is 0x6501 × 0x6502 (")
            .dec(c.found)
            .add(" revolutions): range_counts: ")
            .fixed(native_range(static_cast<std::uint32_t>(config_.scale[u.index].counts_per_rev),
                                c.found),
                   0)
            .add(", or leave range_counts out");
      return;
    case StartupError::kVerifyFailed:
      if (at == od406::kOperatingParameters)
        line.add("; fix: the encoder keeps 0x6000 = ")
            .hex(st.read_value(), 4)
            .add(": set code_sequence and scaling to what it has (or device), or change them ")
            .add("with the vendor's tool");
      else if (at == od406::kCyclicTimer)
        line.add("; fix: the encoder keeps its cyclic timer on (TPDO1 on a timer of its own, ")
            .add("not counted in the budget): set 0x6200 to 0 with the vendor's tool");
      return;
    case StartupError::kSdoAborted:
      if (at == od406::kOperatingParameters)
        line.add("; fix: code_sequence: device and scaling: device (the encoder has no 0x6000 ")
            .add("to write)");
      else if (at == od406::kCyclicTimer)
        line.add("; fix: the encoder refuses to switch its cyclic timer off (TPDO1 on a timer ")
            .add("of its own, not counted in the budget): set 0x6200 to 0 with the vendor's tool");
      else if (at == od301::kProducerHeartbeat && config_.guard_time_ms == 0)
        line.add("; fix: guard_time_ms > 0 (node guarding) for an encoder without a heartbeat ")
            .add("producer");
      return;
    default:
      return;
  }
}

// A reset sent again for want of a boot-up is logged once per retry.
void Cia406Encoder::log_boot_retry(Unit& u) noexcept {
  if (u.startup.boot_retries() == u.boot_retries_logged) return;
  u.boot_retries_logged = u.startup.boot_retries();
  if (u.boot_retries_logged == 0 || !log_) return;
  LogLine line = unit_line(u);
  line.warning = true;
  describe_boot_retry(line, u.startup, config_.boot_timeout_ns, config_.boot_retries);
  log_->push(line);
}

void Cia406Encoder::on_failed(Unit& u, std::int64_t now) noexcept {
  EncoderStatus& s = u.s;
  s.startup_error = u.startup.error();
  s.startup_abort_code = u.startup.abort_code();
  ++s.startup_failures;
  // No one resets an encoder: try again from the NMT reset, after a back-off that
  // doubles (a miswired or refused encoder does not flood the bus with resets).
  std::int64_t wait = config_.retry_initial_ns;
  for (std::uint64_t k = 1; k < s.startup_failures && wait < config_.retry_max_ns; ++k) wait *= 2;
  wait = std::min(wait, config_.retry_max_ns);
  s.retry_at_ns = now + wait;
  u.startup.abort();
  if (!log_) return;
  LogLine line = unit_line(u);
  line.warning = true;
  describe_startup_failure(line, u.startup);
  describe_fix(line, u);
  line.add("; try ")
      .dec(s.startup_failures + 1)
      .add(" in ")
      .dec(static_cast<std::uint64_t>(wait / rt::kNsPerMs))
      .add(" ms");
  log_->push(line);
}

void Cia406Encoder::poll_alarms(Unit& u, std::int64_t now) noexcept {
  EncoderStatus& s = u.s;
  if (s.alarms_in_tpdo || u.poll_missing == 0x3) return;
  if (u.poll_out) {
    if (const auto abort = u.poll_sdo.poll(now)) bus_->send(*abort);
    switch (u.poll_sdo.status()) {
      case SdoStatus::kBusy:
        return;
      case SdoStatus::kDone: {
        const auto v = static_cast<std::uint16_t>(u.poll_sdo.value());
        ++s.alarm_polls;
        if (u.poll_sdo.index() == od406::kAlarms) {
          s.alarms = v;
        } else {
          s.warnings = v;
          if (v != 0) ++s.warning_reports;
        }
        break;
      }
      case SdoStatus::kAborted:
        // An encoder without the object: stop asking for it.
        u.poll_missing = static_cast<std::uint8_t>(
            u.poll_missing | (u.poll_sdo.index() == od406::kAlarms ? 0x1 : 0x2));
        break;
      default:
        break;  // a timeout or a garbled answer: ask again next time
    }
    u.poll_sdo.reset();
    u.poll_out = false;
    u.poll_warnings_next = !u.poll_warnings_next;
    const std::int64_t every = config_.alarm_poll_ns / 2;
    while (u.next_poll_ns <= now) u.next_poll_ns += every;
    return;
  }
  if (now < u.next_poll_ns) return;
  if (u.poll_warnings_next && (u.poll_missing & 0x2) != 0) u.poll_warnings_next = false;
  if (!u.poll_warnings_next && (u.poll_missing & 0x1) != 0) u.poll_warnings_next = true;
  const std::uint16_t index = u.poll_warnings_next ? od406::kWarnings : od406::kAlarms;
  if (bus_->send(u.poll_sdo.start_upload(index, 0, now)) == can::SendResult::kOk) {
    u.poll_out = true;
    return;
  }
  // Refused (queue full, bus off): the next slot, not the next cycle.
  u.poll_sdo.reset();
  while (u.next_poll_ns <= now) u.next_poll_ns += config_.alarm_poll_ns / 2;
}

void Cia406Encoder::restart(Unit& u) noexcept {
  u.s.running = false;
  u.s.have_tpdo = false;
  u.s.fresh = false;
  u.tpdo_new = false;
  u.tpdo_next = false;
  u.lost = false;
  u.heartbeat.stop();
  // The reset communication the start-up sends restarts the node's toggle too.
  u.guard.stop();
  u.guard.on_reset();
  u.startup.begin();
  ++u.s.startups;
}

void Cia406Encoder::on_emcy(Unit& u, const Emcy& e, std::int64_t t_ns) noexcept {
  EncoderStatus& s = u.s;
  ++s.emcys;
  s.last_emcy_code = e.error_code;
  const EmcyClass c = classify_emcy(e, config_.emcy_warnings);
  bool log = false;
  switch (c) {
    case EmcyClass::kReset:
      // CiA 301: the reset's error register shows the errors still active.
      s.emcy_active = (e.error_register & error_register::kGeneric) != 0;
      log = u.emcy_logged != emcy::kNoError;
      break;
    case EmcyClass::kWarning:
      // Neither raises nor clears an error.
      ++s.emcy_warnings;
      s.last_warning_code = e.error_code;
      log = e.error_code != u.emcy_logged &&
            (!u.warning_logged || t_ns - u.warning_logged_ns >= kEmcyLogGapNs);
      if (log) {
        u.warning_logged = true;
        u.warning_logged_ns = t_ns;
      }
      break;
    case EmcyClass::kError:
      s.emcy_active = true;
      log = e.error_code != u.emcy_logged;
      break;
  }
  if (!log) return;
  u.emcy_logged = e.error_code;
  if (!log_) return;
  LogLine line = unit_line(u);
  line.warning = c != EmcyClass::kReset;
  describe_emcy(line, e, c);
  if (c == EmcyClass::kWarning)
    line.add(": counted, the reading stays good");
  else if (c == EmcyClass::kError)
    line.add(": the reading is a fault until the error reset");
  else if (s.emcy_active)
    line.add(": other errors still active");
  log_->push(line);
}

void Cia406Encoder::on_unit_frame(Unit& u, const can::TimedFrame& tf) noexcept {
  const can::CanFrame& f = tf.frame;
  EncoderStatus& s = u.s;
  switch (function_of(f.id)) {
    case cob::kHeartbeat: {
      const auto state = decode_heartbeat(f);
      if (!state) return;
      if (*state == NmtState::kBootUp) {
        u.guard.on_reset();
      } else if (u.guard.started()) {
        on_guard_answer(u, tf);
        return;
      }
      if (!s.running) {
        u.startup.on_frame(tf);
        return;
      }
      u.heartbeat.on_heartbeat(*state, tf.t_ns);
      if (*state != NmtState::kOperational) u.lost = true;
      return;
    }
    case cob::kSdoTx:
      if (!s.running)
        u.startup.on_frame(tf);
      else if (u.poll_out)
        (void)u.poll_sdo.on_frame(f);
      return;
    case cob::kEmcy: {
      const auto e = decode_emcy(f);
      if (e) on_emcy(u, *e, tf.t_ns);
      return;
    }
    case cob::kTpdo1: {
      if (!s.running) return;
      if (f.len != u.tpdo.bytes()) {
        ++s.bad_tpdos;
        return;
      }
      // At the cycle's start, a TPDO that answers this cycle's SYNC counts the next
      // cycle (read()).
      if (bus_->answers_current_sync(tf.t_ns)) {
        u.tpdo_next = true;
      } else {
        u.tpdo_new = true;
        u.tpdo_account.on_tpdo();
      }
      ++s.tpdos;
      s.raw = u.tpdo.get(f, u.pos_at);
      if (u.alarms_at != kAbsent) s.alarms = static_cast<std::uint16_t>(u.tpdo.get(f, u.alarms_at));
      if (u.warnings_at != kAbsent) {
        s.warnings = static_cast<std::uint16_t>(u.tpdo.get(f, u.warnings_at));
        if (s.warnings != 0) ++s.warning_reports;
      }
      s.q_rad = config_.scale[u.index].q_rad(s.raw);
      s.have_tpdo = true;
      s.sample_ns = bus_->sync_before_ns(tf.t_ns);
      return;
    }
    default:
      return;
  }
}

// A guarded encoder's answer: its toggle must alternate; a valid answer of a state but
// operational is a loss, as such a heartbeat is.
void Cia406Encoder::on_guard_answer(Unit& u, const can::TimedFrame& tf) noexcept {
  EncoderStatus& s = u.s;
  const auto state = u.guard.on_answer(tf.frame, tf.t_ns);
  s.guard_answers = u.guard.answers();
  s.guard_toggle_errors = u.guard.toggle_errors();
  if (!state) return;
  if (!s.running) {
    u.startup.on_frame(tf);  // the start-up waits for "operational"
    return;
  }
  if (*state != NmtState::kOperational) u.lost = true;
}

// One guarding request every guard time (a refused send is tried the next cycle); a
// running encoder without a valid answer for its life time is lost.
void Cia406Encoder::step_guard(Unit& u, std::int64_t now) noexcept {
  if (!u.guard.started()) return;
  if (u.guard.request_due(now) && bus_->send(guarding_request(u.node)) == can::SendResult::kOk)
    u.guard.on_request_sent(now);
  u.s.guard_requests = u.guard.requests();
  if (u.s.running && u.guard.check(now) == NodeGuard::Verdict::kExpired) u.lost = true;
}

IoStatus Cia406Encoder::read(JointReading& out) noexcept {
  bus_->poll();
  const std::int64_t now = bus_->clock().now_ns();
  const bool bus_off = bus_->health().off();
  const bool sync_due = bus_->syncs_due() != sync_checked_;
  sync_checked_ = bus_->syncs_due();
  IoStatus worst = IoStatus::kOk;
  std::int64_t t = 0;
  for (Unit& u : units_) {
    EncoderStatus& s = u.s;
    if (!s.running) {
      if (s.retry_at_ns != 0 && now >= s.retry_at_ns) {
        s.retry_at_ns = 0;
        restart(u);
      }
      u.startup.step(*bus_, now);
      log_boot_retry(u);
      // A guarded encoder says "operational" only when asked.
      if (u.startup.phase() == StartupPhase::kWaitOperational && guarding_in_plan(u)) {
        if (!u.guard.started()) u.guard.start(now, guard_ns(), config_.life_time_factor);
        step_guard(u, now);
      }
      if (u.startup.done()) {
        s.running = true;
        s.missed_cycles = 0;
        u.tpdo_account.restart();
        s.startup_error = StartupError::kNone;
        on_started(u, now);
      } else if (u.startup.failed()) {
        on_failed(u, now);
      }
    } else {
      poll_alarms(u, now);
      if (sync_due) {
        s.fresh = u.tpdo_new;
        s.missed_cycles = u.tpdo_new ? 0 : s.missed_cycles + 1;
        if (!u.tpdo_new) bus_->note_tpdo_late();
        if (u.tpdo_account.on_sync_due()) bus_->note_tpdo_missing();
      }
      // What answered this cycle's SYNC (cycle_start) is the next accounting's news.
      u.tpdo_new = u.tpdo_next;
      if (u.tpdo_next) u.tpdo_account.on_tpdo();
      u.tpdo_next = false;
      if (u.s.guarded)
        step_guard(u, now);
      else if (u.heartbeat.check(now) == HeartbeatConsumer::Verdict::kExpired)
        u.lost = true;
      if (u.lost) {
        ++s.losses;
        restart(u);
      }
    }
    IoStatus h = IoStatus::kOk;
    if (bus_off || !s.running || !s.have_tpdo)
      h = IoStatus::kDown;
    else if (s.missed_cycles >= config_.tpdo_fault_cycles || s.alarms != 0 || s.emcy_active)
      h = IoStatus::kFault;
    else if (!s.fresh)
      h = IoStatus::kStale;
    s.health = h;
    if (static_cast<int>(h) > static_cast<int>(worst)) worst = h;
    out.q_rad[static_cast<Eigen::Index>(u.index)] = s.q_rad;
    t = std::max(t, s.sample_ns);
  }
  out.qdot_valid = false;
  out.qdot_rad_s = JointVec::Zero();
  out.t_ns = static_cast<std::uint64_t>(t < 0 ? 0 : t);
  if (!bus_->sync_claimed() && bus_->sync_placement() == SyncPlacement::kAfterRpdo)
    bus_->send_sync();
  return worst;
}

void Cia406Encoder::cycle_start() noexcept {
  if (!bus_->sync_claimed() && bus_->sync_placement() == SyncPlacement::kCycleStart)
    bus_->send_sync();
}

}  // namespace rtms::drivers::canopen
