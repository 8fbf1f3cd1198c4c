#include "rtms/drivers/canopen/eds.hpp"

#include <ini.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

namespace rtms::drivers::canopen {

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

struct Key {
  std::string value;
  int line = 0;
};
struct Section {
  std::string name;                 // as written, for errors
  int line = 0;                     // its first key's line
  std::map<std::string, Key> keys;  // by lower-case key
};

/// What inih hands over, collected by lower-case section name, with line numbers: inih's
/// handler gets none, but it runs right after the reader returned the line it parsed.
struct Collector {
  const std::string* text = nullptr;
  std::size_t pos = 0;
  int line = 0;
  int too_long_line = 0;
  std::map<std::string, Section> sections;
};

char* read_line(char* str, int num, void* stream) {
  auto* c = static_cast<Collector*>(stream);
  const std::string& t = *c->text;
  if (c->pos >= t.size()) return nullptr;
  std::size_t end = t.find('\n', c->pos);
  end = end == std::string::npos ? t.size() : end + 1;
  ++c->line;
  std::size_t n = end - c->pos;
  if (n > static_cast<std::size_t>(num - 1)) {
    // inih would read the rest of the line as a line of its own: refuse it instead.
    if (c->too_long_line == 0) c->too_long_line = c->line;
    n = static_cast<std::size_t>(num - 1);
  }
  std::memcpy(str, t.data() + c->pos, n);
  str[n] = '\0';
  c->pos = end;
  return str;
}

int on_key(void* user, const char* section, const char* name, const char* value) {
  auto* c = static_cast<Collector*>(user);
  Section& s = c->sections[lower(section)];
  if (s.keys.empty() && s.line == 0) {
    s.name = section;
    s.line = c->line;
  }
  s.keys[lower(name)] = Key{trim(value), c->line};
  return 1;
}

class Reader {
 public:
  Reader(const std::string& file, std::map<std::string, Section> sections)
      : file_(file), sections_(std::move(sections)) {}

  EdsDevice read() {
    EdsDevice d;
    d.file = file_;
    read_device_info(d);
    for (const auto& [name, s] : sections_) read_section(d, name, s);
    return d;
  }

 private:
  [[noreturn]] void fail(const Section& s, const std::string& key, int line,
                         const std::string& what) const {
    throw EdsError(file_ + ":" + std::to_string(line) + ": [" + s.name + "]" +
                   (key.empty() ? "" : " " + key) + ": " + what);
  }

  const Key* key(const Section& s, const char* k) const {
    const auto it = s.keys.find(lower(k));
    return it == s.keys.end() ? nullptr : &it->second;
  }

  std::optional<EdsValue> number(const Section& s, const char* k, bool required) const {
    const Key* v = key(s, k);
    if (v == nullptr || v->value.empty()) {
      if (required) fail(s, k, s.line, "missing");
      return std::nullopt;
    }
    const auto n = parse_eds_value(v->value);
    if (!n) fail(s, k, v->line, "'" + v->value + "' is not a number");
    return n;
  }

  void read_device_info(EdsDevice& d) const {
    const auto it = sections_.find("deviceinfo");
    if (it == sections_.end()) return;
    const Section& s = it->second;
    if (const Key* v = key(s, "VendorName")) d.vendor_name = v->value;
    if (const Key* v = key(s, "ProductName")) d.product_name = v->value;
    if (const auto v = number(s, "VendorNumber", false))
      d.vendor_number = static_cast<std::uint32_t>(v->number);
    if (const auto v = number(s, "ProductNumber", false))
      d.product_number = static_cast<std::uint32_t>(v->number);
    if (const auto v = number(s, "NrOfRXPDO", false))
      d.rx_pdos = static_cast<std::uint16_t>(v->number);
    if (const auto v = number(s, "NrOfTXPDO", false))
      d.tx_pdos = static_cast<std::uint16_t>(v->number);
    for (const auto& [k, v] : s.keys) {
      if (k.rfind("baudrate_", 0) != 0) continue;
      const auto rate = parse_eds_value(k.substr(9));
      const auto on = parse_eds_value(v.value);
      if (!rate || !on) fail(s, k, v.line, "'" + v.value + "' is not 0 or 1");
      if (on->number != 0) d.baud_rates_kbit_s.insert(static_cast<std::uint32_t>(rate->number));
    }
  }

