// Reading YAML through the schema, printing the effective config, writing the reference.
//
// `extends: PATH`, a top-level key of either program's config, names a base config; the
// file then holds only what differs from it:
//
//   # config/sim-fast.yaml
//   extends: sim.yaml        # relative to the folder of the file that says it
//   loop: {period_us: 500}   # every other key of sim.yaml stays as it is there
//
// - The effective document is the base's, deep-merged with this file's: mappings merge key
//   by key, recursively; a scalar or a list in this file replaces the base's value whole
//   (a list is never appended to; `key: ~` drops the base's mapping, the defaults come
//   back). `extends` itself is no config key: it is taken out before the schema reads.
// - A base may extend another, up to kMaxExtendsDepth (8) bases deep; a file extending
//   itself, directly or through others, is an error naming the chain. A missing base, an
//   `extends` that is not a path, or a base that is not YAML is an error naming the file.
// - `--set` overrides apply after the merge: they win over every file.
// - A driver's relative file parameters (the sim's model: hp3j.xml) resolve against the
//   folder of the file named on the command line, whichever file wrote them, not the
//   base's: config_dir is that folder. Keep a base and the files that extend it in one
//   folder (config/). net.key_file and telemetry.path stay relative to the working
//   directory, as without extends.
// - Every base is a complete config and is checked on its own first, as if it were the
//   file given; then the merged document is checked. Each error names the file, line and
//   column its value was written at: the base's for a value that came from the base, the
//   extending file's for one it wrote. A check across the keys of a section whose keys
//   came from several files names them all.

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>

#include "rtms/drivers/params.hpp"
#include "rtms/registry/registry.hpp"
#include "schema_visit.hpp"

