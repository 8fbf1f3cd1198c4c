#include "rtms/drivers/canopen/commissioning.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

#include "rtms/drivers/canopen/device_setup.hpp"

namespace rtms::drivers::canopen {

namespace {

std::string hex(std::uint32_t v, int digits) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*X", digits, static_cast<unsigned>(v));
  return b;
}

std::string object(std::uint16_t index, std::uint8_t sub) {
  return hex(index, 4) + ":" + (sub < 16 ? "0" : "") + [&] {
    char b[8];
    std::snprintf(b, sizeof b, "%X", sub);
    return std::string(b);
  }();
}

std::string deg(double rad) {
  char b[32];
  std::snprintf(b, sizeof b, "%+.3f°", rad * 180.0 / std::numbers::pi);
  return b;
}

std::string describe_read(const ObjectRead& r) {
  switch (r.result) {
    case ObjectRead::Result::kValue:
      return r.text.empty() ? hex(r.value, 8) + " (" + std::to_string(r.value) + ")"
                            : "\"" + r.text + "\"";
    case ObjectRead::Result::kAbsent:
      return "not present";
    case ObjectRead::Result::kAborted:
      return "refused (abort " + hex(r.abort_code, 8) + ")";
    case ObjectRead::Result::kTimedOut:
      return "no answer";
  }
  return "?";
}

bool reads_object(const SdoStep& s) {
  return s.kind != SdoStep::Kind::kCheck && s.kind != SdoStep::Kind::kJump;
}

}  // namespace

std::vector<SdoStep> plan_of(const NodeStartup& st) {
  std::vector<SdoStep> plan;
  plan.reserve(st.step_count());
  for (std::size_t i = 0; i < st.step_count(); ++i) plan.push_back(st.step_at(i));
  return plan;
}

// --- The bring-up ------------------------------------------------------------------------

struct Bringup::Sink final : NodeSink {
  Bringup* owner;
  std::size_t i;
  Sink(Bringup* o, std::size_t k) : owner(o), i(k) {}
  void on_frame(const can::TimedFrame& f) noexcept override { owner->on_frame(i, f); }
};

Bringup::Bringup(std::vector<BringupNode> nodes, const rt::Clock& clock, BringupOptions options,
                 Progress progress)
    : nodes_(std::move(nodes)),
      clock_(clock),
      options_(options),
      progress_(std::move(progress)),
      scans_(nodes_.size()),
      states_(nodes_.size()) {
  std::size_t attached = 0;
  try {
    for (; attached < nodes_.size(); ++attached) {
      const BringupNode& n = nodes_[attached];
      if (!n.bus) throw std::invalid_argument("bring-up: " + n.label + " has no bus");
      sinks_.push_back(std::make_unique<Sink>(this, attached));
      n.bus->attach(n.node, *sinks_.back(), "bring-up " + n.label);
      states_[attached].sdo = SdoClient(n.node, options_.sdo_timeout_ns);
      scans_[attached].before.resize(n.plan.size());
    }
  } catch (...) {
    for (std::size_t k = 0; k < attached; ++k) nodes_[k].bus->detach(nodes_[k].node);
    throw;
  }
}

Bringup::~Bringup() {
  for (const BringupNode& n : nodes_) n.bus->detach(n.node);
}

std::vector<std::size_t> Bringup::silent_nodes() const {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < states_.size(); ++i)
    if (states_[i].phase == Phase::kSilent) out.push_back(i);
  return out;
}

void Bringup::on_frame(std::size_t i, const can::TimedFrame& f) noexcept {
  State& s = states_[i];
  if (const auto state = decode_heartbeat(f.frame)) {
    if (*state == NmtState::kBootUp) s.booted = true;
    return;
  }
  if (s.phase == Phase::kScan && s.out)
    if (auto reply = s.sdo.on_frame(f.frame)) s.reply = reply;
}