  static bool hex4(const std::string& s, std::size_t at) {
    if (s.size() < at + 4) return false;
    return std::all_of(s.begin() + static_cast<long>(at), s.begin() + static_cast<long>(at + 4),
                       [](char c) { return std::isxdigit(static_cast<unsigned char>(c)) != 0; });
  }

  void read_section(EdsDevice& d, const std::string& name, const Section& s) const {
    if (!hex4(name, 0)) return;  // [FileInfo], [Comments], [MandatoryObjects] …
    const auto index = static_cast<std::uint16_t>(std::stoul(name.substr(0, 4), nullptr, 16));
    if (name.size() == 4) {
      const auto type = number(s, "ObjectType", false);
      const std::int64_t object_type = type ? type->number : 7;
      if (object_type == 7) {
        add_entry(d, s, index, 0);
      } else if (key(s, "CompactSubObj") != nullptr) {
        add_compact(d, s, index);
      }
      return;
    }
    const std::string rest = name.substr(4);
    if (rest.rfind("sub", 0) != 0 || rest.size() == 3) return;  // [1018Value], [1018Name]
    const std::string sub = rest.substr(3);
    if (!std::all_of(sub.begin(), sub.end(),
                     [](char c) { return std::isxdigit(static_cast<unsigned char>(c)) != 0; }) ||
        sub.size() > 2)
      fail(s, "", s.line,
           "the sub-index '" + s.name.substr(s.name.size() - sub.size()) + "' is not a hex byte");
    add_entry(d, s, index, static_cast<std::uint8_t>(std::stoul(sub, nullptr, 16)));
  }

  static bool numeric(std::uint16_t type) noexcept {
    // The integers and BOOLEAN: DefaultValue, LowLimit and HighLimit are numbers. Reals,
    // strings and domains keep their text out of the numbers.
    return (type >= 0x0001 && type <= 0x0007) ||
           (type >= 0x0010 && type <= 0x001B && type != 0x0011);
  }

  EdsEntry entry_of(const Section& s, std::uint16_t index, std::uint8_t sub) const {
    EdsEntry e;
    e.index = index;
    e.sub = sub;
    e.line = s.line;
    if (const Key* v = key(s, "ParameterName")) e.name = v->value;
    e.data_type = static_cast<std::uint16_t>(number(s, "DataType", true)->number);
    const Key* access = key(s, "AccessType");
    if (access == nullptr || access->value.empty()) fail(s, "AccessType", s.line, "missing");
    e.access = lower(access->value);
    static const std::set<std::string> kAccess{"ro", "wo", "rw", "rwr", "rww", "const"};
    if (!kAccess.contains(e.access))
      fail(s, "AccessType", access->line,
           "'" + access->value + "' is not ro, wo, rw, rwr, rww or const");
    if (numeric(e.data_type)) {
      e.default_value = number(s, "DefaultValue", false);
      e.parameter_value = number(s, "ParameterValue", false);
      e.low_limit = number(s, "LowLimit", false);
      e.high_limit = number(s, "HighLimit", false);
    }
    if (const auto m = number(s, "PDOMapping", false)) e.pdo_mapping = m->number != 0;
    return e;
  }

  void add_entry(EdsDevice& d, const Section& s, std::uint16_t index, std::uint8_t sub) const {
    const EdsEntry e = entry_of(s, index, sub);
    d.entries[(static_cast<std::uint32_t>(index) << 8) | sub] = e;
  }

  /// CompactSubObj=N: the ARRAY's N entries share its DataType, AccessType and PDOMapping;
  /// sub 0 is their count, and [XXXXValue] may give each its own default.
  void add_compact(EdsDevice& d, const Section& s, std::uint16_t index) const {
    const auto n = number(s, "CompactSubObj", true)->number;
    if (n < 1 || n > 254) fail(s, "CompactSubObj", key(s, "CompactSubObj")->line, "must be 1…254");
    EdsEntry count;
    count.index = index;
    count.name = "number of entries";
    count.data_type = 0x0005;
    count.access = "ro";
    count.default_value = EdsValue{n, false};
    count.line = s.line;
    d.entries[static_cast<std::uint32_t>(index) << 8] = count;
    const auto values = sections_.find(lower(s.name) + "value");
    for (std::int64_t k = 1; k <= n; ++k) {
      EdsEntry e = entry_of(s, index, static_cast<std::uint8_t>(k));
      if (values != sections_.end()) {
        const auto v = values->second.keys.find(std::to_string(k));
        if (v != values->second.keys.end()) {
          const auto x = parse_eds_value(v->second.value);
          if (!x) fail(values->second, std::to_string(k), v->second.line, "not a number");
          e.default_value = x;
        }
      }
      d.entries[(static_cast<std::uint32_t>(index) << 8) | static_cast<std::uint32_t>(k)] = e;
    }
  }