namespace rtms::config {

ConfigErrors::ConfigErrors(std::vector<std::string> errors)
    : std::runtime_error([&] {
        std::string all;
        for (const auto& e : errors) all += (all.empty() ? "" : "\n") + e;
        return all;
      }()),
      errors_(std::move(errors)) {}

namespace {

std::string shortest(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string range_text(double lo, double hi) { return shortest(lo) + " … " + shortest(hi); }

std::string describe(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list of " + std::to_string(n.size());
  if (n.IsMap()) return "a mapping";
  return "nothing";
}

std::string position(const std::string& file, const YAML::Node& n) {
  const YAML::Mark mark = n.Mark();
  if (mark.line < 0) return file;
  return file + ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
}

/// The value under a scalar `key` of a mapping; an undefined node when there is none.
YAML::Node value_of(const YAML::Node& map, const std::string& key) {
  if (map.IsMap())
    for (auto it = map.begin(); it != map.end(); ++it)
      if (it->first.IsScalar() && it->first.Scalar() == key) return it->second;
  return YAML::Node(YAML::NodeType::Undefined);
}

/// Which file each node of a merged document was written in. yaml-cpp keeps a node's line
/// and column but not its file, and after `extends` one document holds the nodes of
/// several files. Node::is() is the only identity yaml-cpp offers, so lookups are linear:
/// they run on an error and once per driver parameter, over a few hundred nodes.
class Origins {
 public:
  /// What files_under() calls a node no file wrote (a --set value, a mapping --set made).
  inline static const std::string kSet = "--set";

  void add(const YAML::Node& root, const std::string& file) {
    files_.push_back(file);
    record(root, files_.size() - 1);
  }

  /// The file `n` was written in; `fallback` for a node no file wrote.
  const std::string& file_of(const YAML::Node& n, const std::string& fallback) const {
    for (const auto& [node, file] : nodes_)
      if (node.is(n)) return files_[file];
    return fallback;
  }

  /// Every file that wrote a node of n's subtree, in the order add() was given them.
  std::vector<std::string> files_under(const YAML::Node& n) const {
    std::set<std::string> found;
    collect(n, found);
    std::vector<std::string> out;
    for (const auto& f : files_)
      if (found.erase(f)) out.push_back(f);
    if (found.count(kSet)) out.emplace_back(kSet);
    return out;
  }

 private:
  void record(const YAML::Node& n, std::size_t file) {
    nodes_.emplace_back(n, file);
    if (n.IsMap()) {
      for (auto it = n.begin(); it != n.end(); ++it) {
        record(it->first, file);
        record(it->second, file);
      }
    } else if (n.IsSequence()) {
      for (const auto& item : n) record(item, file);
    }
  }

  void collect(const YAML::Node& n, std::set<std::string>& found) const {
    found.insert(file_of(n, kSet));
    if (n.IsMap()) {
      for (auto it = n.begin(); it != n.end(); ++it) {
        found.insert(file_of(it->first, kSet));
        collect(it->second, found);
      }
    } else if (n.IsSequence()) {
      for (const auto& item : n) collect(item, found);
    }
  }

  std::vector<std::string> files_;
  std::vector<std::pair<YAML::Node, std::size_t>> nodes_;
};

class YamlReader final : public Visitor {
 public:
  YamlReader(const YAML::Node& root, std::string file, const Origins& origins)
      : file_(std::move(file)), origins_(origins) {
    stack_.push_back({root, "", {}, root.IsMap()});
    if (!root.IsMap() && !root.IsNull())
      error(root, "", "the file must be a YAML mapping of sections");
  }

  void finish() { check_unknown(stack_.back()); }
  std::vector<std::string>& errors() { return errors_; }
  bool reading() const override { return true; }

  void begin(const char* key, const char*) override {
    Frame& top = stack_.back();
    top.seen.insert(key);
    YAML::Node child = lookup(key);
    const std::string path = join(top.path, key);
    if (child && !child.IsMap() && !child.IsNull()) {
      error(child, path, "expected a mapping of keys, got " + describe(child));
      stack_.push_back({YAML::Node(), path, {}, false});
      return;
    }
    stack_.push_back({child ? child : YAML::Node(), path, {}, child && child.IsMap()});
  }

  void end() override {
    check_unknown(stack_.back());
    stack_.pop_back();
  }

  bool number(const char* key, double& v, double lo, double hi, Doc) override {
    YAML::Node n = field(key);
    if (!n) return false;
    double x = 0;
    if (!scalar_number(n, x)) return wrong(n, key, "a number within " + range_text(lo, hi));
    if (!(x >= lo && x <= hi)) return wrong(n, key, "a number within " + range_text(lo, hi));
    v = x;
    return true;
  }

  bool integer(const char* key, std::int64_t& v, std::int64_t lo, std::int64_t hi, Doc) override {
    YAML::Node n = field(key);
    if (!n) return false;
    const std::string expected =
        "an integer within " + std::to_string(lo) + " … " + std::to_string(hi);
    if (!n.IsScalar()) return wrong(n, key, expected);
    const std::string& s = n.Scalar();
    std::int64_t x = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), x);
    if (ec != std::errc() || ptr != s.data() + s.size() || s.empty() || x < lo || x > hi)
      return wrong(n, key, expected);
    v = x;
    return true;
  }

  bool boolean(const char* key, bool& v, Doc) override {
    YAML::Node n = field(key);
    if (!n) return false;
    if (n.IsScalar() && (n.Scalar() == "true" || n.Scalar() == "false")) {
      v = n.Scalar() == "true";
      return true;
    }
    return wrong(n, key, "true or false");
  }

  bool text(const char* key, std::string& v, bool allow_empty, Doc) override {
    YAML::Node n = field(key);
    if (!n) return false;
    if (n.IsNull() && allow_empty) {
      v.clear();
      return true;
    }
    if (!n.IsScalar() || (!allow_empty && n.Scalar().empty())) return wrong(n, key, "a string");
    v = n.Scalar();
    return true;
  }