bool Bringup::step() {
  for (const BringupNode& n : nodes_) n.bus->poll();
  const std::int64_t now = clock_.now_ns();
  bool done = true;
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    const Phase p = states_[i].phase;
    if (p == Phase::kReset || p == Phase::kWaitBoot) step_boot(i, now);
    if (states_[i].phase == Phase::kScan) step_scan(i, now);
    done = done && (states_[i].phase == Phase::kDone || states_[i].phase == Phase::kSilent);
  }
  return done;
}

// NMT reset communication, then the boot-up within boot_timeout; a silent node gets the
// reset again, boot_retries times, before it is given up on.
void Bringup::step_boot(std::size_t i, std::int64_t now) {
  State& s = states_[i];
  NodeScan& scan = scans_[i];
  const BringupNode& n = nodes_[i];
  const std::string who =
      "node " + std::to_string(n.node) + " (" + n.label + ", " + n.interface + ")";
  if (s.phase == Phase::kReset) {
    if (n.bus->send(nmt_frame(NmtCommand::kResetCommunication, n.node)) != can::SendResult::kOk)
      return;
    s.booted = false;
    if (s.first_reset_ns < 0) s.first_reset_ns = now;
    ++scan.resets;
    s.deadline_ns = now + options_.boot_timeout_ns;
    s.phase = Phase::kWaitBoot;
    return;
  }
  if (s.booted) {
    scan.booted = true;
    scan.boot_ms = (now - s.first_reset_ns) / rt::kNsPerMs;
    progress_(who + ": boot-up after " + std::to_string(scan.boot_ms) + " ms");
    queue_uploads(i);
    s.phase = Phase::kScan;
    return;
  }
  if (now <= s.deadline_ns) return;
  const std::string waited =
      "no boot-up within " + std::to_string(options_.boot_timeout_ns / rt::kNsPerMs) + " ms";
  if (scan.resets <= options_.boot_retries) {
    progress_(who + ": " + waited + ", NMT reset again (retry " + std::to_string(scan.resets) +
              " of " + std::to_string(options_.boot_retries) + ")");
    s.phase = Phase::kReset;
    return;
  }
  progress_(who + ": " + waited + " after " + std::to_string(scan.resets) +
            " resets: not booted (powered? node id, bitrate, wiring, termination?)");
  s.phase = Phase::kSilent;
}

void Bringup::queue_uploads(std::size_t i) {
  State& s = states_[i];
  NodeScan& scan = scans_[i];
  s.uploads = {
      {od301::kDeviceType, 0, &scan.device_type},   {od301::kIdentity, 1, &scan.vendor},
      {od301::kIdentity, 2, &scan.product},         {od301::kIdentity, 3, &scan.revision},
      {od301::kIdentity, 4, &scan.serial},          {od301::kDeviceName, 0, &scan.name},
      {od301::kHardwareVersion, 0, &scan.hardware}, {od301::kSoftwareVersion, 0, &scan.software}};
  const std::vector<SdoStep>& plan = nodes_[i].plan;
  for (std::size_t k = 0; k < plan.size(); ++k) {
    if (!reads_object(plan[k])) continue;
    scan.before[k].emplace();
    s.uploads.push_back({plan[k].index, plan[k].sub, &*scan.before[k]});
  }
  s.next = 0;
  s.out = false;
}

