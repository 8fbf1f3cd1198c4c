#include "rtms/drivers/canopen/canopen.hpp"

namespace rtms::drivers::canopen {

bool sent_by_master(const CanFrame& f, std::uint8_t master_id) noexcept {
  if (f.error() || f.extended()) return false;
  if (f.id == cob::kNmt || f.id == cob::kSync) return true;
  const std::uint8_t node = node_of(f.id);
  if (node == 0) return f.id == 0x100;  // TIME, produced by the master if at all
  switch (function_of(f.id)) {
    case cob::kRpdo1:
    case cob::kRpdo2:
    case cob::kRpdo3:
    case cob::kRpdo4:
    case cob::kSdoRx:
      return true;
    case cob::kHeartbeat:
      return node == master_id;
    default:
      return false;
  }
}

std::string_view to_string(NmtState s) noexcept {
  switch (s) {
    case NmtState::kBootUp:
      return "boot-up";
    case NmtState::kStopped:
      return "stopped";
    case NmtState::kOperational:
      return "operational";
    case NmtState::kPreOperational:
      return "pre-operational";
  }
  return "?";
}

CanFrame nmt_frame(NmtCommand command, std::uint8_t node) noexcept {
  return can::standard_frame(cob::kNmt, {static_cast<std::uint8_t>(command), node});
}

CanFrame heartbeat_frame(std::uint8_t node, NmtState state) noexcept {
  return can::standard_frame(cob::kHeartbeat + node, {static_cast<std::uint8_t>(state)});
}

std::optional<NmtState> decode_heartbeat(const CanFrame& f) noexcept {
  if (f.error() || f.extended() || f.rtr() || function_of(f.id) != cob::kHeartbeat ||
      node_of(f.id) == 0 || f.len != 1)
    return std::nullopt;
  // Bit 7 is the (obsolete) node-guarding toggle; the state is the low seven bits.
  switch (f.data[0] & 0x7F) {
    case 0x00:
      return NmtState::kBootUp;
    case 0x04:
      return NmtState::kStopped;
    case 0x05:
      return NmtState::kOperational;
    case 0x7F:
      return NmtState::kPreOperational;
    default:
      return std::nullopt;
  }
}

CanFrame SyncProducer::next() noexcept {
  if (overflow_ == 0) return can::standard_frame(cob::kSync, {});
  counter_ = static_cast<std::uint8_t>(counter_ >= overflow_ ? 1 : counter_ + 1);
  return can::standard_frame(cob::kSync, {counter_});
}

std::optional<CanFrame> HeartbeatProducer::poll(std::int64_t now_ns) noexcept {
  if (period_ns_ <= 0) return std::nullopt;
  if (started_ && now_ns < next_ns_) return std::nullopt;
  // The next beat is one period after this one, not after the schedule: after a stall
  // the producer sends one heartbeat, not a burst.
  started_ = true;
  next_ns_ = now_ns + period_ns_;
  return heartbeat_frame(node_, NmtState::kOperational);
}

void HeartbeatConsumer::start(std::int64_t now_ns, std::int64_t timeout_ns) noexcept {
  started_ = true;
  timeout_ns_ = timeout_ns;
  if (now_ns > last_ns_) last_ns_ = now_ns;
}

void HeartbeatConsumer::on_heartbeat(NmtState s, std::int64_t t_ns) noexcept {
  state_ = s;
  ++count_;
  if (t_ns > last_ns_) last_ns_ = t_ns;
}

HeartbeatConsumer::Verdict HeartbeatConsumer::check(std::int64_t now_ns) const noexcept {
  if (!started_) return Verdict::kNotStarted;
  if (timeout_ns_ > 0 && now_ns - last_ns_ > timeout_ns_) return Verdict::kExpired;
  return Verdict::kAlive;
}

void NodeGuard::start(std::int64_t now_ns, std::int64_t guard_ns,
                      std::uint32_t life_time_factor) noexcept {
  started_ = true;
  guard_ns_ = guard_ns;
  life_ns_ = guard_ns * static_cast<std::int64_t>(life_time_factor);
  next_request_ns_ = now_ns;
  last_valid_ns_ = now_ns;
}

void NodeGuard::on_request_sent(std::int64_t now_ns) noexcept {
  ++requests_;
  next_request_ns_ = now_ns + guard_ns_;
}

std::optional<NmtState> NodeGuard::on_answer(const CanFrame& f, std::int64_t t_ns) noexcept {
  const auto state = decode_heartbeat(f);
  if (!state) return std::nullopt;
  const auto toggle = static_cast<std::uint8_t>(f.data[0] & kGuardToggle);
  if (toggle != expected_toggle_) {
    // A lost answer (or one sent twice): this one is not trusted, the next must
    // alternate from it.
    ++toggle_errors_;
    expected_toggle_ = static_cast<std::uint8_t>(toggle ^ kGuardToggle);
    return std::nullopt;
  }
  expected_toggle_ = static_cast<std::uint8_t>(toggle ^ kGuardToggle);
  ++answers_;
  if (t_ns > last_valid_ns_) last_valid_ns_ = t_ns;
  return state;
}

NodeGuard::Verdict NodeGuard::check(std::int64_t now_ns) const noexcept {
  if (!started_) return Verdict::kNotStarted;
  if (life_ns_ > 0 && now_ns - last_valid_ns_ > life_ns_) return Verdict::kExpired;
  return Verdict::kAlive;
}

CanFrame guarding_request(std::uint8_t node) noexcept {
  CanFrame f;
  f.id = cob::kHeartbeat + node;
  f.flags = can::kRtr;
  f.len = 1;  // the answer's length: CiA 301 sends the request with DLC 1
  return f;
}

std::optional<Emcy> decode_emcy(const CanFrame& f) noexcept {
  if (f.error() || f.extended() || f.rtr() || function_of(f.id) != cob::kEmcy ||
      node_of(f.id) == 0 || f.len < 3)
    return std::nullopt;
  Emcy e;
  e.error_code = static_cast<std::uint16_t>(get_le(f, 0, 2));
  e.error_register = f.data[2];
  for (std::size_t i = 0; i < e.manufacturer.size() && 3 + i < f.len; ++i)
    e.manufacturer[i] = f.data[3 + i];
  return e;
}

CanFrame emcy_frame(std::uint8_t node, const Emcy& e) noexcept {
  CanFrame f = can::standard_frame(cob::kEmcy + node, {0, 0, 0, 0, 0, 0, 0, 0});
  put_le(f, 0, e.error_code, 2);
  f.data[2] = e.error_register;
  for (std::size_t i = 0; i < e.manufacturer.size(); ++i) f.data[3 + i] = e.manufacturer[i];
  return f;
}

std::string_view emcy_description(std::uint16_t code) noexcept {
  switch (code) {
    case emcy::kNoError:
      return "error reset or no error";
    case 0x3210:
      return "voltage: DC link over-voltage";
    case 0x3220:
      return "voltage: DC link under-voltage";
    case 0x4210:
      return "temperature: excess temperature device";
    case 0x4310:
      return "temperature: excess temperature drive";
    case 0x5530:
      return "device hardware: EEPROM (non-volatile memory)";
    case emcy::kCanOverrun:
      return "communication: CAN overrun (objects lost)";
    case emcy::kErrorPassive:
      return "communication: CAN in error passive mode";
    case emcy::kHeartbeat:
      return "communication: life guard or heartbeat error";
    case emcy::kBusOffRecovered:
      return "communication: recovered from bus off";
    case 0x8150:
      return "communication: CAN-ID collision";
    case emcy::kPdoLength:
      return "protocol: PDO not processed due to length error";
    case 0x8220:
      return "protocol: PDO length exceeded";
    case 0x8240:
      return "protocol: unexpected SYNC data length";
    case emcy::kRpdoTimeout:
      return "protocol: RPDO timeout";
    case 0x8611:
      return "monitoring: following error";
    default:
      break;
  }
  switch (code >> 12) {
    case 0x1:
      return "generic error";
    case 0x2:
      return "current";
    case 0x3:
      return "voltage";
    case 0x4:
      return "temperature";
    case 0x5:
      return "device hardware";
    case 0x6:
      return "device software";
    case 0x7:
      return "additional modules";
    case 0x8:
      if ((code & 0xFF00) == 0x8100) return "communication";
      if ((code & 0xFF00) == 0x8200) return "protocol error";
      return "monitoring";
    case 0x9:
      return "external error";
    case 0xF:
      return (code & 0xFF00) == 0xFF00 ? "device specific" : "additional functions";
    default:
      return "unknown error class";
  }
}

std::string_view to_string(EmcyClass c) noexcept {
  switch (c) {
    case EmcyClass::kReset:
      return "reset";
    case EmcyClass::kWarning:
      return "warning";
    case EmcyClass::kError:
      return "error";
  }
  return "?";
}

EmcyClass classify_emcy(const Emcy& e, std::span<const std::uint16_t> warnings) noexcept {
  if (e.error_code == emcy::kNoError) return EmcyClass::kReset;
  for (const std::uint16_t w : warnings)
    if (w == e.error_code) return EmcyClass::kWarning;
  return (e.error_register & error_register::kGeneric) != 0 ? EmcyClass::kError
                                                            : EmcyClass::kWarning;
}

void describe_emcy(LogLine& line, const Emcy& e, EmcyClass c) noexcept {
  static constexpr std::array<std::string_view, 8> kBits{
      "generic",       "current",        "voltage",  "temperature",
      "communication", "device profile", "reserved", "manufacturer"};
  line.add("EMCY ").add(to_string(c)).add(' ').hex(e.error_code, 4).add(" (");
  line.add(emcy_description(e.error_code)).add("), error register ").hex(e.error_register, 2);
  if (e.error_register == 0) return;
  line.add(" (");
  bool first = true;
  for (std::size_t b = 0; b < kBits.size(); ++b) {
    if ((e.error_register & (1U << b)) == 0) continue;
    if (!first) line.add(", ");
    line.add(kBits[b]);
    first = false;
  }
  line.add(')');
}

}  // namespace rtms::drivers::canopen