  bool choice(const char* key, std::string& v, const std::vector<std::string>& choices,
              Doc) override {
    YAML::Node n = field(key);
    if (!n) return false;
    std::string expected = "one of";
    for (const auto& c : choices) expected += " " + c;
    if (n.IsScalar())
      for (const auto& c : choices)
        if (n.Scalar() == c) {
          v = c;
          return true;
        }
    return wrong(n, key, expected);
  }

  bool numbers(const char* key, double* v, std::size_t count, double lo, double hi, Doc) override {
    YAML::Node n = field(key);
    if (!n) return false;
    const std::string expected =
        "a list of " + std::to_string(count) + " numbers, each within " + range_text(lo, hi);
    if (!n.IsSequence() || n.size() != count) return wrong(n, key, expected);
    std::vector<double> tmp(count);
    bool ok = true;
    for (std::size_t i = 0; i < count; ++i) {
      double x = 0;
      if (!scalar_number(n[i], x) || !(x >= lo && x <= hi)) {
        error(n[i], join(stack_.back().path, key) + "[" + std::to_string(i) + "]",
              "value " + describe(n[i]) + ": expected a number within " + range_text(lo, hi));
        ok = false;
      }
      tmp[i] = x;
    }
    if (!ok) return false;
    for (std::size_t i = 0; i < count; ++i) v[i] = tmp[i];
    return true;
  }

  bool texts(const char* key, std::vector<std::string>& v, Doc) override {
    YAML::Node n = field(key);
    if (!n) return false;
    if (!n.IsSequence()) return wrong(n, key, "a list of strings");
    std::vector<std::string> out;
    for (const auto& item : n) {
      if (!item.IsScalar()) return wrong(n, key, "a list of strings");
      out.push_back(item.Scalar());
    }
    v = std::move(out);
    return true;
  }

  bool params(const char* key, drivers::Params& p, Doc) override {
    const std::string path = join(stack_.back().path, key);
    p = drivers::Params(path);
    YAML::Node n = field(key);
    if (!n) return false;
    if (n.IsNull()) return true;
    if (!n.IsMap()) return wrong(n, key, "a mapping of the driver's parameters");
    flatten(n, "", p, path);
    return true;
  }

  void invalid(const std::string& message) override {
    const Frame& top = stack_.back();
    const std::string section = top.path.substr(top.path.rfind('.') + 1);
    const bool named = section.empty() || message.rfind(section, 0) == 0;
    const std::string text = named ? message : top.path + ": " + message;
    if (top.present)
      error(top.node, "", text + mixed_note(top.node));
    else
      errors_.push_back(file_ + ": " + text);
  }

 private:
  struct Frame {
    YAML::Node node;
    std::string path;
    std::set<std::string> seen;
    bool present;
  };

  static std::string join(const std::string& a, const std::string& b) {
    return a.empty() ? b : a + "." + b;
  }

  static bool scalar_number(const YAML::Node& n, double& x) {
    if (!n.IsScalar()) return false;
    const std::string& s = n.Scalar();
    const char* first = s.data();
    const char* last = first + s.size();
    if (first != last && *first == '+') ++first;
    const auto [ptr, ec] = std::from_chars(first, last, x);
    return ec == std::errc() && ptr == last && first != last && std::isfinite(x);
  }

  YAML::Node lookup(const char* key) {
    const Frame& top = stack_.back();
    if (!top.present) return YAML::Node(YAML::NodeType::Undefined);
    for (auto it = top.node.begin(); it != top.node.end(); ++it)
      if (it->first.IsScalar() && it->first.Scalar() == key) return it->second;
    return YAML::Node(YAML::NodeType::Undefined);
  }

  YAML::Node field(const char* key) {
    stack_.back().seen.insert(key);
    YAML::Node n = lookup(key);
    return n.IsDefined() ? n : YAML::Node(YAML::NodeType::Undefined);
  }

  bool wrong(const YAML::Node& n, const char* key, const std::string& expected) {
    error(n, join(stack_.back().path, key), "value " + describe(n) + ": expected " + expected);
    return false;
  }