// The uploads one at a time; every answer (a value, a missing object, another abort, no
// answer) is kept and the next one goes out.
void Bringup::step_scan(std::size_t i, std::int64_t now) {
  State& s = states_[i];
  const BringupNode& n = nodes_[i];
  if (s.reply && n.bus->send(*s.reply) == can::SendResult::kOk) s.reply.reset();
  if (s.next >= s.uploads.size()) {
    progress_("node " + std::to_string(n.node) + " (" + n.label +
              "): " + std::to_string(s.uploads.size()) + " objects read");
    s.phase = Phase::kDone;
    return;
  }
  const Upload& u = s.uploads[s.next];
  if (!s.out) {
    if (n.bus->send(s.sdo.start_upload(u.index, u.sub, now)) == can::SendResult::kOk)
      s.out = true;
    else
      s.sdo.reset();
    return;
  }
  if (const auto abort = s.sdo.poll(now)) n.bus->send(*abort);
  ObjectRead& r = *u.into;
  switch (s.sdo.status()) {
    case SdoStatus::kBusy:
      return;
    case SdoStatus::kDone:
      r.result = ObjectRead::Result::kValue;
      r.value = s.sdo.value();
      if (u.index == od301::kDeviceName || u.index == od301::kHardwareVersion ||
          u.index == od301::kSoftwareVersion)
        r.text = std::string(s.sdo.text());
      break;
    case SdoStatus::kAborted:
      r.abort_code = s.sdo.abort_code();
      r.result = r.abort_code == sdo::kAbortNoObject || r.abort_code == sdo::kAbortNoSubindex
                     ? ObjectRead::Result::kAbsent
                     : ObjectRead::Result::kAborted;
      break;
    case SdoStatus::kTimedOut:
    case SdoStatus::kProtocol:
    case SdoStatus::kIdle:
      r.result = ObjectRead::Result::kTimedOut;
      r.abort_code = s.sdo.abort_code();
      break;
  }
  s.sdo.reset();
  s.out = false;
  ++s.next;
}

std::vector<std::string> describe_scan(const BringupNode& n, const NodeScan& scan) {
  std::vector<std::string> lines;
  const std::string who =
      "node " + std::to_string(n.node) + " (" + n.label + ", " + n.interface + ")";
  if (!scan.booted) {
    lines.push_back(who + ": NOT BOOTED after " + std::to_string(scan.resets) + " resets");
    return lines;
  }
  lines.push_back(who + ": identity: device type " + describe_read(scan.device_type) + ", vendor " +
                  describe_read(scan.vendor) + ", product " + describe_read(scan.product) +
                  ", revision " + describe_read(scan.revision) + ", serial " +
                  describe_read(scan.serial));
  lines.push_back(who + ": name " + describe_read(scan.name) + ", hardware " +
                  describe_read(scan.hardware) + ", software " + describe_read(scan.software));
  lines.push_back(who + ": start-up plan, " + std::to_string(n.plan.size()) + " steps:");
  for (std::size_t k = 0; k < n.plan.size(); ++k) {
    const SdoStep& s = n.plan[k];
    std::string l = "  " + std::to_string(k + 1) + ". ";
    const std::string obj = object(s.index, s.sub);
    switch (s.kind) {
      case SdoStep::Kind::kWrite:
        l += "write  " + obj + " = " + hex(s.value, 2 * s.size) + " (" + std::to_string(s.value) +
             ")";
        break;
      case SdoStep::Kind::kVerify:
        l += "expect " + obj + " = " + hex(s.value, 2 * s.size);
        break;
      case SdoStep::Kind::kRead:
      case SdoStep::Kind::kReadText:
        l += "read   " + obj;
        break;
      case SdoStep::Kind::kModify:
        l += "modify " + obj + ": keep " + hex(s.keep, 8) + ", set " + hex(s.value, 8);
        break;
      case SdoStep::Kind::kCheck:
        l += "check what was read (the driver's rule " + std::to_string(s.slot) + ")";
        break;
      case SdoStep::Kind::kJump:
        l += "jump to step " + std::to_string(s.target + 1);
        break;
    }
    if (s.optional) l += " [optional]";
    if (s.target != SdoStep::kNoBranch && s.kind != SdoStep::Kind::kJump)
      l += " [if refused: step " + std::to_string(s.target + 1) + "]";
    if (scan.before[k]) l += "; now " + describe_read(*scan.before[k]);
    lines.push_back(l);
  }
  return lines;
}

// --- The jog ---------------------------------------------------------------------------

