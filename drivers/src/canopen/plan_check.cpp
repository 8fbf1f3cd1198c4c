#include "rtms/drivers/canopen/plan_check.hpp"

#include <algorithm>
#include <cstdio>
#include <map>

namespace rtms::drivers::canopen {

namespace {

std::string hex(std::uint64_t v, int digits) {
  char b[24];
  std::snprintf(b, sizeof b, "%llX", static_cast<unsigned long long>(v));
  std::string s(b);
  if (s.size() < static_cast<std::size_t>(digits))
    s.insert(0, static_cast<std::size_t>(digits) - s.size(), '0');
  return "0x" + s;
}

std::string object_id(std::uint16_t index, std::uint8_t sub) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04X:%02X", index, sub);
  return b;
}

std::string_view type_name(std::uint16_t t) noexcept {
  switch (t) {
    case 0x0001:
      return "BOOLEAN";
    case 0x0002:
      return "INTEGER8";
    case 0x0003:
      return "INTEGER16";
    case 0x0004:
      return "INTEGER32";
    case 0x0005:
      return "UNSIGNED8";
    case 0x0006:
      return "UNSIGNED16";
    case 0x0007:
      return "UNSIGNED32";
    case 0x0008:
      return "REAL32";
    case 0x0009:
      return "VISIBLE_STRING";
    default:
      return "another type";
  }
}

bool signed_type(std::uint16_t t) noexcept {
  return t == 0x0002 || t == 0x0003 || t == 0x0004 || (t >= 0x0010 && t <= 0x0015);
}

/// A number of a signed type as the type reads it: files write INTEGER8 −3 as -3 or as
/// 0xFD (EPOS2), both −3 here.
std::int64_t typed(std::int64_t n, const EdsEntry& e) noexcept {
  const std::size_t bytes = e.size_bytes();
  if (!signed_type(e.data_type) || bytes == 0 || bytes >= 8) return n;
  const std::int64_t span = std::int64_t{1} << (8 * bytes);
  return n >= span / 2 && n < span ? n - span : n;
}

/// The value a step sends, as the entry's type reads it.
std::int64_t step_value(const SdoStep& s, const EdsEntry& e) noexcept {
  const std::uint64_t mask = s.size >= 4 ? 0xFFFF'FFFFULL : (1ULL << (8 * s.size)) - 1;
  return typed(static_cast<std::int64_t>(s.value & mask), e);
}

std::string name_of(const EdsDevice& eds, std::uint16_t index, std::uint8_t sub) {
  if (const EdsEntry* e = eds.find(index, sub); e != nullptr && !e->name.empty()) return e->name;
  return std::string(object_name(index, sub));
}

bool mapping_object(std::uint16_t index) noexcept {
  return (index >= 0x1600 && index <= 0x17FF) || (index >= 0x1A00 && index <= 0x1BFF);
}

// The value as hex and, where the dictionary types it, as its type reads it (−4, not 0xFC).
std::string value_text(const SdoStep& s, const EdsEntry* e) {
  const std::string h = hex(s.value, 2 * s.size);
  if (e == nullptr || e->size_bytes() == 0 || mapping_object(s.index)) return h;
  const std::int64_t v = step_value(s, *e);
  return v >= 0 && v < 10 ? h : h + " (" + std::to_string(v) + ")";
}

std::string action(const SdoStep& s, const EdsEntry* e) {
  switch (s.kind) {
    case SdoStep::Kind::kWrite:
      return "write " + object_id(s.index, s.sub) + " = " + value_text(s, e);
    case SdoStep::Kind::kVerify:
      return "read back " + object_id(s.index, s.sub) + " = " + value_text(s, e);
    case SdoStep::Kind::kRead:
      return "read " + object_id(s.index, s.sub);
    case SdoStep::Kind::kReadText:
      return "read text " + object_id(s.index, s.sub);
    case SdoStep::Kind::kModify:
      return "read, set " + hex(s.value, 8) + " (keep " + hex(s.keep, 8) + "), write " +
             object_id(s.index, s.sub);
    case SdoStep::Kind::kCheck:
      return "check";
    case SdoStep::Kind::kJump:
      return "jump";
  }
  return "?";
}

/// What the dictionary says the device would do with one SDO step.
struct Outcome {
  enum class Kind : std::uint8_t { kOk, kAbsent, kRefused } kind = Kind::kOk;
  std::string what;  ///< why (refused, absent) or what the EDS holds (ok)
  std::string fix;   ///< for a refusal
};

class Walker {
 public:
  explicit Walker(const PlanCheckInput& in) : in_(in), eds_(*in.eds), plan_(*in.plan) {}