  void error(const YAML::Node& n, const std::string& path, const std::string& message) {
    errors_.push_back(position(origins_.file_of(n, file_), n) + ": " +
                      (path.empty() ? "" : path + ": ") + message);
  }

  /// A check across a section's keys is reported at the section, whose position is in one
  /// file; when its keys came from several (`extends`, --set), the message names them all.
  std::string mixed_note(const YAML::Node& section) const {
    const std::vector<std::string> files = origins_.files_under(section);
    if (files.size() < 2) return "";
    std::string note = " (the section's keys come from ";
    for (std::size_t i = 0; i < files.size(); ++i)
      note += (i == 0 ? "" : i + 1 == files.size() ? " and " : ", ") + files[i];
    return note + ")";
  }

  void check_unknown(const Frame& f) {
    if (!f.present) return;
    for (auto it = f.node.begin(); it != f.node.end(); ++it) {
      const std::string k = it->first.IsScalar() ? it->first.Scalar() : "?";
      if (f.seen.count(k)) continue;
      std::string known;
      for (const auto& s : f.seen) known += (known.empty() ? "" : ", ") + s;
      error(it->first, join(f.path, k), "unknown key; known keys here: " + known);
    }
  }

  void flatten(const YAML::Node& n, const std::string& prefix, drivers::Params& p,
               const std::string& path) {
    for (auto it = n.begin(); it != n.end(); ++it) {
      const std::string k = prefix + it->first.Scalar();
      const YAML::Node val = it->second;
      const std::string where = position(origins_.file_of(val, file_), val);
      if (val.IsMap()) {
        flatten(val, k + ".", p, path);
      } else if (val.IsSequence() && val.size() > 0 && val[0].IsMap()) {
        // A list of records (e.g. a driver's extra SDO writes): item i's fields become
        // "key.i.field".
        std::size_t i = 0;
        for (const auto& item : val) {
          if (!item.IsMap()) {
            error(item, path + "." + k, "expected a list of maps, like its first item");
            break;
          }
          flatten(item, k + "." + std::to_string(i++) + ".", p, path);
        }
      } else if (val.IsSequence()) {
        std::vector<std::string> items;
        for (const auto& item : val) {
          // A null item is an empty one: "none for this one" (a node without an EDS).
          if (item.IsNull()) {
            items.emplace_back();
            continue;
          }
          if (!item.IsScalar()) {
            error(item, path + "." + k, "expected a list of scalars");
            break;
          }
          items.push_back(item.Scalar());
        }
        p.set(k, items, where);
      } else {
        p.set(k, val.IsNull() ? std::string() : val.Scalar(), where);
      }
    }
  }

  std::string file_;
  const Origins& origins_;
  std::vector<Frame> stack_;
  std::vector<std::string> errors_;
};

// Prints the config as YAML, each key with its unit and meaning as a comment.
class YamlWriter final : public Visitor {
 public:
  bool reading() const override { return false; }
  std::string str() const { return out_.str(); }
  void begin(const char* key, const char* text) override {
    line(std::string(key) + ":", text, "");
    ++depth_;
  }
  void end() override { --depth_; }
  bool number(const char* key, double& v, double, double, Doc d) override {
    return put(key, shortest(v), d);
  }
  bool integer(const char* key, std::int64_t& v, std::int64_t, std::int64_t, Doc d) override {
    return put(key, std::to_string(v), d);
  }
  bool boolean(const char* key, bool& v, Doc d) override {
    return put(key, v ? "true" : "false", d);
  }
  bool text(const char* key, std::string& v, bool, Doc d) override { return put(key, quote(v), d); }
  bool choice(const char* key, std::string& v, const std::vector<std::string>&, Doc d) override {
    return put(key, v, d);
  }
  bool numbers(const char* key, double* v, std::size_t n, double, double, Doc d) override {
    std::string s = "[";
    for (std::size_t i = 0; i < n; ++i) s += (i ? ", " : "") + shortest(v[i]);
    return put(key, s + "]", d);
  }
  bool texts(const char* key, std::vector<std::string>& v, Doc d) override {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + quote(v[i]);
    return put(key, s + "]", d);
  }
  bool params(const char* key, drivers::Params& p, Doc d) override {
    const auto items = p.items();
    if (items.empty()) return put(key, "{}", d);
    line(std::string(key) + ":", d.text, "");
    ++depth_;
    for (const auto& [k, values] : items) {
      std::string s;
      if (values.size() == 1) {
        s = quote(values[0]);
      } else {
        s = "[";
        for (std::size_t i = 0; i < values.size(); ++i) s += (i ? ", " : "") + quote(values[i]);
        s += "]";
      }
      line(k + ": " + s, "", "");
    }
    --depth_;
    return false;
  }
  void invalid(const std::string&) override {}

