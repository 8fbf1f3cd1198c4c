#include "rtms/drivers/canopen/device_setup.hpp"

#include <array>

#include "rtms/drivers/canopen/sdo.hpp"

namespace rtms::drivers::canopen {

void add_identity_reads(NodeStartup& st) {
  st.add_read(od301::kDeviceType, 0, slot::kDeviceType);
  // CiA 301 makes 0x1018:01 mandatory and the rest optional.
  st.add_read(od301::kIdentity, 1, slot::kVendorId);
  st.add_read(od301::kIdentity, 2, slot::kProductCode, true);
  st.add_read(od301::kIdentity, 3, slot::kRevision, true);
  st.add_read(od301::kIdentity, 4, slot::kSerial, true);
  st.add_read_text(od301::kDeviceName, 0, slot::kTextName);
  st.add_read_text(od301::kHardwareVersion, 0, slot::kTextHardware);
  st.add_read_text(od301::kSoftwareVersion, 0, slot::kTextSoftware);
}

CheckResult check_identity(const NodeStartup& st, std::uint16_t profile,
                           const ExpectedIdentity& expected) noexcept {
  const std::uint32_t type = st.slot(slot::kDeviceType).value_or(0);
  if ((type & 0xFFFF) != profile)
    return CheckResult::fail(StartupError::kWrongDevice, od301::kDeviceType, 0, profile,
                             type & 0xFFFF);
  const std::array<std::pair<const std::optional<std::uint32_t>*, std::uint8_t>, 3> wanted{
      {{&expected.vendor_id, 1}, {&expected.product_code, 2}, {&expected.revision, 3}}};
  for (const auto& [want, sub] : wanted) {
    if (!want->has_value()) continue;
    const std::optional<std::uint32_t> found = st.slot(sub);  // slots 1…3 are subs 1…3
    if (!found || *found != **want)
      return CheckResult::fail(StartupError::kWrongDevice, od301::kIdentity, sub, **want,
                               found.value_or(0));
  }
  return CheckResult::pass();
}

void describe_identity(LogLine& line, const NodeStartup& st) {
  const std::uint32_t type = st.slot(slot::kDeviceType).value_or(0);
  line.add("CiA ").dec(type & 0xFFFF).add(" device");
  const std::array<std::pair<std::uint8_t, std::string_view>, 3> texts{
      {{slot::kTextName, ""},
       {slot::kTextHardware, "hardware "},
       {slot::kTextSoftware, "software "}}};
  for (const auto& [i, label] : texts) {
    if (st.text(i).empty()) continue;
    line.add(i == slot::kTextName ? " \"" : ", ").add(label);
    if (i != slot::kTextName) line.add('"');
    line.add(st.text(i)).add('"');
  }
  const std::array<std::pair<std::uint8_t, std::string_view>, 4> ids{
      {{slot::kVendorId, "vendor"},
       {slot::kProductCode, "product"},
       {slot::kRevision, "revision"},
       {slot::kSerial, "serial"}}};
  for (const auto& [i, label] : ids) {
    const auto v = st.slot(i);
    if (v) line.add(", ").add(label).add(' ').hex(*v, 8);
  }
}

PdoSteps add_pdo_setup(NodeStartup& st, const PdoSetup& p) {
  PdoSteps steps;
  // CiA 301 §7.4.8: a PDO's mapping may change only while the PDO is invalid and its
  // mapping count is 0. The COB-ID keeps the device's own bit 30 (RTR or not).
  st.add_modify(p.communication, 1, cob::kPdoNoRtr, p.cob_id | cob::kPdoInvalid, 4);
  steps.clear = st.add_write(p.mapping, 0, 0, 1);
  const auto add_entries = [&](const PdoLayout& l) {
    const std::size_t first = st.next_step();
    for (std::size_t k = 0; k < l.size(); ++k)
      st.add_write(p.mapping, static_cast<std::uint8_t>(k + 1), l.mapping_word(k), 4);
    st.add_write(p.mapping, 0, static_cast<std::uint32_t>(l.size()), 1);
    return first;
  };
  steps.wanted_first = add_entries(*p.layout);
  steps.wanted_last = st.next_step() - 1;
  const std::size_t over_rest = st.add_jump();
  steps.fallback_first = steps.fallback_last = st.next_step();
  std::size_t over_fixed = 0;
  if (p.fallback != nullptr) {
    // The wanted entries were refused part way: the count is still 0, so the smaller
    // mapping can go straight in.
    add_entries(*p.fallback);
    steps.fallback_last = st.next_step() - 1;
    over_fixed = st.add_jump();
  }
  const std::size_t fixed = st.next_step();
  st.add_read(p.mapping, 0, p.slot_base);
  for (std::uint8_t k = 1; k < slot::kMappingSlots; ++k)
    st.add_read(p.mapping, k, static_cast<std::uint8_t>(p.slot_base + k), true);
  st.add_check(p.check_tag);
  const std::size_t rest = st.next_step();
  st.branch(steps.clear, fixed);
  for (std::size_t i = steps.wanted_first; i <= steps.wanted_last; ++i)
    st.branch(i, p.fallback != nullptr ? steps.fallback_first : fixed);
  if (p.fallback != nullptr) {
    for (std::size_t i = steps.fallback_first; i <= steps.fallback_last; ++i) st.branch(i, fixed);
    st.branch(over_fixed, rest);
  }
  st.branch(over_rest, rest);
  st.add_write(p.communication, 2, p.transmission_type, 1);
  if (p.deadline_ms > 0) {
    steps.deadline = st.add_write(p.communication, 5, p.deadline_ms, 2, true);
    st.add_verify(p.communication, 5, p.deadline_ms, 2, true);
  }
  st.add_modify(p.communication, 1, cob::kPdoNoRtr, p.cob_id, 4);
  return steps;
}

void add_unused_pdos_off(NodeStartup& st, std::uint8_t rpdos_used, std::uint8_t tpdos_used) {
  for (const auto& [base, used] : {std::pair{od301::kRpdo1Communication, rpdos_used},
                                   std::pair{od301::kTpdo1Communication, tpdos_used}}) {
    for (std::uint8_t n = used; n < od301::kPdosPerDirection; ++n) {
      const auto index = static_cast<std::uint16_t>(base + n);
      // The rest of the COB-ID stays as the device has it: only its validity changes.
      st.add_modify(index, 1, 0xFFFF'FFFFU, cob::kPdoInvalid, 4, true);
      st.add_verify(index, 1, cob::kPdoInvalid, 4, true, cob::kPdoInvalid);
    }
  }
}

PdoMapping mapping_in_use(const NodeStartup& st, const PdoSteps& steps) noexcept {
  if (st.branched(steps.clear)) return PdoMapping::kFixed;
  bool wanted_refused = false;
  for (std::size_t i = steps.wanted_first; i <= steps.wanted_last; ++i)
    wanted_refused = wanted_refused || st.branched(i);
  if (!wanted_refused) return PdoMapping::kWanted;
  if (steps.fallback_last == steps.fallback_first) return PdoMapping::kFixed;
  for (std::size_t i = steps.fallback_first; i <= steps.fallback_last; ++i)
    if (st.branched(i)) return PdoMapping::kFixed;
  return PdoMapping::kFallback;
}

std::optional<PdoLayout> read_back_mapping(const NodeStartup& st, std::uint8_t base) noexcept {
  const std::uint32_t n = st.slot(base).value_or(0);
  if (n == 0 || n >= slot::kMappingSlots) return std::nullopt;
  std::array<std::uint32_t, slot::kMappingSlots - 1> words{};
  for (std::uint32_t k = 1; k <= n; ++k) {
    const auto w = st.slot(static_cast<std::uint8_t>(base + k));
    if (!w) return std::nullopt;
    words[k - 1] = *w;
  }
  return PdoLayout::from_words(std::span<const std::uint32_t>(words.data(), n));
}

CheckResult mapping_lacks(const NodeStartup& st, const PdoSetup& p,
                          const PdoEntry& missing) noexcept {
  return CheckResult::fail(StartupError::kMappingUnusable, p.mapping, 0,
                           (static_cast<std::uint32_t>(missing.index) << 16) |
                               (static_cast<std::uint32_t>(missing.sub) << 8) | missing.bits,
                           st.slot(p.slot_base).value_or(0));
}

CheckResult mapping_refused(const NodeStartup& st, const PdoSetup& p,
                            const PdoSteps& steps) noexcept {
  if (st.branched(steps.clear)) return CheckResult::pass();
  // The fallback's refusal is the last word; the wanted mapping's otherwise.
  for (const auto& [first, last] : {std::pair{steps.fallback_first, steps.fallback_last},
                                    std::pair{steps.wanted_first, steps.wanted_last}}) {
    for (std::size_t i = first; i <= last && last != first; ++i) {
      if (!st.branched(i)) continue;
      const SdoStep& s = st.step_at(i);
      CheckResult r = CheckResult::fail(StartupError::kMappingRefused, p.mapping, s.sub,
                                        s.sub != 0 ? s.value : 0, 0);
      r.abort_code = st.branch_abort_code(i);
      return r;
    }
  }
  return CheckResult::pass();
}

std::string_view object_name(std::uint16_t index, std::uint8_t sub) noexcept {
  switch (index) {
    case 0x1000:
      return "device type";
    case 0x1006:
      return "communication cycle period";
    case 0x1008:
      return "device name";
    case 0x100C:
      return "guard time (ms)";
    case 0x100D:
      return "life time factor";
    case 0x1016:
      return "consumer heartbeat time";
    case 0x1017:
      return "producer heartbeat time";
    case 0x1029:
      return "error behaviour on a communication error";
    case 0x1018:
      switch (sub) {
        case 1:
          return "vendor id";
        case 2:
          return "product code";
        case 3:
          return "revision number";
        case 4:
          return "serial number";
        default:
          return "identity";
      }
    case 0x1400:
      return sub == 1 ? "RPDO1 COB-ID" : sub == 2 ? "RPDO1 transmission type" : "RPDO1 deadline";
    case 0x1401:
    case 0x1402:
    case 0x1403:
      return "an unused RPDO's COB-ID";
    case 0x1600:
      return "RPDO1 mapping";
    case 0x1800:
      return sub == 1 ? "TPDO1 COB-ID" : "TPDO1 transmission type";
    case 0x1801:
    case 0x1802:
    case 0x1803:
      return "an unused TPDO's COB-ID";
    case 0x1A00:
      return "TPDO1 mapping";
    case 0x6000:
      return "operating parameters";
    case 0x6001:
      return "measuring units per revolution";
    case 0x6002:
      return "total measuring range";
    case 0x6004:
      return "position value";
    case 0x6007:
      return "abort connection option code";
    case 0x6040:
      return "controlword";
    case 0x6041:
      return "statusword";
    case 0x605A:
      return "quick stop option code";
    case 0x605B:
      return "shutdown option code";
    case 0x605C:
      return "disable operation option code";
    case 0x605E:
      return "fault reaction option code";
    case 0x6060:
      return "modes of operation";
    case 0x6502:
      return "supported drive modes";
    case 0x6061:
      return "modes of operation display";
    case 0x6064:
      return "position actual value";
    case 0x6071:
      return "target torque";
    case 0x6072:
      return "max torque";
    case 0x6076:
      return "motor rated torque (mN·m)";
    case 0x6077:
      return "torque actual value";
    case 0x6080:
      return "max motor speed (rpm)";
    case 0x6085:
      return "quick stop deceleration";
    case 0x6087:
      return "torque slope (per mille/s)";
    case 0x60C2:
      return sub == 1 ? "interpolation time period value" : "interpolation time index";
    case 0x60FE:
      return sub == 1 ? "digital outputs" : "digital outputs' bit mask";
    case 0x6200:
      return "cyclic timer (ms)";
    case 0x6501:
      return "single-turn resolution";
    case 0x6503:
      return "alarms";
    case 0x6505:
      return "warnings";
    default:
      return "";
  }
}

namespace {
void add_object(LogLine& line, std::uint16_t index, std::uint8_t sub) {
  line.object(index, sub);
  const std::string_view name = object_name(index, sub);
  if (!name.empty()) line.add(" (").add(name).add(')');
}

void add_abort(LogLine& line, std::uint32_t code) {
  line.hex(code, 8).add(' ').add(sdo_abort_text(code));
}

// "TPDO1 mapping: the drive refused 0x6077:00 (torque actual value), 16 bit (abort …)",
// or its count when the entries went in and the count did not.
void describe_refused_entry(LogLine& line, const CheckResult& c) {
  line.add(": ").add(object_name(c.index, 0)).add(": the drive refused ");
  if (c.sub == 0) {
    line.add("the entry count");
  } else {
    const PdoEntry e = PdoLayout::from_mapping_word(c.expected);
    add_object(line, e.index, e.sub);
    line.add(", ").dec(e.bits).add(" bit");
  }
  if (c.abort_code != 0) {
    line.add(" (abort ");
    add_abort(line, c.abort_code);
    line.add(')');
  }
}
}  // namespace

void describe_startup_failure(LogLine& line, const NodeStartup& st) {
  const StartupError e = st.error();
  line.add("start-up failed: ").add(to_string(e));
  switch (e) {
    case StartupError::kMappingRefused:
      describe_refused_entry(line, st.check_result());
      return;
    case StartupError::kUnsupported: {
      const CheckResult& c = st.check_result();
      line.add(": ");
      add_object(line, c.index, c.sub);
      if (c.abort_code != 0) {
        line.add(" refused (abort ");
        add_abort(line, c.abort_code);
        line.add(')');
      } else {
        line.add(" = ").hex(c.found, 8);
      }
      if (!c.fix.empty()) line.add(": ").add(c.fix);
      return;
    }
    case StartupError::kWrongDevice:
    case StartupError::kWrongScaling: {
      const CheckResult& c = st.check_result();
      line.add(": ");
      add_object(line, c.index, c.sub);
      line.add(" expected ");
      if (c.index == 0x1000)
        line.dec(c.expected).add(" (the profile, low word), found ").dec(c.found);
      else if (c.index == 0x6076)
        line.dec(c.expected).add(", found ").dec(c.found);
      else
        line.hex(c.expected, 8).add(", found ").hex(c.found, 8);
      return;
    }
    case StartupError::kMappingUnusable: {
      const CheckResult& c = st.check_result();
      line.add(": ");
      add_object(line, c.index, c.sub);
      line.add(" refused remapping");
      if (st.branch_abort_code() != 0)
        line.add(" (")
            .hex(st.branch_abort_code(), 8)
            .add(' ')
            .add(sdo_abort_text(st.branch_abort_code()))
            .add(')');
      line.add(" and its own mapping of ").dec(c.found).add(" objects ");
      line.add(c.carries ? "carries an object rtms cannot fill: " : "lacks ");
      add_object(line, static_cast<std::uint16_t>(c.expected >> 16),
                 static_cast<std::uint8_t>(c.expected >> 8));
      return;
    }
    case StartupError::kSdoAborted:
    case StartupError::kSdoTimeout:
    case StartupError::kSdoProtocol:
    case StartupError::kVerifyFailed: {
      const SdoStep& s = st.current_step();
      line.add(" at ");
      add_object(line, s.index, s.sub);
      if (e == StartupError::kVerifyFailed) {
        line.add(": expected ").dec(s.value).add(", read ").dec(st.read_value());
      } else if (st.abort_code() != 0) {
        line.add(": ").hex(st.abort_code(), 8).add(' ').add(sdo_abort_text(st.abort_code()));
      }
      return;
    }
    default:
      return;
  }
}

void describe_boot_retry(LogLine& line, const NodeStartup& st, std::int64_t boot_timeout_ns,
                         std::uint32_t retries) {
  line.add("no boot-up within ")
      .dec(static_cast<std::uint64_t>(boot_timeout_ns / rt::kNsPerMs))
      .add(" ms, NMT reset again (retry ")
      .dec(st.boot_retries())
      .add(" of ")
      .dec(retries)
      .add(")");
}

}  // namespace rtms::drivers::canopen