  PlanReport run() {
    check_identity();
    const std::size_t n = plan_.step_count();
    reached_.assign(n, false);
    walk(0, "");
    // The branches the device's answers decide at start-up (a refusal the EDS does not
    // foresee, a driver's check of what was read): each walked as an alternative until it
    // rejoins steps already walked, so that every step a start-up can run is held against
    // the dictionary. A branch the EDS rules out (its fall-through after a refusal the
    // EDS foresees) stays "not reached".
    for (bool grew = true; grew;) {
      grew = false;
      // target → the steps that lead there: refused, or a check that branches
      std::map<std::size_t, std::pair<std::vector<std::size_t>, std::vector<std::size_t>>> entries;
      for (std::size_t k = 0; k < n; ++k) {
        const SdoStep& s = plan_.step_at(k);
        if (!reached_[k] || s.kind == SdoStep::Kind::kJump || s.target >= n || reached_[s.target])
          continue;
        auto& [refused, checks] = entries[s.target];
        (s.kind == SdoStep::Kind::kCheck ? checks : refused).push_back(k);
      }
      for (const auto& [target, from] : entries) {
        if (reached_[target]) continue;
        walk(target, entry_text(from.first, from.second));
        grew = true;
      }
    }
    for (std::size_t k = 0; k < n; ++k) {
      if (reached_[k]) continue;
      const SdoStep& s = plan_.step_at(k);
      lines_[k] = {k, StepVerdict::kNotReached,
                   head(k, s) + ": not reached (the EDS says the device refuses the step before)"};
    }
    for (auto& [k, r] : lines_) report_.steps.push_back(std::move(r));
    return std::move(report_);
  }

 private:
  // "if the driver's check at step 9 branches here or the device refuses steps 13-16".
  static std::string entry_text(const std::vector<std::size_t>& refused,
                                const std::vector<std::size_t>& checks) {
    const auto steps = [](const std::vector<std::size_t>& ks) {
      std::string out;
      for (std::size_t a = 0; a < ks.size();) {
        std::size_t b = a;
        while (b + 1 < ks.size() && ks[b + 1] == ks[b] + 1) ++b;
        out += (out.empty() ? "" : ", ") + std::to_string(ks[a] + 1) +
               (b > a ? "-" + std::to_string(ks[b] + 1) : "");
        a = b + 1;
      }
      return (ks.size() > 1 ? "steps " : "step ") + out;
    };
    std::string out = "if ";
    if (!checks.empty()) out += "the driver's check at " + steps(checks) + " branches here";
    if (!checks.empty() && !refused.empty()) out += " or ";
    if (!refused.empty()) out += "the device refuses " + steps(refused);
    return out;
  }

  std::string head(std::size_t k, const SdoStep& s) const {
    std::string h = "step " + std::to_string(k + 1) + ": " + action(s, eds_.find(s.index, s.sub));
    if (s.kind != SdoStep::Kind::kCheck && s.kind != SdoStep::Kind::kJump) {
      const std::string name = name_of(eds_, s.index, s.sub);
      if (!name.empty()) h += " " + name;
    }
    return h;
  }

  const ObjectKey* key_of(std::uint16_t index, std::uint8_t sub) const {
    for (const ObjectKey& k : in_.keys)
      if (k.index == index && k.sub == sub) return &k;
    return nullptr;
  }

  std::string key_path(const ObjectKey& k) const {
    if (in_.params_path.empty() || k.key.rfind("loop.", 0) == 0) return k.key;
    return in_.params_path + "." + k.key;
  }

  void error(const std::string& object, const std::string& why, const std::string& fix) {
    report_.errors.push_back((in_.params_path.empty() ? "" : in_.params_path + ": ") + in_.label +
                             ": " + object + ": " + why + "; fix: " + fix);
  }