 private:
  static std::string quote(const std::string& s) {
    if (s.empty()) return "\"\"";
    const bool plain = s.find_first_of(":#{}[],&*!|>'\"%@`") == std::string::npos &&
                       s.front() != ' ' && s.back() != ' ' && s != "true" && s != "false" &&
                       s != "null";
    if (plain) return s;
    std::string q = "\"";
    for (char c : s) q += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
    return q + "\"";
  }
  bool put(const char* key, const std::string& value, Doc d) {
    line(std::string(key) + ": " + value, d.text, d.unit);
    return false;
  }
  void line(const std::string& body, const char* text, const char* unit) {
    std::string l(static_cast<std::size_t>(2 * depth_), ' ');
    l += body;
    const std::string comment = std::string(*unit ? std::string("[") + unit + "] " : "") + text;
    if (!comment.empty()) {
      if (l.size() < 44) l.resize(44, ' ');
      l += "  # " + comment;
    }
    out_ << l << "\n";
  }
  std::ostringstream out_;
  int depth_ = 0;
};

// Rows of the config reference (docs/config-reference.md, tools/gen-config-reference).
class ReferenceWriter final : public Visitor {
 public:
  bool reading() const override { return false; }
  std::string str() const { return out_.str(); }
  void begin(const char* key, const char*) override { path_.push_back(key); }
  void end() override { path_.pop_back(); }
  bool number(const char* key, double& v, double lo, double hi, Doc d) override {
    return row(key, d, shortest(v), range_text(lo, hi));
  }
  bool integer(const char* key, std::int64_t& v, std::int64_t lo, std::int64_t hi, Doc d) override {
    return row(key, d, std::to_string(v), std::to_string(lo) + " … " + std::to_string(hi));
  }
  bool boolean(const char* key, bool& v, Doc d) override {
    return row(key, d, v ? "true" : "false", "true, false");
  }
  bool text(const char* key, std::string& v, bool, Doc d) override {
    return row(key, d, v.empty() ? "\"\"" : v, "string");
  }
  bool choice(const char* key, std::string& v, const std::vector<std::string>& choices,
              Doc d) override {
    std::string c;
    for (const auto& s : choices) c += (c.empty() ? "" : ", ") + s;
    return row(key, d, v, c);
  }
  bool numbers(const char* key, double* v, std::size_t n, double lo, double hi, Doc d) override {
    std::string s = "[";
    for (std::size_t i = 0; i < n; ++i) s += (i ? ", " : "") + shortest(v[i]);
    return row(key, d, s + "]", std::to_string(n) + " × " + range_text(lo, hi));
  }
  bool texts(const char* key, std::vector<std::string>& v, Doc d) override {
    return row(key, d, v.empty() ? "[]" : "…", "list of strings");
  }
  bool params(const char* key, drivers::Params&, Doc d) override {
    return row(key, d, "{}", "see the driver");
  }
  void invalid(const std::string&) override {}