namespace {
std::string readings(std::size_t axis, const AxisScale& scale, std::int64_t counts,
                     double drive_rad, double enc_rad) {
  char b[256];
  std::snprintf(
      b, sizeof b,
      "axis %zu: the drive's 0x6064 moved %+lld counts (%s at the joint: %.0f counts/rev, "
      "gear %g, direction %+.0f), the joint encoder %s",
      axis + 1, static_cast<long long>(counts), deg(drive_rad).c_str(), scale.counts_per_rev,
      scale.gear_ratio, scale.direction, deg(enc_rad).c_str());
  return b;
}
}  // namespace

JogVerdict judge_direction(std::size_t axis, const AxisScale& scale, std::int64_t drive_counts,
                           double encoder_rad, const JogLimits& limits) {
  JogVerdict v;
  v.drive_counts = drive_counts;
  v.drive_joint_rad = scale.q_rad(scale.offset_counts + drive_counts);
  v.encoder_rad = encoder_rad;
  const std::string both = readings(axis, scale, drive_counts, v.drive_joint_rad, encoder_rad);
  if (std::fabs(encoder_rad) < limits.min_motion_rad ||
      std::fabs(v.drive_joint_rad) < limits.min_motion_rad) {
    v.message = "refused: " + both + ": too little motion to judge (less than " +
                deg(limits.min_motion_rad) + "; more torque or a longer jog)";
    return v;
  }
  if ((v.drive_joint_rad > 0) != (encoder_rad > 0)) {
    v.message = "refused: " + both +
                ": they moved opposite ways (the servo's or the encoder's direction is wrong)";
    return v;
  }
  const double ratio = v.drive_joint_rad / encoder_rad;
  if (std::fabs(ratio - 1.0) > limits.ratio_tolerance) {
    char b[64];
    std::snprintf(b, sizeof b, "%.3f", ratio);
    v.message = "refused: " + both + ": drive/encoder = " + b +
                ", not 1 (the gear ratio or the counts per revolution are wrong)";
    return v;
  }
  v.ok = true;
  v.message = "ok: " + both + ": the same way, by the configured ratio";
  return v;
}

JogVerdict judge_brake(std::size_t axis, const AxisScale& scale, std::int64_t drive_counts,
                       double encoder_rad, const JogLimits& limits) {
  JogVerdict v;
  v.drive_counts = drive_counts;
  v.drive_joint_rad = scale.q_rad(scale.offset_counts + drive_counts);
  v.encoder_rad = encoder_rad;
  const std::string both = readings(axis, scale, drive_counts, v.drive_joint_rad, encoder_rad);
  v.ok = std::fabs(encoder_rad) <= limits.brake_tolerance_rad &&
         std::fabs(v.drive_joint_rad) <= limits.brake_tolerance_rad;
  v.message =
      (v.ok ? "ok: " : "refused: ") + both +
      (v.ok ? ": the brake held"
            : ": moved with the brake closed (more than " + deg(limits.brake_tolerance_rad) + ")");
  return v;
}

struct Jog::Sink final : NodeSink {
  Jog* owner;
  std::size_t i;
  Sink(Jog* o, std::size_t k) : owner(o), i(k) {}
  void on_frame(const can::TimedFrame& f) noexcept override { owner->on_frame(i, f); }
};

Jog::Jog(std::shared_ptr<CanopenBus> bus, const std::array<std::uint8_t, kAxes>& nodes,
         const AxisScale& scale, Encoder& encoder, JogOptions options,
         std::function<void(const std::string&)> progress)
    : bus_(std::move(bus)),
      nodes_(nodes),
      scale_(scale),
      encoder_(encoder),
      options_(options),
      progress_(std::move(progress)),
      sdo_(nodes[options.axis], options.sdo_timeout_ns) {
  if (options_.axis >= kAxes)
    throw std::invalid_argument("jog: no axis " + std::to_string(options_.axis + 1));
  std::size_t attached = 0;
  try {
    for (; attached < kAxes; ++attached) {
      sinks_.push_back(std::make_unique<Sink>(this, attached));
      bus_->attach(nodes_[attached], *sinks_.back(), "jog axis " + std::to_string(attached + 1));
    }
    bus_->claim_sync("jog");  // an encoder on this bus then sends none of its own
  } catch (...) {
    for (std::size_t k = 0; k < attached; ++k) bus_->detach(nodes_[k]);
    throw;
  }
  phase_start_ns_ = bus_->clock().now_ns();
}

