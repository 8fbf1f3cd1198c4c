#pragma once
// A driver's parameters: named values from the config file, with where each came from,
// read through typed getters that say exactly what was wrong. Set-up code only.
//
// The config layer fills a Params from the YAML node under `drivers.<role>.params`
// (scalars as one string, sequences as several), naming the file, line and column of
// each value; drivers read what they need and the config layer reports every key no
// driver read as unknown.

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace rtms::drivers {

/// A parameter is missing, malformed or out of range. what() names the key path, the
/// file position, the value and what was expected.
class ParamError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Params {
 public:
  Params() = default;
  /// `path` prefixes every message (e.g. "drivers.servo.params").
  explicit Params(std::string path) : path_(std::move(path)) {}

  void set(const std::string& key, std::vector<std::string> values, std::string where = {});
  void set(const std::string& key, const std::string& value, std::string where = {}) {
    set(key, std::vector<std::string>{value}, std::move(where));
  }

  [[nodiscard]] bool has(const std::string& key) const { return entries_.count(key) != 0; }

  /// A number within [lo, hi]; `fallback` when the key is absent.
  double number(const std::string& key, double fallback, double lo, double hi) const;
  /// A number that must be given.
  double required_number(const std::string& key, double lo, double hi) const;
  long integer(const std::string& key, long fallback, long lo, long hi) const;
  bool flag(const std::string& key, bool fallback) const;
  std::string text(const std::string& key, const std::string& fallback) const;
  std::string required_text(const std::string& key) const;
  /// One non-empty string for all `count` items, or exactly `count` of them (one per
  /// item); `fallback` for every item when the key is absent.
  std::vector<std::string> texts(const std::string& key, std::size_t count,
                                 const std::string& fallback) const;
  /// One of `choices`.
  std::string choice(const std::string& key, const std::string& fallback,
                     const std::vector<std::string>& choices) const;
  /// Exactly `count` numbers, each within [lo, hi]; `fallback` when absent.
  std::vector<double> numbers(const std::string& key, std::size_t count,
                              const std::vector<double>& fallback, double lo, double hi) const;

  /// One or more numbers, each within [lo, hi]; empty when absent.
  std::vector<double> number_list(const std::string& key, double lo, double hi) const;
  /// One or more integers (decimal or 0x hex, as integer()), each within [lo, hi]; empty
  /// when absent.
  std::vector<long> integer_list(const std::string& key, long lo, long hi) const;

  /// `count` strings, each may be empty (a list's null or "" item: "none for this one"),
  /// or one string that stands for all `count`; empty when absent.
  std::vector<std::string> texts(const std::string& key, std::size_t count) const;

  /// How many items the list of records `key` has. The config layer writes a list of maps
  /// as item i's fields "key.i.field"; items run 0, 1, … up to the first index with no
  /// field at all, each field read by its own getter. `key` itself is set only by an
  /// empty list (no items: how a --set clears a file's list) or by a value that is not a
  /// list of maps, which is refused.
  [[nodiscard]] std::size_t records(const std::string& key) const;

  /// Keys that were set but never read: unknown to the driver (typos, mostly).
  [[nodiscard]] std::vector<std::string> unused() const;
  /// "key (where)" for messages.
  [[nodiscard]] std::string describe(const std::string& key) const;
  [[nodiscard]] const std::string& path() const { return path_; }
  void set_path(std::string path) { path_ = std::move(path); }
  /// Every key and its values, in key order (for printing the effective config).
  [[nodiscard]] std::vector<std::pair<std::string, std::vector<std::string>>> items() const;

 private:
  struct Entry {
    std::vector<std::string> values;
    std::string where;
    mutable bool used = false;
  };
  const Entry* find(const std::string& key) const;
  [[noreturn]] void fail(const std::string& key, const Entry* e, const std::string& expected) const;
  long parse_integer(const std::string& key, const Entry& e, const std::string& text, long lo,
                     long hi) const;
  double parse_number(const std::string& key, const Entry& e, const std::string& text, double lo,
                      double hi) const;

  std::string path_;
  std::map<std::string, Entry> entries_;
};

}  // namespace rtms::drivers