  std::string file_;
  std::map<std::string, Section> sections_;
};

}  // namespace

std::size_t EdsEntry::size_bytes() const noexcept {
  switch (data_type) {
    case 0x0001:  // BOOLEAN
    case 0x0002:  // INTEGER8
    case 0x0005:  // UNSIGNED8
      return 1;
    case 0x0003:
    case 0x0006:
      return 2;
    case 0x0010:
    case 0x0016:
      return 3;
    case 0x0004:
    case 0x0007:
    case 0x0008:  // REAL32
      return 4;
    case 0x0012:
    case 0x0018:
      return 5;
    case 0x000C:  // TIME_OF_DAY
    case 0x000D:  // TIME_DIFFERENCE
    case 0x0013:
    case 0x0019:
      return 6;
    case 0x0014:
    case 0x001A:
      return 7;
    case 0x0011:  // REAL64
    case 0x0015:
    case 0x001B:
      return 8;
    default:
      return 0;
  }
}

const EdsEntry* EdsDevice::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  const auto it = entries.find((static_cast<std::uint32_t>(index) << 8) | sub);
  return it == entries.end() ? nullptr : &it->second;
}

bool EdsDevice::has_object(std::uint16_t index) const noexcept {
  const auto it = entries.lower_bound(static_cast<std::uint32_t>(index) << 8);
  return it != entries.end() && (it->first >> 8) == index;
}

std::optional<EdsValue> parse_eds_value(const std::string& text) {
  std::string t = lower(trim(text));
  EdsValue v;
  if (const auto at = t.find("$nodeid"); at != std::string::npos) {
    v.plus_node_id = true;
    t.erase(at, 7);
    t = trim(t);
    // What is left: "", "+0x180" or "0x180+".
    if (!t.empty() && t.front() == '+') t = trim(t.substr(1));
    if (!t.empty() && t.back() == '+') t = trim(t.substr(0, t.size() - 1));
    if (t.empty()) return v;
  }
  if (t.empty()) return std::nullopt;
  bool negative = false;
  std::size_t i = 0;
  if (t[0] == '-' || t[0] == '+') {
    negative = t[0] == '-';
    i = 1;
  }
  int base = 10;
  if (t.size() > i + 2 && t[i] == '0' && t[i + 1] == 'x') {
    base = 16;
    i += 2;
  } else if (t.size() > i + 1 && t[i] == '0') {
    base = 8;
    i += 1;
  }
  if (i >= t.size()) return std::nullopt;
  std::uint64_t n = 0;
  for (; i < t.size(); ++i) {
    const char c = t[i];
    int digit = -1;
    if (c >= '0' && c <= '9') digit = c - '0';
    if (c >= 'a' && c <= 'f') digit = c - 'a' + 10;
    if (digit < 0 || digit >= base) return std::nullopt;
    if (n > (UINT64_MAX - static_cast<std::uint64_t>(digit)) / static_cast<std::uint64_t>(base))
      return std::nullopt;
    n = n * static_cast<std::uint64_t>(base) + static_cast<std::uint64_t>(digit);
  }
  if (n > static_cast<std::uint64_t>(INT64_MAX)) return std::nullopt;
  v.number = negative ? -static_cast<std::int64_t>(n) : static_cast<std::int64_t>(n);
  return v;
}

EdsDevice parse_eds(const std::string& text, const std::string& name) {
  Collector c;
  c.text = &text;
  const int r = ini_parse_stream(read_line, &c, on_key, &c);
  if (c.too_long_line != 0)
    throw EdsError(name + ":" + std::to_string(c.too_long_line) + ": the line is longer than " +
                   std::to_string(INI_MAX_LINE - 1) + " characters");
  if (r > 0)
    throw EdsError(name + ":" + std::to_string(r) +
                   ": not an INI line (CiA 306: [section] or key=value)");
  if (r < 0) throw EdsError(name + ": the INI parser failed (" + std::to_string(r) + ")");
  return Reader(name, std::move(c.sections)).read();
}

EdsDevice read_eds(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw EdsError(path + ": cannot open the EDS file");
  std::ostringstream s;
  s << in.rdbuf();
  return parse_eds(s.str(), path);
}

}  // namespace rtms::drivers::canopen