 private:
  bool row(const char* key, Doc d, const std::string& def, const std::string& range) {
    std::string p;
    for (const auto& s : path_) p += s + ".";
    out_ << "| `" << p << key << "` | " << cell(d.unit) << " | " << cell(def) << " | "
         << cell(range) << " | " << cell(d.text) << " |\n";
    return false;
  }
  /// A '|' inside a Markdown table cell ends the cell unless escaped ("|det J|").
  static std::string cell(const std::string& text) {
    std::string out;
    for (char c : text) {
      if (c == '|') out += '\\';
      out += c;
    }
    return out;
  }
  std::vector<std::string> path_;
  std::ostringstream out_;
};

// Applies "a.b.c=value" onto the document; the value is parsed as YAML.
void apply_override(YAML::Node& root, const std::string& item, std::vector<std::string>& errors) {
  const std::size_t eq = item.find('=');
  if (eq == std::string::npos || eq == 0) {
    errors.push_back("--set '" + item + "': expected key.path=value");
    return;
  }
  const std::string key = item.substr(0, eq);
  YAML::Node value;
  try {
    value = YAML::Load(item.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    errors.push_back("--set '" + item + "': the value is not valid YAML: " + e.msg);
    return;
  }
  if (!root.IsMap()) root = YAML::Node(YAML::NodeType::Map);
  std::vector<YAML::Node> chain{root};
  std::size_t start = 0;
  for (;;) {
    const std::size_t dot = key.find('.', start);
    const std::string part =
        key.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (part.empty()) {
      errors.push_back("--set '" + item + "': empty key component");
      return;
    }
    // The file's node is removed, not assigned to: yaml-cpp's assignment rewrites the node
    // in place, and Origins would then name the file for the --set value.
    YAML::Node parent = chain.back();
    if (dot == std::string::npos) {
      parent.remove(part);
      parent[part] = value;
      return;
    }
    if (!parent[part].IsMap()) {
      parent.remove(part);
      parent[part] = YAML::Node(YAML::NodeType::Map);
    }
    chain.push_back(parent[part]);
    start = dot + 1;
  }
}

/// How many bases one config may stack (`extends` followed 8 times): more than any real
/// layering (sim, a site, a bench) needs, few enough that a longer chain reads as a mistake.
constexpr std::size_t kMaxExtendsDepth = 8;

/// One file of an `extends` chain.
struct Layer {
  std::string file;  ///< as messages name it: the path given, or the base's resolved path
  YAML::Node root;   ///< its document without `extends`; merge_under() fills in its bases
};

/// `extended_by` is the file whose `extends` named this one ("" for the file given).
YAML::Node read_document(const std::string& path, const std::string& extended_by) {
  const std::string note = extended_by.empty() ? "" : " (extended by " + extended_by + ")";
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::ParserException& e) {
    throw ConfigErrors({path + ":" + std::to_string(e.mark.line + 1) + ":" +
                        std::to_string(e.mark.column + 1) + ": YAML syntax error: " + e.msg +
                        note});
  } catch (const YAML::Exception& e) {
    throw ConfigErrors({path + ": cannot read: " + e.what() + note});
  }
}

/// The file given, then each base its `extends` names, then the base's base, ….
std::vector<Layer> read_chain(const std::string& path) {
  namespace fs = std::filesystem;
  std::vector<Layer> chain;
  std::vector<fs::path> canonical;  // of chain's files, to catch a cycle however it is spelt
  std::string file = path;
  std::string extended_by;
  for (;;) {
    YAML::Node root = read_document(file, extended_by);
    chain.push_back({file, root});
    canonical.push_back(fs::weakly_canonical(fs::absolute(file)));
    std::optional<std::pair<YAML::Node, YAML::Node>> entry;  // the `extends` key and value
    if (root.IsMap())
      for (auto it = root.begin(); it != root.end() && !entry; ++it)
        if (it->first.IsScalar() && it->first.Scalar() == "extends")
          entry.emplace(it->first, it->second);
    if (!entry) return chain;
    const YAML::Node& extends = entry->second;
    // An empty value's mark is where the next token starts (the line below): use the key's.
    const std::string at =
        position(file, extends.IsNull() ? entry->first : extends) + ": extends: ";
    if (!extends.IsScalar() || extends.Scalar().empty())
      throw ConfigErrors(
          {at + "value " + describe(extends) + ": expected the path of a base config file"});
    root.remove("extends");
    fs::path base = extends.Scalar();
    if (base.is_relative()) base = fs::path(file).parent_path() / base;
    const std::string base_file = base.lexically_normal().string();
    std::string names;
    for (const auto& l : chain) names += l.file + " → ";
    names += base_file;
    if (!fs::exists(base))
      throw ConfigErrors({at + "the base config '" + base_file + "' does not exist"});
    if (std::find(canonical.begin(), canonical.end(), fs::weakly_canonical(fs::absolute(base))) !=
        canonical.end())
      throw ConfigErrors({at + "a cycle: " + names});
    if (chain.size() > kMaxExtendsDepth)
      throw ConfigErrors(
          {at + "more than " + std::to_string(kMaxExtendsDepth) + " bases deep: " + names});
    extended_by = file;
    file = base_file;
  }
}

/// Deep-merges `base` under `over`, in `over`: a key only the base has is added (the base's
/// own key and value nodes, so Origins still finds their file), a mapping in both merges
/// key by key, and any other value of `over` (a scalar, a list, nothing) replaces the base's.
void merge_under(YAML::Node over, const YAML::Node& base) {
  if (!over.IsMap() || !base.IsMap()) return;
  for (auto it = base.begin(); it != base.end(); ++it) {
    const YAML::Node mine = it->first.IsScalar() ? value_of(over, it->first.Scalar())
                                                 : YAML::Node(YAML::NodeType::Undefined);
    if (!mine.IsDefined())
      over.force_insert(it->first, it->second);
    else if (mine.IsMap() && it->second.IsMap())
      merge_under(mine, it->second);
  }
}

template <typename C>
std::vector<std::string> read_into(C& c, const YAML::Node& root, const std::string& file,
                                   const Origins& origins) {
  YamlReader reader(root, file, origins);
  visit(reader, c);
  reader.finish();
  return std::move(reader.errors());
}

template <typename C>
C load(const std::string& path, const std::vector<std::string>& overrides) {
  C c;
  c.file = path;
  c.overrides = overrides;
  if (!std::filesystem::exists(path))
    throw ConfigErrors({"config file '" + path + "' does not exist"});
  std::vector<Layer> chain = read_chain(path);
  c.config_dir = std::filesystem::absolute(path).parent_path().string();
  Origins origins;
  for (const auto& l : chain) origins.add(l.root, l.file);
  // Each base is a complete config: checked on its own (with its own bases), deepest
  // first, before it is merged under the file that extends it. An error a base and the
  // files above it share is reported once, by the deepest.
  std::vector<std::string> errors;
  std::set<std::string> reported;
  for (std::size_t i = chain.size() - 1; i > 0; --i) {
    C scratch;
    for (auto& e : read_into(scratch, chain[i].root, chain[i].file, origins))
      if (reported.insert(e).second) errors.push_back(std::move(e));
    merge_under(chain[i - 1].root, chain[i].root);
  }
  YAML::Node& root = chain.front().root;
  const std::size_t before_overrides = errors.size();
  for (const auto& o : overrides) apply_override(root, o, errors);
  if (errors.size() > before_overrides) throw ConfigErrors(std::move(errors));
  for (auto& e : read_into(c, root, path, origins))
    if (!reported.count(e)) errors.push_back(std::move(e));
  if (!errors.empty()) throw ConfigErrors(std::move(errors));
  return c;
}

template <typename C>
std::string dump(C& c) {
  YamlWriter w;
  visit(w, c);
  return w.str();
}

}  // namespace