Jog::~Jog() {
  for (const std::uint8_t n : nodes_) bus_->detach(n);
  bus_->release_sync();
}

void Jog::on_frame(std::size_t i, const can::TimedFrame& f) noexcept {
  if (function_of(f.frame.id) == cob::kTpdo1) {
    const PdoLayout& l = cia402_tpdo_layout();
    if (f.frame.len != l.bytes()) return;
    statusword_[i] = static_cast<std::uint16_t>(l.get(f.frame, 0));
    have_tpdo_[i] = true;
    if (i == options_.axis) position_ = l.get_signed(f.frame, 1);
  } else if (i == options_.axis && function_of(f.frame.id) == cob::kSdoTx && sdo_out_) {
    if (auto reply = sdo_.on_frame(f.frame)) bus_->send(*reply);
  }
}

// RPDO1 to every drive: the jogged axis's controlword and torque, controlword 0 and no
// torque to the others; then the SYNC they act on.
void Jog::send_outputs() {
  const PdoLayout& l = cia402_rpdo_layout();
  for (std::size_t i = 0; i < kAxes; ++i) {
    can::CanFrame f = l.frame(cob::kRpdo1 + nodes_[i]);
    const bool mine = i == options_.axis;
    l.put(f, 0, mine ? controlword_ : cw::kDisableVoltage);
    l.put(f, 1, static_cast<std::uint16_t>(mine ? torque_ : 0));
    bus_->send(f);
  }
  bus_->send_sync();
}

void Jog::finish(JogVerdict v) {
  pending_ = std::move(v);
  torque_ = 0;
  controlword_ = cw::kDisableVoltage;
  phase_ = Phase::kDisable;
  phase_start_ns_ = bus_->clock().now_ns();
}

// Brake closed: 0x60FE:2 (the mask) bit 0, then 0x60FE:1 bit 0. A drive that refuses
// either is not jogged: no brake test without a brake rtms can close.
void Jog::step_brake(std::int64_t now) {
  static constexpr std::uint16_t kDigitalOutputs = 0x60FE;
  if (!sdo_out_) {
    const std::uint8_t sub = brake_step_ == 0 ? 2 : 1;
    if (bus_->send(sdo_.start_download(kDigitalOutputs, sub, 1, 4, now)) == can::SendResult::kOk)
      sdo_out_ = true;
    return;
  }
  if (const auto abort = sdo_.poll(now)) bus_->send(*abort);
  const SdoStatus st = sdo_.status();
  if (st == SdoStatus::kBusy) return;
  sdo_out_ = false;
  sdo_.reset();
  if (st != SdoStatus::kDone) {
    JogVerdict v;
    v.message = "refused: axis " + std::to_string(options_.axis + 1) + ": the drive refused " +
                object(kDigitalOutputs, brake_step_ == 0 ? 2 : 1) + " (abort " +
                hex(sdo_.abort_code(), 8) +
                "): no brake rtms can close, so no brake test (its brake is the drive's own)";
    finish(std::move(v));
    return;
  }
  if (++brake_step_ == 2) {
    progress_("axis " + std::to_string(options_.axis + 1) + ": brake commanded closed (0x60FE)");
    phase_ = Phase::kEnable;
    phase_start_ns_ = now;
  }
}