  // The identity the EDS states: a file of another profile or another vendor's device
  // is the wrong file (or the wrong device), whatever the plan.
  void check_identity() {
    const EdsEntry* type = eds_.find(od301::kDeviceType, 0);
    if (in_.profile != 0 && type != nullptr && type->value()) {
      const auto profile = static_cast<std::uint16_t>(type->value()->number & 0xFFFF);
      // 0: a profile template's or a file that does not say (kacanopen's generic 406.eds).
      if (profile != 0 && profile != in_.profile)
        error(object_id(od301::kDeviceType, 0) + " device type",
              "the EDS (" + eds_.file + ") is of a CiA " + std::to_string(profile) +
                  " device, the driver needs CiA " + std::to_string(in_.profile),
              "eds: this device's own file");
    }
    const auto compare = [&](const std::optional<std::uint32_t>& want,
                             const std::optional<std::uint32_t>& has, std::uint8_t sub,
                             const char* key, const char* field) {
      if (!want || !has || *want == *has) return;
      error(
          object_id(od301::kIdentity, sub) + " " + std::string(object_name(od301::kIdentity, sub)),
          std::string("the config expects ") + hex(*want, 8) + ", the EDS's " + field + " is " +
              hex(*has, 8),
          "eds: the file of the device the config expects, or " + std::string(key) + ": " +
              hex(*has, 8) + " if this is the device");
    };
    compare(in_.identity.vendor_id, eds_.vendor_number, 1, "vendor_id", "VendorNumber");
    compare(in_.identity.product_code, eds_.product_number, 2, "product_code", "ProductNumber");
  }

  Outcome absent(const SdoStep& s) const {
    Outcome o{Outcome::Kind::kAbsent, "not in the EDS", ""};
    const ObjectKey* k = key_of(s.index, s.sub);
    if (s.optional) {
      o.what += ": skipped, as the start-up skips an optional object the device lacks";
      if (k != nullptr && !k->absent.empty()) o.what += " (" + k->absent + ")";
      return o;
    }
    o.kind = Outcome::Kind::kRefused;
    o.what = "not in the device's dictionary (the device would abort 0x06020000 or 0x06090011)";
    o.fix = k != nullptr && !k->absent.empty()
                ? k->absent
                : "a device whose dictionary has " + object_id(s.index, s.sub) +
                      ", or check that `eds` is this device's own file";
    return o;
  }

  static Outcome refused(std::string what, std::string fix) {
    return {Outcome::Kind::kRefused, std::move(what), std::move(fix)};
  }

  Outcome range(const SdoStep& s, const EdsEntry& e) const {
    const std::int64_t v = step_value(s, e);
    const bool has_lo = e.low_limit.has_value(), has_hi = e.high_limit.has_value();
    const std::int64_t lo = has_lo ? typed(e.low_limit->for_node(plan_.node()), e) : 0;
    const std::int64_t hi = has_hi ? typed(e.high_limit->for_node(plan_.node()), e) : 0;
    if ((!has_lo || v >= lo) && (!has_hi || v <= hi)) return {};
    const std::string bounds = has_lo && has_hi ? std::to_string(lo) + "…" + std::to_string(hi)
                               : has_lo         ? "at least " + std::to_string(lo)
                                                : "at most " + std::to_string(hi);
    const ObjectKey* k = key_of(s.index, s.sub);
    return refused("the start-up writes " + std::to_string(v) + ", the EDS's limits are " + bounds +
                       " (the device would abort 0x06090030)",
                   k != nullptr && !k->range_fix.empty() ? k->range_fix
                   : k != nullptr && !k->key.empty()
                       ? key_path(*k) + ": a value " + (has_lo && has_hi ? "within " : "") +
                             bounds + (k->absent.empty() ? "" : " (or " + k->absent + ")")
                       : std::string("a value ") + (has_lo && has_hi ? "within " : "") + bounds);
  }

  // A CiA 402 drive's 0x6060: the mode written must be one 0x6502 says the drive offers.
  Outcome mode(const SdoStep& s) const {
    const auto m = static_cast<std::int8_t>(s.value & 0xFF);
    const EdsEntry* modes = eds_.find(0x6502, 0);
    if (m < 1 || m > 10) return {};
    if (modes == nullptr || !modes->value())
      return {Outcome::Kind::kOk,
              std::string(modes == nullptr ? "no 0x6502 in the EDS" : "0x6502 has no default") +
                  ": whether the drive offers mode " + std::to_string(m) +
                  " shows at start-up (0x6061)",
              ""};
    const auto offered = static_cast<std::uint32_t>(modes->value()->number);
    if ((offered >> (m - 1)) & 1U) return {};
    return refused("the start-up sets mode " + std::to_string(m) + ", and the EDS's 0x6502 (" +
                       hex(offered, 8) + ") does not offer it (bit " + std::to_string(m - 1) +
                       " clear)",
                   "a drive whose 0x6502 offers mode " + std::to_string(m) +
                       ", or check that `eds` is this drive's own file");
  }