SlaveConfig load_slave_config(const std::string& path, const std::vector<std::string>& overrides) {
  return load<SlaveConfig>(path, overrides);
}
MasterConfig load_master_config(const std::string& path,
                                const std::vector<std::string>& overrides) {
  return load<MasterConfig>(path, overrides);
}
std::string effective_yaml(SlaveConfig& c) { return dump(c); }
std::string effective_yaml(MasterConfig& c) { return dump(c); }

namespace {

DriversCheck check(const LoopSettings& loop, const std::string& file, const std::string& config_dir,
                   const std::vector<std::pair<drivers::DriverKind, const DriverChoice*>>& roles) {
  DriversCheck out;
  drivers::DriverContext ctx;  // a scratch one: what the sim drivers open is dropped with it
  ctx.period_s = rt::ns_to_s(loop.loop.period_ns);
  ctx.config_dir = config_dir.empty() ? "." : config_dir;
  std::vector<drivers::can::BusUse> uses;
  const auto& known = drivers::known_drivers();
  for (const auto& [kind, choice] : roles) {
    // A driver this build lacks (openhaptics without its SDK) is named when it opens; the
    // config is still valid for the builds that have it.
    if (std::none_of(known.begin(), known.end(), [&](const drivers::DriverInfo& d) {
          return d.kind == kind && d.name == choice->name;
        }))
      continue;
    try {
      const drivers::DriverCheck d = drivers::check_driver(kind, choice->name, choice->params, ctx);
      uses.insert(uses.end(), d.can.begin(), d.can.end());
      out.plan_lines.insert(out.plan_lines.end(), d.plan_lines.begin(), d.plan_lines.end());
      for (const auto& e : d.plan_errors) out.errors.push_back(file + ": " + e);
    } catch (const std::exception& e) {
      out.errors.emplace_back(e.what());
    }
  }
  if (!out.errors.empty()) return out;
  try {
    out.can = drivers::can::bus_budget(uses, ctx.period_s);
  } catch (const std::invalid_argument& e) {
    out.errors.emplace_back(e.what());
    return out;
  }
  for (const auto& l : out.can) {
    if (l.fits()) continue;
    std::string m = file + ": " + l.bus.interface + ": the worst case, " +
                    std::to_string(std::lround(l.load_worst() * 100)) +
                    " % of the bitrate, is over max_bus_load " +
                    std::to_string(std::lround(l.bus.max_bus_load * 100)) + " %; what would fit:";
    for (const auto& a : drivers::can::advice(l)) m += "\n  - " + a;
    out.errors.push_back(m);
    out.budget_errors.push_back(m);
  }
  return out;
}

}  // namespace