// Shutdown → switch on → enable operation, each step within enable_step_timeout.
void Jog::step_enable(std::int64_t now) {
  const DriveState ds = decode_statusword(statusword_[options_.axis]);
  if (ds != seen_) {
    seen_ = ds;
    phase_start_ns_ = now;
  }
  switch (ds) {
    case DriveState::kSwitchOnDisabled:
      controlword_ = cw::kShutdown;
      break;
    case DriveState::kReadyToSwitchOn:
      controlword_ = cw::kSwitchOn;
      break;
    case DriveState::kSwitchedOn:
      controlword_ = cw::kEnableOperation;
      break;
    case DriveState::kOperationEnabled:
      progress_("axis " + std::to_string(options_.axis + 1) + ": operation enabled, torque " +
                std::to_string(options_.direction * options_.torque_permille) + " ‰ for at most " +
                std::to_string(static_cast<int>(options_.duration_s * 1000)) + " ms");
      start_counts_ = position_;
      start_q_rad_ = reading_.q_rad[static_cast<int>(options_.axis)];
      // direction is the joint's: the drive's torque takes the servo's direction too.
      torque_ = static_cast<std::int16_t>(options_.direction * scale_.direction *
                                          options_.torque_permille);
      phase_ = Phase::kTorque;
      phase_start_ns_ = now;
      return;
    default:
      break;
  }
  if (now - phase_start_ns_ > options_.enable_step_timeout_ns) {
    JogVerdict v;
    v.message = "refused: axis " + std::to_string(options_.axis + 1) +
                ": not enabled: " + std::string(to_string(ds)) +
                " for longer than the enable-step timeout";
    finish(std::move(v));
  }
}

bool Jog::step() {
  encoder_.cycle_start();
  bus_->poll();
  const IoStatus enc = encoder_.read(reading_);
  const std::int64_t now = bus_->clock().now_ns();
  const auto axis = options_.axis;
  switch (phase_) {
    case Phase::kWaitTpdo:
      if (have_tpdo_[axis] && enc == IoStatus::kOk)
        phase_ = options_.brake_test ? Phase::kBrake : Phase::kEnable;
      else if (now - phase_start_ns_ > rt::kNsPerS)
        finish({false, "refused: axis " + std::to_string(axis + 1) +
                           ": no TPDO1 from the drive or no encoder reading within 1 s"});
      break;
    case Phase::kBrake:
      step_brake(now);
      break;
    case Phase::kEnable:
      step_enable(now);
      break;
    case Phase::kTorque: {
      const std::int64_t moved = static_cast<std::int64_t>(position_) - start_counts_;
      const double enc_moved = reading_.q_rad[static_cast<int>(axis)] - start_q_rad_;
      const bool far =
          std::fabs(enc_moved) > options_.max_travel_rad ||
          std::fabs(scale_.q_rad(scale_.offset_counts + moved)) > options_.max_travel_rad;
      if (enc != IoStatus::kOk && enc != IoStatus::kStale) {
        finish({false, "refused: axis " + std::to_string(axis + 1) +
                           ": the joint encoder's reading was lost during the jog"});
      } else if (decode_statusword(statusword_[axis]) != DriveState::kOperationEnabled) {
        finish({false, "refused: axis " + std::to_string(axis + 1) +
                           ": the drive left operation enabled (" +
                           std::string(to_string(decode_statusword(statusword_[axis]))) + ")"});
      } else if (far ||
                 now - phase_start_ns_ >= static_cast<std::int64_t>(options_.duration_s * 1e9)) {
        finish(options_.brake_test
                   ? judge_brake(axis, scale_, moved, enc_moved, options_.limits)
                   : judge_direction(axis, scale_, moved, enc_moved, options_.limits));
      }
      break;
    }
    case Phase::kDisable:
      // Controlword 0 for a moment, so the drive is seen disabled before the bus goes.
      if (now - phase_start_ns_ > 50 * rt::kNsPerMs) {
        verdict_ = pending_.value_or(JogVerdict{});
        phase_ = Phase::kDone;
      }
      break;
    case Phase::kDone:
      break;
  }
  if (phase_ != Phase::kDone) send_outputs();
  return phase_ == Phase::kDone;
}

}  // namespace rtms::drivers::canopen