  // A mapping word: the object it maps exists, is mappable, and has the bits mapped.
  Outcome mapping_word(const SdoStep& s) const {
    const auto comm = static_cast<std::uint16_t>(s.index - 0x200);
    if (eds_.find(comm, 1) == nullptr)
      return refused("the PDO's communication object " + object_id(comm, 1) + " is not in the EDS",
                     "a device with this PDO, or check that `eds` is this device's own file");
    if (s.sub == 0) return {};
    const auto index = static_cast<std::uint16_t>(s.value >> 16);
    const auto sub = static_cast<std::uint8_t>((s.value >> 8) & 0xFF);
    const unsigned bits = s.value & 0xFF;
    const std::string mapped = object_id(index, sub) + " " + name_of(eds_, index, sub);
    const EdsEntry* e = eds_.find(index, sub);
    if (e == nullptr)
      return refused("maps " + mapped + ", which the EDS lacks (abort 0x06020000)",
                     "a device that has " + object_id(index, sub));
    if (!e->pdo_mapping)
      return refused("maps " + mapped +
                         ", which the EDS says is not PDO-mappable (PDOMapping=0; "
                         "abort 0x06040041)",
                     "a device that maps " + object_id(index, sub));
    if (e->size_bytes() != 0 && e->size_bytes() * 8 != bits)
      return refused("maps " + std::to_string(bits) + " bits of " + mapped + ", the EDS types it " +
                         std::string(type_name(e->data_type)) + " (" +
                         std::to_string(e->size_bytes() * 8) + " bits)",
                     "the mapping must take " + object_id(index, sub) + " as " +
                         std::to_string(e->size_bytes() * 8) + " bits: a device whose entry is " +
                         std::to_string(bits) + " bits");
    return {Outcome::Kind::kOk, "maps " + mapped + " (" + std::to_string(bits) + " bits)", ""};
  }

  Outcome evaluate(const SdoStep& s) const {
    const EdsEntry* e = eds_.find(s.index, s.sub);
    if (e == nullptr) return absent(s);
    const bool reads = s.kind != SdoStep::Kind::kWrite;
    const bool writes = s.kind == SdoStep::Kind::kWrite || s.kind == SdoStep::Kind::kModify;
    if (reads && !e->readable())
      return refused("the EDS says AccessType=" + e->access + " (abort 0x06010001)",
                     "check that `eds` is this device's own file");
    if (writes && !e->writable())
      return refused("the EDS says AccessType=" + e->access + " (abort 0x06010002)",
                     "check that `eds` is this device's own file");
    if (writes && e->size_bytes() != 0 && e->size_bytes() != s.size)
      return refused("the start-up sends " + std::to_string(s.size) + " bytes, the EDS types it " +
                         std::string(type_name(e->data_type)) + " (" +
                         std::to_string(e->size_bytes()) + " bytes; abort 0x06070010)",
                     "a device whose " + object_id(s.index, s.sub) + " is " +
                         std::to_string(s.size) + " bytes");
    if (s.kind == SdoStep::Kind::kWrite) {
      if (Outcome o = range(s, *e); o.kind != Outcome::Kind::kOk) return o;
      if (in_.profile == od301::kProfileDrive && s.index == 0x6060) return mode(s);
      if (mapping_object(s.index)) return mapping_word(s);
    }
    Outcome ok;
    if (s.kind == SdoStep::Kind::kRead && e->value())
      ok.what = "EDS value " + std::to_string(typed(e->value()->for_node(plan_.node()), *e));
    return ok;
  }

  // Walks from `k` until a step already walked; `alternative` says what leads there ("":
  // the path the EDS predicts).
  void walk(std::size_t k, const std::string& alternative) {
    const std::size_t n = plan_.step_count();
    while (k < n && !reached_[k]) {
      reached_[k] = true;
      k = alternative.empty() ? visit(k) : visit_alternative(k, alternative);
    }
  }