std::vector<std::string> DriversCheck::load_lines() const {
  std::vector<std::string> lines;
  for (const auto& l : can) lines.push_back(drivers::can::load_line(l));
  return lines;
}

DriversCheck check_drivers(const SlaveConfig& c) {
  return check(
      c.loop, c.file, c.config_dir,
      {{drivers::DriverKind::kServo, &c.servo}, {drivers::DriverKind::kEncoder, &c.encoder}});
}

DriversCheck check_drivers(const MasterConfig& c) {
  return check(c.loop, c.file, c.config_dir, {{drivers::DriverKind::kHaptic, &c.haptic}});
}

std::string reference_markdown() {
  const std::string head = "| key | unit | default | range | meaning |\n|---|---|---|---|---|\n";
  SlaveConfig s;
  ReferenceWriter ws;
  visit(ws, s);
  MasterConfig m;
  ReferenceWriter wm;
  visit(wm, m);
  // `extends` is taken out before the schema reads a file, so no table can list it.
  const std::string extends =
      "Either program's file may start with `extends: PATH`, a base config (relative to the "
      "file's folder) that the file's own keys are deep-merged over; `--set` applies after "
      "the merge: [Extending another config file](deployment.md#extending-another-config-file)."
      "\n\n";
  return extends + "#### rtms-slave\n\n" + head + ws.str() + "\n#### rtms-master\n\n" + head +
         wm.str();
}

}  // namespace rtms::config
