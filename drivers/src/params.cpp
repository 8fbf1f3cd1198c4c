#include "rtms/drivers/params.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>

namespace rtms::drivers {

void Params::set(const std::string& key, std::vector<std::string> values, std::string where) {
  entries_[key] = Entry{std::move(values), std::move(where), false};
}

const Params::Entry* Params::find(const std::string& key) const {
  const auto it = entries_.find(key);
  if (it == entries_.end()) return nullptr;
  it->second.used = true;
  return &it->second;
}

std::string Params::describe(const std::string& key) const {
  std::string full = path_.empty() ? key : path_ + "." + key;
  const auto it = entries_.find(key);
  if (it != entries_.end() && !it->second.where.empty()) return it->second.where + ": " + full;
  return full;
}

void Params::fail(const std::string& key, const Entry* e, const std::string& expected) const {
  std::ostringstream m;
  m << describe(key);
  if (e != nullptr) {
    m << " = ";
    for (std::size_t i = 0; i < e->values.size(); ++i)
      m << (i ? ", " : "") << "'" << e->values[i] << "'";
  }
  m << ": expected " << expected;
  throw ParamError(m.str());
}

double Params::parse_number(const std::string& key, const Entry& e, const std::string& text,
                            double lo, double hi) const {
  double v = 0.0;
  const char* first = text.data();
  const char* last = first + text.size();
  if (first != last && *first == '+') ++first;
  const auto [ptr, ec] = std::from_chars(first, last, v);
  std::ostringstream range;
  range << "a number within " << lo << " … " << hi;
  if (ec != std::errc() || ptr != last || first == last || !std::isfinite(v) || v < lo || v > hi)
    fail(key, &e, range.str());
  return v;
}

double Params::number(const std::string& key, double fallback, double lo, double hi) const {
  const Entry* e = find(key);
  if (e == nullptr) return fallback;
  if (e->values.size() != 1) fail(key, e, "one number");
  return parse_number(key, *e, e->values[0], lo, hi);
}

double Params::required_number(const std::string& key, double lo, double hi) const {
  if (find(key) == nullptr) fail(key, nullptr, "a number (this parameter is required)");
  return number(key, 0.0, lo, hi);
}

long Params::parse_integer(const std::string& key, const Entry& e, const std::string& t, long lo,
                           long hi) const {
  std::ostringstream range;
  range << "an integer within " << lo << " … " << hi << " (decimal or 0x hex)";
  const bool hex = t.rfind("0x", 0) == 0 || t.rfind("0X", 0) == 0;
  const char* begin = t.data() + (hex ? 2 : 0);
  const char* end = t.data() + t.size();
  long v = 0;
  const auto r = std::from_chars(begin, end, v, hex ? 16 : 10);
  if (begin == end || r.ec != std::errc() || r.ptr != end || v < lo || v > hi)
    fail(key, &e, range.str());
  return v;
}

long Params::integer(const std::string& key, long fallback, long lo, long hi) const {
  const Entry* e = find(key);
  if (e == nullptr) return fallback;
  if (e->values.size() != 1) {
    std::ostringstream range;
    range << "an integer within " << lo << " … " << hi << " (decimal or 0x hex)";
    fail(key, e, range.str());
  }
  return parse_integer(key, *e, e->values[0], lo, hi);
}

std::vector<long> Params::integer_list(const std::string& key, long lo, long hi) const {
  const Entry* e = find(key);
  if (e == nullptr) return {};
  std::ostringstream expected;
  expected << "one or more integers within " << lo << " … " << hi << " (decimal or 0x hex)";
  if (e->values.empty()) fail(key, e, expected.str());
  std::vector<long> out;
  out.reserve(e->values.size());
  for (const auto& t : e->values) out.push_back(parse_integer(key, *e, t, lo, hi));
  return out;
}

bool Params::flag(const std::string& key, bool fallback) const {
  const Entry* e = find(key);
  if (e == nullptr) return fallback;
  if (e->values.size() == 1) {
    const std::string& t = e->values[0];
    if (t == "true" || t == "yes" || t == "on") return true;
    if (t == "false" || t == "no" || t == "off") return false;
  }
  fail(key, e, "true or false");
}

std::string Params::text(const std::string& key, const std::string& fallback) const {
  const Entry* e = find(key);
  if (e == nullptr) return fallback;
  if (e->values.size() != 1 || e->values[0].empty()) fail(key, e, "one non-empty string");
  return e->values[0];
}

std::string Params::required_text(const std::string& key) const {
  if (find(key) == nullptr) fail(key, nullptr, "a string (this parameter is required)");
  return text(key, {});
}

std::vector<std::string> Params::texts(const std::string& key, std::size_t count,
                                       const std::string& fallback) const {
  const Entry* e = find(key);
  if (e == nullptr) return std::vector<std::string>(count, fallback);
  const auto empty = [](const std::string& t) { return t.empty(); };
  if ((e->values.size() != 1 && e->values.size() != count) ||
      std::any_of(e->values.begin(), e->values.end(), empty))
    fail(key, e, "one non-empty string, or a list of " + std::to_string(count));
  if (e->values.size() == 1) return std::vector<std::string>(count, e->values[0]);
  return e->values;
}

std::string Params::choice(const std::string& key, const std::string& fallback,
                           const std::vector<std::string>& choices) const {
  const std::string v = text(key, fallback);
  for (const auto& c : choices)
    if (v == c) return v;
  std::string expected = "one of";
  for (const auto& c : choices) expected += " " + c;
  fail(key, find(key), expected);
}

std::vector<double> Params::numbers(const std::string& key, std::size_t count,
                                    const std::vector<double>& fallback, double lo,
                                    double hi) const {
  const Entry* e = find(key);
  if (e == nullptr) return fallback;
  std::ostringstream expected;
  expected << count << " numbers within " << lo << " … " << hi;
  if (e->values.size() != count) fail(key, e, expected.str());
  std::vector<double> out;
  out.reserve(count);
  for (const auto& t : e->values) out.push_back(parse_number(key, *e, t, lo, hi));
  return out;
}

std::vector<double> Params::number_list(const std::string& key, double lo, double hi) const {
  const Entry* e = find(key);
  if (e == nullptr) return {};
  std::ostringstream expected;
  expected << "one or more numbers within " << lo << " … " << hi;
  if (e->values.empty()) fail(key, e, expected.str());
  std::vector<double> out;
  out.reserve(e->values.size());
  for (const auto& t : e->values) out.push_back(parse_number(key, *e, t, lo, hi));
  return out;
}

std::vector<std::string> Params::texts(const std::string& key, std::size_t count) const {
  const Entry* e = find(key);
  if (e == nullptr) return {};
  if (e->values.size() == 1 && !e->values[0].empty())
    return std::vector<std::string>(count, e->values[0]);
  if (e->values.size() != count)
    fail(key, e, "one string, or a list of " + std::to_string(count) + " (null or \"\" for none)");
  return e->values;
}

std::size_t Params::records(const std::string& key) const {
  if (const Entry* e = find(key)) {
    if (!e->values.empty()) fail(key, e, "a list of maps, like [{field: value, ...}, ...]");
    return 0;
  }
  for (std::size_t i = 0;; ++i) {
    const std::string prefix = key + "." + std::to_string(i) + ".";
    const auto it = entries_.lower_bound(prefix);  // the first key at or after the prefix
    if (it == entries_.end() || it->first.compare(0, prefix.size(), prefix) != 0) return i;
  }
}

std::vector<std::pair<std::string, std::vector<std::string>>> Params::items() const {
  std::vector<std::pair<std::string, std::vector<std::string>>> out;
  for (const auto& [k, e] : entries_) out.emplace_back(k, e.values);
  return out;
}

std::vector<std::string> Params::unused() const {
  std::vector<std::string> out;
  for (const auto& [k, e] : entries_)
    if (!e.used) out.push_back(describe(k));
  return out;
}

}  // namespace rtms::drivers