  // One step, as the start-up would run it; returns the next step.
  std::size_t visit(std::size_t k) {
    const SdoStep& s = plan_.step_at(k);
    const std::string h = head(k, s);
    if (s.kind == SdoStep::Kind::kJump) {
      lines_[k] = {k, StepVerdict::kUnchecked, h + " to step " + std::to_string(s.target + 1)};
      return s.target;
    }
    if (s.kind == SdoStep::Kind::kCheck) {
      lines_[k] = {k, StepVerdict::kUnchecked,
                   h + " (tag " + std::to_string(s.slot) +
                       "): the driver judges what was read, at start-up"};
      return k + 1;
    }
    const Outcome o = evaluate(s);
    if (o.kind == Outcome::Kind::kOk) {
      if (mapping_object(s.index) && s.kind == SdoStep::Kind::kWrite && s.sub == 0 && s.value == 0)
        cleared_.push_back(s.index);
      lines_[k] = {k, StepVerdict::kOk, h + ": ok" + (o.what.empty() ? "" : " (" + o.what + ")")};
      return k + 1;
    }
    if (o.kind == Outcome::Kind::kAbsent) {
      ++report_.notes;
      lines_[k] = {k, StepVerdict::kNote, h + ": note: " + o.what};
      return k + 1;
    }
    if (s.target != SdoStep::kNoBranch && !empty_mapping_after(s)) {
      ++report_.notes;
      lines_[k] = {k, StepVerdict::kNote,
                   h + ": note: " + o.what + ": the start-up takes its branch to step " +
                       std::to_string(s.target + 1) + branch_meaning(s)};
      return s.target;
    }
    std::string why = o.what;
    if (s.target != SdoStep::kNoBranch)
      why +=
          "; the mapping is cleared by then, so the start-up would read back an empty mapping "
          "and fail";
    lines_[k] = {k, StepVerdict::kError, h + ": ERROR: " + why + "; fix: " + o.fix};
    error("step " + std::to_string(k + 1) + " " + object_id(s.index, s.sub) + " " +
              name_of(eds_, s.index, s.sub),
          why, o.fix);
    return k + 1;
  }

  // A step on a branch the device's answers decide: held against the dictionary as the
  // main path is, but what it finds is told, not an error — the start-up comes here only
  // when the device answers otherwise than its EDS says.
  std::size_t visit_alternative(std::size_t k, const std::string& when) {
    const SdoStep& s = plan_.step_at(k);
    const std::string h = head(k, s) + ": alternative (" + when + "): ";
    std::size_t next = k + 1;
    std::string what;
    if (s.kind == SdoStep::Kind::kJump) {
      what = "to step " + std::to_string(s.target + 1);
      next = s.target;
    } else if (s.kind == SdoStep::Kind::kCheck) {
      what = "the driver judges what was read (tag " + std::to_string(s.slot) + ")";
    } else if (const Outcome o = evaluate(s); o.kind == Outcome::Kind::kOk) {
      what = "ok" + (o.what.empty() ? "" : " (" + o.what + ")");
    } else if (o.kind == Outcome::Kind::kAbsent) {
      what = o.what;
    } else if (s.target != SdoStep::kNoBranch) {
      what = "the device would refuse it (" + o.what + "): its branch to step " +
             std::to_string(s.target + 1);
      next = s.target;
    } else {
      what = "the device would refuse it (" + o.what +
             "): the start-up would fail here; fix: " + o.fix;
      next = plan_.step_count();
    }
    lines_[k] = {k, StepVerdict::kAlternative, h + what};
    return next;
  }

  // A branch from a mapping entry that lands on the read-back of the device's own
  // mapping after the start-up cleared it: no fallback, the start-up would fail there.
  bool empty_mapping_after(const SdoStep& s) const {
    if (!mapping_object(s.index) || s.kind != SdoStep::Kind::kWrite) return false;
    if (std::find(cleared_.begin(), cleared_.end(), s.index) == cleared_.end()) return false;
    const SdoStep& t = plan_.step_at(s.target);
    return t.kind == SdoStep::Kind::kRead && t.index == s.index;
  }

  std::string branch_meaning(const SdoStep& s) const {
    const SdoStep& t = plan_.step_at(s.target);
    if (t.kind == SdoStep::Kind::kRead && mapping_object(t.index))
      return " (the device's own mapping of " + object_id(t.index, 0) + " is read back and judged)";
    if (t.kind == SdoStep::Kind::kWrite && t.index == s.index) return " (a smaller mapping)";
    return "";
  }

  const PlanCheckInput& in_;
  const EdsDevice& eds_;
  const NodeStartup& plan_;
  PlanReport report_;
  std::vector<bool> reached_;
  std::map<std::size_t, StepReport> lines_;
  std::vector<std::uint16_t> cleared_;  // mappings whose count 0 went in (the main path)
};

class SilentTransport final : public can::Transport {
 public:
  can::SendResult send(const can::CanFrame&) noexcept override { return can::SendResult::kDown; }
  bool receive(can::TimedFrame&) noexcept override { return false; }
  void set_filters(std::span<const can::CanFilter>) override {}
  [[nodiscard]] can::TransportCounters counters() const noexcept override { return {}; }
  [[nodiscard]] bool fd_capable() const noexcept override { return false; }
  [[nodiscard]] std::string_view name() const noexcept override { return "offline"; }
};

}  // namespace

PlanReport check_plan(const PlanCheckInput& in) { return Walker(in).run(); }

std::unique_ptr<can::Transport> silent_transport() { return std::make_unique<SilentTransport>(); }

}  // namespace rtms::drivers::canopen
