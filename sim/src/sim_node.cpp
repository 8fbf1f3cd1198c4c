#include "rtms/sim/sim_node.hpp"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include "rtms/drivers/canopen/pdo.hpp"
#include "rtms/drivers/canopen/sdo.hpp"

namespace rtms::drivers::canopen {

using namespace canopen;
namespace sdo = canopen::sdo;

namespace {
// CiA 301's abort codes the SDO client has no name for (it only reports them).
constexpr std::uint32_t kAbortWriteOnly = 0x0601'0001;
constexpr std::uint32_t kAbortPdoTooLong = 0x0604'0042;
constexpr std::uint32_t kAbortValueTooHigh = 0x0609'0031;
constexpr std::uint32_t kAbortValueTooLow = 0x0609'0032;

bool is_signed_type(std::uint16_t data_type) {
  // INTEGER8/16/32 (0x0002–0x0004) and INTEGER24/40/48/56/64 (0x0010, 0x0012–0x0015).
  return (data_type >= 0x0002 && data_type <= 0x0004) || data_type == 0x0010 ||
         (data_type >= 0x0012 && data_type <= 0x0015);
}

bool is_byte_type(std::uint16_t data_type) {
  // VISIBLE_STRING, OCTET_STRING, UNICODE_STRING, DOMAIN.
  return data_type == 0x0009 || data_type == 0x000A || data_type == 0x000B || data_type == 0x000F;
}

/// The entry's value as the number it stands for (sign-extended by its size when signed).
std::int64_t as_number(std::uint32_t raw, std::uint8_t size, bool is_signed) {
  if (!is_signed || size == 0 || size >= 4)
    return is_signed ? static_cast<std::int32_t>(raw) : static_cast<std::int64_t>(raw);
  const unsigned shift = 32U - 8U * size;
  return static_cast<std::int32_t>(raw << shift) >> shift;
}
}  // namespace

SimCanopenNode::SimCanopenNode(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node)
    : ep_(endpoint), clock_(clock), node_(node) {
  sdo_writes_.reserve(kMaxRecords);
  define(0x1001, 0, 0, 1, false);
  define(0x1006, 0, 0, 4);
  define(0x1016, 0, 1, 1, false);
  define(0x1016, 1, 0, 4);
  // Node guarding's guard time (ms) and life time factor, for a master that guards.
  define(0x100C, 0, 0, 2);
  define(0x100D, 0, 0, 1);
  define(0x1017, 0, 0, 2);
  define(0x1018, 0, 4, 1, false);
  define(0x1018, 1, kSimVendorId, 4, false);
  define(0x1018, 2, 0, 4, false);
  define(0x1018, 3, 0x0001'0000, 4, false);
  define(0x1018, 4, node, 4, false);
  // Error behaviour (CiA 301 §7.5.2.32): a communication error sends the node to
  // pre-operational (0, the standard's default), leaves it (1) or stops it (2).
  define(0x1029, 0, 1, 1, false);
  define(0x1029, 1, 0, 1);
  define(0x1400, 1, cob::kRpdo1 + node, 4);
  define(0x1400, 2, 0xFF, 1);
  define(0x1400, 5, 0, 2);
  define(0x1800, 1, cob::kTpdo1 + node, 4);
  define(0x1800, 2, 0xFE, 1);
  for (std::uint8_t s = 0; s <= 8; ++s) {
    define(0x1600, s, 0, s == 0 ? 1 : 4);
    define(0x1A00, s, 0, s == 0 ? 1 : 4);
  }
}

void SimCanopenNode::set_identity(std::uint32_t vendor, std::uint32_t product,
                                  std::uint32_t revision, std::uint32_t serial) {
  define(0x1018, 1, vendor, 4, false);
  define(0x1018, 2, product, 4, false);
  define(0x1018, 3, revision, 4, false);
  define(0x1018, 4, serial, 4, false);
}

void SimCanopenNode::define_device(std::uint16_t profile, std::string_view name) {
  define(0x1000, 0, 0x0002'0000U | profile, 4, false);
  define(0x1018, 2, profile, 4, false);
  define_bytes(0x1008, 0, name);
  define_bytes(0x1009, 0, "1.0");
  define_bytes(0x100A, 0, "rtms-sim 1.0");
}

void SimCanopenNode::set_no_rtr(bool on) {
  no_rtr_ = on;
  const std::uint32_t id = get(0x1800, 1);
  define(0x1800, 1, on ? (id | cob::kPdoNoRtr) : (id & ~cob::kPdoNoRtr), 4);
}

void SimCanopenNode::define(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                            std::uint8_t size, bool writable) {
  Entry e;
  e.value = e.initial = value;
  e.size = size;
  e.writable = writable;
  od_[{index, sub}] = std::move(e);
}

void SimCanopenNode::define_bytes(std::uint16_t index, std::uint8_t sub, std::string_view bytes,
                                  bool writable) {
  if (bytes.size() > kMaxBytes) {
    char object[16];
    std::snprintf(object, sizeof object, "0x%04X:%02X", index, sub);
    throw std::invalid_argument("define_bytes: " + std::string(object) + " of " +
                                std::to_string(bytes.size()) + " bytes, at most " +
                                std::to_string(kMaxBytes));
  }
  Entry e;
  e.size = 0;
  e.writable = writable;
  e.bytes = std::make_unique<ByteObject>();
  std::copy(bytes.begin(), bytes.end(), e.bytes->initial.begin());
  e.bytes->data = e.bytes->initial;
  e.bytes->len = e.bytes->initial_len = bytes.size();
  od_[{index, sub}] = std::move(e);
}

void SimCanopenNode::load_dictionary(const EdsDevice& eds) {
  auto old = std::move(od_);
  od_.clear();
  for (const auto& [key, e] : eds.entries) {
    if (is_byte_type(e.data_type)) {
      define_bytes(e.index, e.sub, "", e.writable());
      od_[{e.index, e.sub}].readable = e.readable();
      continue;
    }
    const std::size_t size = e.size_bytes();
    if (size == 0 || size > 4 || e.data_type == 0x0008) continue;  // reals, 64 bits, unsized
    std::uint32_t value = 0;
    if (const auto& v = e.value()) {
      value = static_cast<std::uint32_t>(v->for_node(node_));
    } else if (const auto it = old.find({e.index, e.sub}); it != old.end() && !it->second.bytes) {
      value = it->second.value;  // the file gives none: the model's
    }
    Entry n;
    n.size = static_cast<std::uint8_t>(size);
    n.writable = e.writable();
    n.readable = e.readable();
    n.mappable = e.pdo_mapping;
    n.is_signed = is_signed_type(e.data_type);
    if (e.low_limit)
      n.low =
          as_number(static_cast<std::uint32_t>(e.low_limit->for_node(node_)), n.size, n.is_signed);
    if (e.high_limit)
      n.high =
          as_number(static_cast<std::uint32_t>(e.high_limit->for_node(node_)), n.size, n.is_signed);
    const std::uint32_t mask = size >= 4 ? 0xFFFF'FFFFU : ((1U << (8U * size)) - 1U);
    n.value = n.initial = value & mask;
    od_[{e.index, e.sub}] = std::move(n);
  }
  // CiA 306: [DeviceInfo]'s VendorNumber and ProductNumber are 0x1018:1 and :2, where the
  // entries give no value of their own.
  const auto given = [&eds](std::uint8_t sub) {
    const EdsEntry* e = eds.find(0x1018, sub);
    return e != nullptr && e->value().has_value();
  };
  if (!given(1) && eds.vendor_number) set_default(0x1018, 1, *eds.vendor_number);
  if (!given(2) && eds.product_number) set_default(0x1018, 2, *eds.product_number);
  rpdos_ = count_pdos(0x1400);
  tpdos_ = count_pdos(0x1800);
  no_rtr_ = false;
}

std::uint16_t SimCanopenNode::count_pdos(std::uint16_t comm) const {
  // PDO n is there when its COB-ID (sub 1) is; the count reaches the last one (a file may
  // skip numbers: Kollmorgen's lists TPDO1 and TPDO3–5).
  std::uint16_t count = 0;
  for (std::uint16_t n = 0; n < 512; ++n)
    if (has(static_cast<std::uint16_t>(comm + n), 1)) count = static_cast<std::uint16_t>(n + 1);
  return count;
}

void SimCanopenNode::set_default(std::uint16_t index, std::uint8_t sub, std::uint32_t value) {
  const auto it = od_.find({index, sub});
  if (it == od_.end() || it->second.bytes) return;
  set(index, sub, value);
  it->second.initial = it->second.value;
}

std::uint8_t SimCanopenNode::size_of(std::uint16_t index, std::uint8_t sub) const {
  const auto it = od_.find({index, sub});
  return it == od_.end() || it->second.bytes ? 0 : it->second.size;
}

std::optional<std::uint32_t> SimCanopenNode::refuse_write(std::uint16_t, std::uint8_t,
                                                          std::uint32_t) const {
  return std::nullopt;
}

std::span<const std::uint8_t> SimCanopenNode::bytes(std::uint16_t index, std::uint8_t sub) const {
  const auto it = od_.find({index, sub});
  if (it == od_.end() || !it->second.bytes) return {};
  return {it->second.bytes->data.data(), it->second.bytes->len};
}

std::uint32_t SimCanopenNode::get(std::uint16_t index, std::uint8_t sub) const {
  const auto it = od_.find({index, sub});
  return it == od_.end() ? 0 : it->second.value;
}

void SimCanopenNode::set(std::uint16_t index, std::uint8_t sub, std::uint32_t value) {
  // Only defined entries (define() is set-up; a lookup never inserts, so never allocates).
  const auto it = od_.find({index, sub});
  if (it == od_.end() || it->second.bytes) return;
  Entry& e = it->second;
  const std::uint32_t mask = e.size >= 4 ? 0xFFFF'FFFFU : ((1U << (8U * e.size)) - 1U);
  e.value = value & mask;
}

void SimCanopenNode::send(const CanFrame& f) {
  if (!silent_) ep_.send(f);
}

void SimCanopenNode::send_emcy(std::uint16_t code, std::uint8_t error_register) {
  set(0x1001, 0, error_register);
  Emcy e;
  e.error_code = code;
  e.error_register = error_register;
  ++emcys_sent_;
  send(emcy_frame(node_, e));
}

void SimCanopenNode::enter(NmtState s) {
  state_ = s;
  // Heartbeat at once on a state change (as CANopenNode does), then periodically.
  const std::uint32_t hb_ms = get(0x1017, 0);
  if (hb_ms > 0 && !heartbeat_muted_) {
    send(heartbeat_frame(node_, state_));
    next_heartbeat_ns_ = clock_.now_ns() + static_cast<std::int64_t>(hb_ms) * rt::kNsPerMs;
  }
}

namespace {
template <class Entry>
void restore(Entry& e) {
  e.value = e.initial;
  if (e.bytes) {
    e.bytes->data = e.bytes->initial;
    e.bytes->len = e.bytes->initial_len;
  }
}
}  // namespace

void SimCanopenNode::reset_communication() {
  for (auto& [key, e] : od_)
    if (key.first >= 0x1000 && key.first < 0x2000) restore(e);
  sdo_transfer_.kind = SdoTransfer::Kind::kNone;
  pending_rpdo_.reset();
  last_master_hb_ns_ = -1;
  master_lost_ = false;
  last_rpdo_ns_ = -1;
  rpdo_deadline_hit_ = false;
  drop_tpdos_ = 0;
  guard_toggle_ = 0;
  if (boot_delay_ns_ > 0) {
    // Booting: deaf and mute until boot_at_ns_, then the boot-up message.
    booting_ = true;
    boot_at_ns_ = clock_.now_ns() + boot_delay_ns_;
    return;
  }
  finish_boot();
}

void SimCanopenNode::finish_boot() {
  booting_ = false;
  send(heartbeat_frame(node_, NmtState::kBootUp));
  state_ = NmtState::kPreOperational;
  next_heartbeat_ns_ = clock_.now_ns();
}

void SimCanopenNode::reboot() {
  for (auto& [key, e] : od_) restore(e);
  reset_communication();
}

void SimCanopenNode::force_nmt_state(NmtState state) { enter(state); }

void SimCanopenNode::on_written(std::uint16_t, std::uint8_t, std::uint32_t) {}
void SimCanopenNode::on_read(std::uint16_t, std::uint8_t) {}
void SimCanopenNode::on_step(std::int64_t) {}
void SimCanopenNode::on_master_lost() { send_emcy(emcy::kHeartbeat, 0x11); }

void SimCanopenNode::apply_error_behaviour() {
  if (state_ != NmtState::kOperational) return;
  switch (get(0x1029, 1)) {
    case 0:
      enter(NmtState::kPreOperational);
      return;
    case 2:
      enter(NmtState::kStopped);
      return;
    default:
      return;
  }
}
void SimCanopenNode::on_rpdo_deadline() { send_emcy(emcy::kRpdoTimeout, 0x11); }

void SimCanopenNode::step() {
  can::TimedFrame f;
  while (ep_.receive(f))
    if (!silent_ && !booting_) handle(f);
  if (silent_) return;
  const std::int64_t now = clock_.now_ns();
  if (booting_) {
    if (now < boot_at_ns_) return;
    finish_boot();
  }
  const std::uint32_t hb_ms = get(0x1017, 0);
  if (hb_ms > 0 && now >= next_heartbeat_ns_ && !heartbeat_muted_) {
    send(heartbeat_frame(node_, state_));
    next_heartbeat_ns_ = now + static_cast<std::int64_t>(hb_ms) * rt::kNsPerMs;
  }
  const std::uint32_t consumer = get(0x1016, 1);
  const std::int64_t consumer_ns = static_cast<std::int64_t>(consumer & 0xFFFF) * rt::kNsPerMs;
  if (consumer_ns > 0 && last_master_hb_ns_ >= 0 && !master_lost_ &&
      now - last_master_hb_ns_ > consumer_ns) {
    master_lost_ = true;
    on_master_lost();
    apply_error_behaviour();
  }
  const std::int64_t deadline_ns = static_cast<std::int64_t>(get(0x1400, 5)) * rt::kNsPerMs;
  if (state_ == NmtState::kOperational && deadline_ns > 0 && last_rpdo_ns_ >= 0 &&
      !rpdo_deadline_hit_ && now - last_rpdo_ns_ > deadline_ns) {
    rpdo_deadline_hit_ = true;
    on_rpdo_deadline();
  }
  on_step(now);
}

std::int64_t SimCanopenNode::next_wake_ns() const noexcept {
  std::int64_t wake = wake_hint_ns();
  if (silent_) return wake;
  if (booting_) return std::min(wake, boot_at_ns_);
  const std::uint32_t hb_ms = get(0x1017, 0);
  if (hb_ms > 0 && !heartbeat_muted_) wake = std::min(wake, next_heartbeat_ns_);
  const std::uint32_t consumer = get(0x1016, 1);
  const std::int64_t consumer_ns = static_cast<std::int64_t>(consumer & 0xFFFF) * rt::kNsPerMs;
  if (consumer_ns > 0 && last_master_hb_ns_ >= 0 && !master_lost_)
    wake = std::min(wake, last_master_hb_ns_ + consumer_ns + 1);
  const std::int64_t deadline_ns = static_cast<std::int64_t>(get(0x1400, 5)) * rt::kNsPerMs;
  if (state_ == NmtState::kOperational && deadline_ns > 0 && last_rpdo_ns_ >= 0 &&
      !rpdo_deadline_hit_)
    wake = std::min(wake, last_rpdo_ns_ + deadline_ns + 1);
  return wake;
}

std::int64_t SimCanopenNode::wake_hint_ns() const noexcept {
  return std::numeric_limits<std::int64_t>::max();
}

void SimCanopenNode::handle(const can::TimedFrame& tf) {
  const CanFrame& f = tf.frame;
  if (is_guarding_request(f)) {
    answer_guarding();
    return;
  }
  if (f.error() || f.extended() || f.rtr()) return;
  if (f.id == cob::kNmt) {
    handle_nmt(f);
    return;
  }
  if (f.id == cob::kSync) {
    ++syncs_;
    if (state_ != NmtState::kOperational) return;
    if (pending_rpdo_) {
      apply_rpdo1(*pending_rpdo_);
      pending_rpdo_.reset();
    }
    on_sync(tf.t_ns);
    const std::uint32_t type = get(0x1800, 2);
    if (tpdo1_valid() && type >= 1 && type <= 240 && syncs_ % type == 0) {
      if (drop_tpdos_ > 0) {
        --drop_tpdos_;
      } else {
        ++tpdos_sent_;
        send(build_tpdo1());
      }
    }
    // The device's other TPDOs on SYNC, as it ships them unless the master switches
    // them off.
    for (std::uint16_t n = 1; n < tpdos_ && n < 256; ++n) {
      const auto comm = static_cast<std::uint16_t>(0x1800 + n);
      if (!has(comm, 1) || (get(comm, 1) & cob::kPdoInvalid) != 0) continue;
      const std::uint32_t t = get(comm, 2);
      if (t < 1 || t > 240 || syncs_ % t != 0) continue;
      ++other_tpdos_sent_;
      send(build_tpdo(static_cast<std::uint8_t>(n)));
    }
    return;
  }
  const std::uint32_t rpdo_cob = get(0x1400, 1);
  if ((rpdo_cob & cob::kPdoInvalid) == 0 && f.id == (rpdo_cob & 0x7FF)) {
    if (state_ != NmtState::kOperational) return;
    last_rpdo_ns_ = tf.t_ns;
    rpdo_deadline_hit_ = false;
    if (get(0x1400, 2) <= 240)
      pending_rpdo_ = f;  // synchronous: takes effect at the next SYNC
    else
      apply_rpdo1(f);
    return;
  }
  if (f.id == cob::kSdoRx + node_) {
    handle_sdo(f);
    return;
  }
  const std::uint32_t consumer = get(0x1016, 1);
  if (consumer != 0 && f.id == cob::kHeartbeat + ((consumer >> 16) & 0x7F)) {
    last_master_hb_ns_ = tf.t_ns;
    master_lost_ = false;
  }
}

bool SimCanopenNode::is_guarding_request(const CanFrame& f) const noexcept {
  return f.rtr() && !f.extended() && !f.error() && f.id == cob::kHeartbeat + node_;
}

void SimCanopenNode::answer_guarding() {
  ++guarding_requests_;
  if (guarding_muted_) return;
  ++guarding_answers_;
  send(can::standard_frame(
      cob::kHeartbeat + node_,
      {static_cast<std::uint8_t>(guard_toggle_ | static_cast<std::uint8_t>(state_))}));
  if (!guard_toggle_stuck_) guard_toggle_ ^= kGuardToggle;
}

void SimCanopenNode::handle_nmt(const CanFrame& f) {
  if (f.len != 2 || (f.data[1] != 0 && f.data[1] != node_)) return;
  switch (static_cast<NmtCommand>(f.data[0])) {
    case NmtCommand::kStart:
      enter(NmtState::kOperational);
      break;
    case NmtCommand::kStop:
      enter(NmtState::kStopped);
      break;
    case NmtCommand::kEnterPreOperational:
      enter(NmtState::kPreOperational);
      break;
    case NmtCommand::kResetNode:
      ++resets_;
      reboot();
      break;
    case NmtCommand::kResetCommunication:
      ++resets_;
      reset_communication();
      break;
  }
}

std::optional<std::uint32_t> SimCanopenNode::check_write(std::uint16_t index, std::uint8_t sub,
                                                         std::uint32_t value,
                                                         std::uint8_t size) const {
  const auto it = od_.find({index, sub});
  if (it == od_.end()) return check_object(index, sub);
  const Entry& entry = it->second;
  if (!entry.writable) return sdo::kAbortReadOnly;
  if (entry.size != size) return sdo::kAbortLengthMismatch;
  if (const auto v = value_aborts_.find({index, sub, value}); v != value_aborts_.end())
    return v->second;
  const std::int64_t number = as_number(value, entry.size, entry.is_signed);
  if (entry.high && number > *entry.high) return kAbortValueTooHigh;
  if (entry.low && number < *entry.low) return kAbortValueTooLow;
  const bool rpdo_map = index >= 0x1600 && index < 0x1600 + rpdos_;
  const bool tpdo_map = index >= 0x1A00 && index < 0x1A00 + tpdos_;
  if (rpdo_map || tpdo_map) {
    if (const auto abort = check_mapping(index, sub, value)) return abort;
  }
  if (((index >= 0x1400 && index < 0x1400 + rpdos_) ||
       (index >= 0x1800 && index < 0x1800 + tpdos_)) &&
      sub == 1) {
    const std::uint32_t old = get(index, 1);
    const bool old_valid = (old & cob::kPdoInvalid) == 0;
    const bool new_valid = (value & cob::kPdoInvalid) == 0;
    // CiA 301: a PDO's COB-ID may change only while the PDO is invalid.
    if (old_valid && new_valid && (old & 0x7FF) != (value & 0x7FF)) return sdo::kAbortValueRange;
    // A device without RTR refuses a TPDO that would allow it.
    if (index == 0x1800 && no_rtr_ && (value & cob::kPdoNoRtr) == 0) return sdo::kAbortValueRange;
  }
  return refuse_write(index, sub, value);
}

std::optional<std::uint32_t> SimCanopenNode::check_mapping(std::uint16_t index, std::uint8_t sub,
                                                           std::uint32_t value) const {
  const auto comm = static_cast<std::uint16_t>(index - 0x200);
  const bool pdo_valid = (get(comm, 1) & cob::kPdoInvalid) == 0;
  if (sub == 0) {
    if (pdo_valid) return sdo::kAbortDeviceState;
    if (value > 8) return sdo::kAbortValueRange;
    unsigned bits = 0;
    for (std::uint8_t k = 1; k <= value; ++k) bits += get(index, k) & 0xFF;
    if (bits > 64) return kAbortPdoTooLong;
    return std::nullopt;
  }
  if (get(index, 0) != 0) return sdo::kAbortDeviceState;
  const PdoEntry e = PdoLayout::from_mapping_word(value);
  if (unmappable_ != 0 && e.index == unmappable_) return sdo::kAbortCannotMap;
  const auto target = od_.find({e.index, e.sub});
  if (target == od_.end() || !target->second.mappable || target->second.size * 8U != e.bits)
    return sdo::kAbortCannotMap;
  return std::nullopt;
}

std::optional<std::uint32_t> SimCanopenNode::check_object(std::uint16_t index,
                                                          std::uint8_t sub) const {
  if (od_.find({index, sub}) != od_.end()) return std::nullopt;
  const bool index_exists = std::any_of(
      od_.begin(), od_.end(), [index](const auto& kv) { return kv.first.first == index; });
  return index_exists ? sdo::kAbortNoSubindex : sdo::kAbortNoObject;
}

void SimCanopenNode::sdo_send_abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
  send(sdo_abort(cob::kSdoTx + node_, index, sub, code));
}

void SimCanopenNode::handle_sdo(const CanFrame& f) {
  if (f.len != 8) return;
  const std::uint8_t cs = f.data[0];
  const std::uint8_t specifier = cs & sdo::kSpecifierMask;
  // Segments carry data where an initiate carries the object: they belong to the
  // transfer in progress.
  if (specifier == sdo::kAbort) {
    sdo_transfer_.kind = SdoTransfer::Kind::kNone;
    return;
  }
  if (specifier == sdo::kDownloadSegment) {
    sdo_download_segment(f);
    return;
  }
  if (specifier == sdo::kUploadSegmentRequest) {
    sdo_upload_segment(f);
    return;
  }
  const auto index = static_cast<std::uint16_t>(get_le(f, 1, 2));
  const std::uint8_t sub = f.data[3];
  // A new initiate ends a transfer the client left open.
  sdo_transfer_.kind = SdoTransfer::Kind::kNone;
  if (const auto it = sdo_aborts_.find({index, sub}); it != sdo_aborts_.end()) {
    sdo_send_abort(index, sub, it->second);
    return;
  }
  if (specifier == sdo::kDownloadRequest) {
    sdo_download_initiate(f, index, sub);
    return;
  }
  if (specifier == sdo::kUploadRequest) {
    sdo_upload_initiate(index, sub);
    return;
  }
  // Block upload and download (ccs 5 and 6), and the rest: not served.
  sdo_send_abort(index, sub, sdo::kAbortCommandSpecifier);
}

std::optional<std::uint32_t> SimCanopenNode::sdo_commit(std::uint16_t index, std::uint8_t sub,
                                                        std::span<const std::uint8_t> bytes) {
  const std::uint32_t key = (static_cast<std::uint32_t>(index) << 8) | sub;
  if (const auto it = od_.find({index, sub}); it != od_.end() && it->second.bytes) {
    Entry& e = it->second;
    if (!e.writable) return sdo::kAbortReadOnly;
    if (bytes.size() > kMaxBytes) return sdo::kAbortLengthTooHigh;
    std::copy(bytes.begin(), bytes.end(), e.bytes->data.begin());
    e.bytes->len = bytes.size();
    const auto len = static_cast<std::uint32_t>(bytes.size());
    if (sdo_writes_.size() < kMaxRecords) sdo_writes_.emplace_back(key, len);
    on_written(index, sub, len);
    return std::nullopt;
  }
  if (bytes.size() > 4) return check_object(index, sub).value_or(sdo::kAbortLengthTooHigh);
  std::uint32_t value = 0;
  for (std::size_t i = 0; i < bytes.size(); ++i)
    value |= static_cast<std::uint32_t>(bytes[i]) << (8 * i);
  if (const auto abort = check_write(index, sub, value, static_cast<std::uint8_t>(bytes.size())))
    return abort;
  set(index, sub, value);
  if (sdo_writes_.size() < kMaxRecords) sdo_writes_.emplace_back(key, value);
  on_written(index, sub, value);
  return std::nullopt;
}

void SimCanopenNode::sdo_download_initiate(const CanFrame& f, std::uint16_t index,
                                           std::uint8_t sub) {
  const std::uint8_t cs = f.data[0];
  const bool size_indicated = (cs & sdo::kSizeIndicated) != 0;
  const std::uint32_t reply_cob = cob::kSdoTx + node_;
  CanFrame ok = can::standard_frame(reply_cob, {sdo::kDownloadResponse, 0, 0, sub, 0, 0, 0, 0});
  put_le(ok, 1, index, 2);
  if ((cs & sdo::kExpedited) != 0) {
    const std::size_t size = size_indicated ? 4U - ((cs >> 2) & 3U) : 4U;
    if (const auto abort =
            sdo_commit(index, sub, std::span<const std::uint8_t>(f.data.data() + 4, size))) {
      sdo_send_abort(index, sub, *abort);
      return;
    }
    send(ok);
    return;
  }
  if (expedited_only_) {
    sdo_send_abort(index, sub, sdo::kAbortCommandSpecifier);
    return;
  }
  if (const auto abort = check_object(index, sub)) {
    sdo_send_abort(index, sub, *abort);
    return;
  }
  const Entry& e = od_.find({index, sub})->second;
  if (!e.writable) {
    sdo_send_abort(index, sub, sdo::kAbortReadOnly);
    return;
  }
  // A numeric object takes exactly its size; a byte object up to kMaxBytes.
  const std::size_t capacity = e.bytes ? kMaxBytes : e.size;
  const std::size_t size = size_indicated ? static_cast<std::size_t>(get_le(f, 4, 4)) : 0;
  if (size_indicated && size > capacity) {
    sdo_send_abort(index, sub, sdo::kAbortLengthTooHigh);
    return;
  }
  if (size_indicated && !e.bytes && size < e.size) {
    sdo_send_abort(index, sub, sdo::kAbortLengthTooLow);
    return;
  }
  SdoTransfer& t = sdo_transfer_;
  t.kind = SdoTransfer::Kind::kDownload;
  t.index = index;
  t.sub = sub;
  t.toggle = false;
  t.size_indicated = size_indicated;
  t.size = size;
  t.capacity = capacity;
  t.pos = 0;
  send(ok);
}

void SimCanopenNode::sdo_download_segment(const CanFrame& f) {
  SdoTransfer& t = sdo_transfer_;
  if (t.kind != SdoTransfer::Kind::kDownload) {
    sdo_send_abort(t.index, t.sub, sdo::kAbortCommandSpecifier);
    t.kind = SdoTransfer::Kind::kNone;
    return;
  }
  const std::uint8_t cs = f.data[0];
  const bool toggle = (cs & sdo::kToggle) != 0;
  if (toggle != t.toggle) {
    t.kind = SdoTransfer::Kind::kNone;
    sdo_send_abort(t.index, t.sub, sdo::kAbortToggle);
    return;
  }
  const std::size_t k = sdo::kSegmentBytes - ((cs >> 1) & 7U);
  const bool last = (cs & sdo::kLastSegment) != 0;
  if (t.pos + k > (t.size_indicated ? t.size : t.capacity)) {
    t.kind = SdoTransfer::Kind::kNone;
    sdo_send_abort(t.index, t.sub, sdo::kAbortLengthTooHigh);
    return;
  }
  std::copy_n(f.data.begin() + 1, k, t.buf.begin() + static_cast<std::ptrdiff_t>(t.pos));
  t.pos += k;
  if (last) {
    t.kind = SdoTransfer::Kind::kNone;
    if (t.size_indicated && t.pos != t.size) {
      sdo_send_abort(t.index, t.sub, sdo::kAbortLengthTooLow);
      return;
    }
    if (const auto abort =
            sdo_commit(t.index, t.sub, std::span<const std::uint8_t>(t.buf.data(), t.pos))) {
      sdo_send_abort(t.index, t.sub, *abort);
      return;
    }
  }
  send(can::standard_frame(
      cob::kSdoTx + node_,
      {static_cast<std::uint8_t>(sdo::kDownloadSegmentResponse | (toggle ? sdo::kToggle : 0)), 0, 0,
       0, 0, 0, 0, 0}));
  t.toggle = !t.toggle;
}

void SimCanopenNode::sdo_upload_initiate(std::uint16_t index, std::uint8_t sub) {
  const std::uint32_t reply_cob = cob::kSdoTx + node_;
  const auto it = od_.find({index, sub});
  if (it == od_.end()) {
    sdo_send_abort(index, sub, check_object(index, sub).value_or(sdo::kAbortNoObject));
    return;
  }
  if (!it->second.readable) {
    sdo_send_abort(index, sub, kAbortWriteOnly);
    return;
  }
  on_read(index, sub);
  const Entry& e = it->second;
  if (!e.bytes || (e.bytes->len >= 1 && e.bytes->len <= 4)) {
    // Expedited, the size indicated.
    const std::size_t size = e.bytes ? e.bytes->len : e.size;
    CanFrame r = can::standard_frame(
        reply_cob, {static_cast<std::uint8_t>(sdo::kUploadResponse | ((4 - size) << 2) |
                                              sdo::kExpedited | sdo::kSizeIndicated),
                    0, 0, sub, 0, 0, 0, 0});
    put_le(r, 1, index, 2);
    if (e.bytes)
      std::copy_n(e.bytes->data.begin(), size, r.data.begin() + 4);
    else
      put_le(r, 4, e.value, size);
    send(r);
    return;
  }
  if (expedited_only_) {
    sdo_send_abort(index, sub, sdo::kAbortCommandSpecifier);
    return;
  }
  // Segmented, the size indicated; the object as it is now, segment by segment.
  SdoTransfer& t = sdo_transfer_;
  t.kind = SdoTransfer::Kind::kUpload;
  t.index = index;
  t.sub = sub;
  t.toggle = false;
  t.size = e.bytes->len;
  t.pos = 0;
  std::copy_n(e.bytes->data.begin(), t.size, t.buf.begin());
  CanFrame r = can::standard_frame(
      reply_cob, {static_cast<std::uint8_t>(sdo::kUploadResponse | sdo::kSizeIndicated), 0, 0, sub,
                  0, 0, 0, 0});
  put_le(r, 1, index, 2);
  put_le(r, 4, t.size, 4);
  send(r);
}

void SimCanopenNode::sdo_upload_segment(const CanFrame& f) {
  SdoTransfer& t = sdo_transfer_;
  if (t.kind != SdoTransfer::Kind::kUpload) {
    sdo_send_abort(t.index, t.sub, sdo::kAbortCommandSpecifier);
    t.kind = SdoTransfer::Kind::kNone;
    return;
  }
  const bool toggle = (f.data[0] & sdo::kToggle) != 0;
  if (toggle != t.toggle) {
    t.kind = SdoTransfer::Kind::kNone;
    sdo_send_abort(t.index, t.sub, sdo::kAbortToggle);
    return;
  }
  const std::size_t k = std::min(t.size - t.pos, sdo::kSegmentBytes);
  const bool last = t.pos + k == t.size;
  send(sdo_segment(cob::kSdoTx + node_, toggle,
                   std::span<const std::uint8_t>(t.buf.data() + t.pos, k), last));
  t.pos += k;
  t.toggle = !t.toggle;
  if (last) t.kind = SdoTransfer::Kind::kNone;
}

void SimCanopenNode::apply_rpdo1(const CanFrame& f) {
  const std::uint32_t n = get(0x1600, 0);
  std::size_t offset = 0;
  for (std::uint8_t k = 1; k <= n; ++k) offset += (get(0x1600, k) & 0xFF) / 8;
  if (f.len < offset) {
    send_emcy(emcy::kPdoLength, 0x11);
    return;
  }
  offset = 0;
  for (std::uint8_t k = 1; k <= n; ++k) {
    const PdoEntry e = PdoLayout::from_mapping_word(get(0x1600, k));
    set(e.index, e.sub, static_cast<std::uint32_t>(get_le(f, offset, e.bits / 8U)));
    offset += e.bits / 8U;
  }
}

CanFrame SimCanopenNode::build_tpdo1() const { return build_tpdo(0); }

bool SimCanopenNode::has(std::uint16_t index, std::uint8_t sub) const {
  return od_.find({index, sub}) != od_.end();
}

CanFrame SimCanopenNode::build_tpdo(std::uint8_t n_from_0) const {
  const auto comm = static_cast<std::uint16_t>(0x1800 + n_from_0);
  const auto mapping = static_cast<std::uint16_t>(0x1A00 + n_from_0);
  CanFrame f;
  f.id = get(comm, 1) & 0x7FF;
  const std::uint32_t n = get(mapping, 0);
  std::size_t offset = 0;
  for (std::uint8_t k = 1; k <= n; ++k) {
    const PdoEntry e = PdoLayout::from_mapping_word(get(mapping, k));
    put_le(f, offset, get(e.index, e.sub), e.bits / 8U);
    offset += e.bits / 8U;
  }
  f.len = static_cast<std::uint8_t>(offset);
  return f;
}

bool SimCanopenNode::tpdo1_valid() const { return (get(0x1800, 1) & cob::kPdoInvalid) == 0; }

}  // namespace rtms::drivers::canopen
