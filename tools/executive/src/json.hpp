#pragma once
// A flat JSON object writer for the summary lines (set-up/shutdown code only).

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <string>

namespace rtms::executive {

class Json {
 public:
  void num(const char* key, double v) {
    char b[40];
    if (std::isfinite(v))
      std::snprintf(b, sizeof b, "%.6g", v);
    else
      std::snprintf(b, sizeof b, "null");
    raw(key, b);
  }
  void num(const char* key, std::uint64_t v) { raw(key, std::to_string(v)); }
  void num(const char* key, std::int64_t v) { raw(key, std::to_string(v)); }
  void str(const char* key, const std::string& v) {
    std::string q(1, '"');
    for (char c : v) {
      if (c == '"' || c == '\\') q += '\\';
      if (static_cast<unsigned char>(c) >= 0x20) q += c;
    }
    q += '"';
    raw(key, q);
  }
  void raw(const char* key, const std::string& v) {
    // Appended piece by piece: GCC 12 misreports -Wrestrict on chained operator+.
    if (!body_.empty()) body_ += ',';
    body_ += '"';
    body_ += key;
    body_ += "\":";
    body_ += v;
  }
  [[nodiscard]] std::string str() const {
    std::string out(1, '{');
    out += body_;
    out += '}';
    return out;
  }

 private:
  std::string body_;
};

}  // namespace rtms::executive
