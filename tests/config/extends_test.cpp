// `extends:` in a config file: the deep merge, --set on top of it, chains, cycles and the
// errors that name a base, and which file an error in a merged document names.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "rtms/config/programs.hpp"
#include "rtms/control/limits.hpp"

namespace rtms::config {
namespace {

namespace fs = std::filesystem;

// A fresh folder per test, so a base one test writes is never read by another.
std::string folder(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("extends-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string write(const std::string& dir, const std::string& name, const std::string& text) {
  const fs::path path = fs::path(dir) / name;
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
  return path.string();
}

std::vector<std::string> errors_of(const std::string& path,
                                   const std::vector<std::string>& overrides = {}) {
  try {
    (void)load_slave_config(path, overrides);
  } catch (const ConfigErrors& e) {
    return e.errors();
  }
  return {};
}

std::size_t count(const std::vector<std::string>& errors, const std::string& what) {
  std::size_t n = 0;
  for (const auto& e : errors)
    if (e.find(what) != std::string::npos) ++n;
  return n;
}

TEST(Extends, NestedMappingsMergeKeyByKey) {
  const std::string dir = folder("nested");
  write(dir, "base.yaml",
        "net: {auth: none}\n"
        "loop: {period_us: 1000, priority: 70}\n"
        "shaping: {T_s: 0.5}\n"
        "reaction:\n  law: barrier\n  axis2: {margin_deg: 5}\n"
        "drivers:\n  encoder:\n    name: sim\n    params:\n      model: hp3j.xml\n"
        "      nested: {a: 1, b: 2}\n");
  const SlaveConfig c =
      load_slave_config(write(dir, "top.yaml",
                              "extends: base.yaml\n"
                              "loop: {period_us: 500}\n"
                              "reaction: {law: paper}\n"
                              "drivers: {encoder: {params: {nested: {b: 3}}}}\n"));
  EXPECT_EQ(c.loop.loop.period_ns, 500'000);  // the file's own
  EXPECT_EQ(c.loop.rt.priority, 70);          // the base's, beside it
  EXPECT_EQ(c.control.shaper.T_s, 0.5);       // a section only the base has
  EXPECT_EQ(c.control.reaction.law, control::ReactionLaw::kPaper);
  EXPECT_NEAR(c.control.reaction.barrier[1].margin_rad, 5.0 * control::kDegToRad, 1e-15);
  EXPECT_EQ(c.encoder.name, "sim");
  EXPECT_EQ(c.encoder.params.text("model", ""), "hp3j.xml");  // three levels down
  EXPECT_EQ(c.encoder.params.number("nested.a", 0, 0, 10), 1.0);
  EXPECT_EQ(c.encoder.params.number("nested.b", 0, 0, 10), 3.0);
}

TEST(Extends, ScalarsListsAndNothingReplaceTheBasesValueWhole) {
  const std::string dir = folder("replace");
  write(dir, "base.yaml",
        "net: {auth: none, allowed_peers: [\"10.0.0.1\", \"10.0.0.2\"]}\n"
        "joint_map: {upper_deg: [170, 75, 65, 170, 90, 170]}\n"
        "drivers: {encoder: {params: {model: hp3j.xml, initial_q_deg: [0, 10, 0, 0, 0, 0]}}}\n");
  const SlaveConfig c =
      load_slave_config(write(dir, "top.yaml",
                              "extends: base.yaml\n"
                              "net: {allowed_peers: [\"10.0.0.3\"]}\n"
                              "joint_map: {upper_deg: [160, 70, 60, 160, 80, 160]}\n"
                              "drivers: {encoder: {params: ~}}\n"));
  ASSERT_EQ(c.net.allowed_peers.size(), 1u);  // not appended to the base's two
  EXPECT_EQ(c.net.allowed_peers[0].address, "10.0.0.3");
  EXPECT_NEAR(c.control.joint_map.upper_rad[1], 70.0 * control::kDegToRad, 1e-15);
  EXPECT_NEAR(c.control.joint_map.upper_rad[5], 160.0 * control::kDegToRad, 1e-15);
  EXPECT_TRUE(c.encoder.params.items().empty());  // `params: ~` drops the base's mapping
}

TEST(Extends, SetOverridesWinOverBothFiles) {
  const std::string dir = folder("set");
  write(dir, "base.yaml", "net: {auth: none}\nloop: {period_us: 1000, priority: 70}\n");
  const std::string top = write(dir, "top.yaml", "extends: base.yaml\nloop: {period_us: 500}\n");
  const SlaveConfig c =
      load_slave_config(top, {"loop.period_us=250", "loop.priority=10", "shaping.T_s=2"});
  EXPECT_EQ(c.loop.loop.period_ns, 250'000);  // over the extending file's
  EXPECT_EQ(c.loop.rt.priority, 10);          // over the base's
  EXPECT_EQ(c.control.shaper.T_s, 2.0);       // where neither says anything
}

TEST(Extends, ABadSetValueIsNotBlamedOnTheBase) {
  const std::string dir = folder("set-error");
  const std::string base =
      write(dir, "base.yaml", "net: {auth: none}\nloop: {period_us: 1000, priority: 70}\n");
  const std::string top = write(dir, "top.yaml", "extends: base.yaml\n");
  const auto e = errors_of(top, {"loop.period_us=fast"});
  ASSERT_EQ(e.size(), 1u) << testing::PrintToString(e);
  // As without extends: a --set value has no line of its own and is named under the file given.
  EXPECT_EQ(e[0].rfind(top + ":1:1: loop.period_us: value 'fast'", 0), 0u) << e[0];
}

TEST(Extends, ChainOfTwoBases) {
  const std::string dir = folder("chain");
  write(dir, "common/base.yaml",
        "net: {auth: none}\nloop: {period_us: 1000, priority: 70, cpu: 1}\n");
  write(dir, "common/site.yaml", "extends: base.yaml\nloop: {priority: 60, cpu: 2}\n");
  const SlaveConfig c =
      load_slave_config(write(dir, "top.yaml", "extends: common/site.yaml\nloop: {cpu: 3}\n"));
  EXPECT_EQ(c.loop.loop.period_ns, 1'000'000);  // from base.yaml, two files down
  EXPECT_EQ(c.loop.rt.priority, 60);            // site.yaml over base.yaml
  EXPECT_EQ(c.loop.rt.cpu, 3);                  // top.yaml over both
}

TEST(Extends, AChainDeeperThanEightBasesIsAnError) {
  const std::string dir = folder("deep");
  write(dir, "b0.yaml", "net: {auth: none}\n");
  for (int i = 1; i <= 9; ++i)
    write(dir, "b" + std::to_string(i) + ".yaml", "extends: b" + std::to_string(i - 1) + ".yaml\n");
  EXPECT_TRUE(errors_of(dir + "/b8.yaml").empty()) << "eight bases are allowed";
  const auto e = errors_of(dir + "/b9.yaml");
  EXPECT_EQ(count(e, "more than 8 bases deep: " + dir + "/b9.yaml → " + dir + "/b8.yaml"), 1u)
      << testing::PrintToString(e);
}

TEST(Extends, ACycleNamesEveryFileInIt) {
  const std::string dir = folder("cycle");
  const std::string a = write(dir, "a.yaml", "extends: b.yaml\nnet: {auth: none}\n");
  const std::string b = write(dir, "b.yaml", "extends: ./a.yaml\n");
  const auto e = errors_of(a);
  ASSERT_EQ(e.size(), 1u) << testing::PrintToString(e);
  EXPECT_EQ(e[0], b + ":1:10: extends: a cycle: " + a + " → " + b + " → " + a);

  const std::string self = write(dir, "self.yaml", "net: {auth: none}\nextends: self.yaml\n");
  EXPECT_EQ(count(errors_of(self), self + ":2:10: extends: a cycle: " + self + " → " + self), 1u)
      << testing::PrintToString(errors_of(self));
}

TEST(Extends, AMissingBaseIsNamed) {
  const std::string dir = folder("missing");
  const std::string top = write(dir, "top.yaml", "net: {auth: none}\nextends: nope.yaml\n");
  const auto e = errors_of(top);
  ASSERT_EQ(e.size(), 1u) << testing::PrintToString(e);
  EXPECT_EQ(e[0], top + ":2:10: extends: the base config '" + dir + "/nope.yaml' does not exist");
}

TEST(Extends, ANonStringExtendsIsAnError) {
  const std::string dir = folder("nonstring");
  const std::string list = write(dir, "list.yaml", "extends: [a.yaml, b.yaml]\n");
  EXPECT_EQ(count(errors_of(list), list + ":1:10: extends: value a list of 2: expected the path "
                                          "of a base config file"),
            1u)
      << testing::PrintToString(errors_of(list));
  const std::string map = write(dir, "map.yaml", "extends: {file: a.yaml}\n");
  EXPECT_EQ(count(errors_of(map), map + ":1:10: extends: value a mapping: expected the path"), 1u)
      << testing::PrintToString(errors_of(map));
  const std::string none = write(dir, "none.yaml", "net: {auth: none}\nextends:\n");
  EXPECT_EQ(count(errors_of(none), none + ":2:1: extends: value nothing: expected the path"), 1u)
      << testing::PrintToString(errors_of(none));
}

TEST(Extends, ASyntaxErrorInABaseNamesTheBase) {
  const std::string dir = folder("syntax");
  const std::string base = write(dir, "base.yaml", "net: {auth: none}\nloop: [1, 2\n");
  const std::string top = write(dir, "top.yaml", "extends: base.yaml\n");
  const auto e = errors_of(top);
  ASSERT_EQ(e.size(), 1u) << testing::PrintToString(e);
  EXPECT_EQ(e[0].rfind(base + ":3:1: YAML syntax error: ", 0), 0u) << e[0];
  EXPECT_NE(e[0].find("(extended by " + top + ")"), std::string::npos) << e[0];
}

TEST(Extends, AnUnknownKeyInTheBaseIsReportedOnceWithTheBasesFileAndLine) {
  const std::string dir = folder("unknown");
  const std::string base = write(dir, "base.yaml",
                                 "net: {auth: none}\n"
                                 "loop:\n"
                                 "  priorty: 80\n");  // 3: unknown key
  const std::string top = write(dir, "top.yaml",
                                "extends: base.yaml\n"
                                "\n"
                                "loop: {period_us: 500}\n");
  const auto e = errors_of(top);
  EXPECT_EQ(count(e, base + ":3:3: loop.priorty: unknown key"), 1u) << testing::PrintToString(e);
  EXPECT_EQ(count(e, top + ":"), 0u) << testing::PrintToString(e);
  EXPECT_EQ(e.size(), 1u) << testing::PrintToString(e);
}

TEST(Extends, ABaseIsCheckedOnItsOwnEvenWhereTheFileOverridesTheBadValue) {
  const std::string dir = folder("masked");
  const std::string base = write(dir, "base.yaml", "net: {auth: none}\nloop: {period_us: fast}\n");
  const auto e = errors_of(write(dir, "top.yaml", "extends: base.yaml\nloop: {period_us: 500}\n"));
  ASSERT_EQ(e.size(), 1u) << testing::PrintToString(e);
  EXPECT_EQ(e[0].rfind(base + ":2:19: loop.period_us: value 'fast'", 0), 0u) << e[0];
}

TEST(Extends, ABadValueTheExtendingFileWritesNamesThatFileAndLine) {
  const std::string dir = folder("badtop");
  write(dir, "base.yaml",
        "net: {auth: none}\n"
        "loop: {period_us: 1000, priority: 70}\n"
        "shaping: {T_s: 0.5}\n"
        "force: {limit_n: 3}\n");
  const std::string top = write(dir, "top.yaml",
                                "extends: base.yaml\n"
                                "loop:\n"
                                "  period_us: fast\n"        // 3: wrong type
                                "force: {limit_n: 1000}\n"   // 4: out of range
                                "drivers: {encodr: {}}\n");  // 5: unknown key
  const auto e = errors_of(top);
  EXPECT_EQ(count(e, top + ":3:14: loop.period_us: value 'fast'"), 1u) << testing::PrintToString(e);
  EXPECT_EQ(count(e, top + ":4:18: force.limit_n: value '1000'"), 1u) << testing::PrintToString(e);
  EXPECT_EQ(count(e, top + ":5:11: drivers.encodr: unknown key"), 1u) << testing::PrintToString(e);
  EXPECT_EQ(e.size(), 3u) << testing::PrintToString(e);
}

TEST(Extends, DriverParametersSayWhichFileTheyCameFrom) {
  const std::string dir = folder("params");
  const std::string base = write(dir, "base.yaml",
                                 "net: {auth: none}\n"
                                 "drivers:\n"
                                 "  encoder:\n"
                                 "    params:\n"
                                 "      model: hp3j.xml\n");  // 5:14
  const std::string top = write(dir, "top.yaml",
                                "extends: base.yaml\n"
                                "drivers: {encoder: {params: {rate: 2}}}\n");  // 2:36
  const SlaveConfig c = load_slave_config(top);
  EXPECT_NE(c.encoder.params.describe("model").find(base + ":5:14"), std::string::npos)
      << c.encoder.params.describe("model");
  EXPECT_NE(c.encoder.params.describe("rate").find(top + ":2:36"), std::string::npos)
      << c.encoder.params.describe("rate");
}

TEST(Extends, ACheckAcrossASectionOfTwoFilesNamesBoth) {
  const std::string dir = folder("mixed");
  const std::string base = write(dir, "base.yaml", "net: {auth: none}\n");
  const std::string top = write(dir, "top.yaml", "extends: base.yaml\nnet: {key_file: k.key}\n");
  const auto e = errors_of(top);
  ASSERT_EQ(e.size(), 1u) << testing::PrintToString(e);
  EXPECT_EQ(e[0].rfind(top + ":2:6: net: key_file is set but auth is none", 0), 0u) << e[0];
  EXPECT_NE(e[0].find("(the section's keys come from " + top + " and " + base + ")"),
            std::string::npos)
      << e[0];
}

TEST(Extends, RelativePathsInsideResolveAgainstTheExtendingFilesFolder) {
  const std::string dir = folder("config-dir");
  write(dir, "common/base.yaml",
        "net: {auth: none}\ndrivers: {encoder: {params: {model: hp3j.xml}}}\n");
  const std::string top = write(dir, "site/top.yaml", "extends: ../common/base.yaml\n");
  const SlaveConfig c = load_slave_config(top);
  EXPECT_EQ(c.file, top);
  EXPECT_EQ(fs::path(c.config_dir), fs::absolute(fs::path(dir) / "site"));
  EXPECT_EQ(c.encoder.params.text("model", ""), "hp3j.xml");
}

TEST(Extends, TheEffectiveConfigIsTheMergedOne) {
  const std::string dir = folder("effective");
  write(dir, "base.yaml", "net: {auth: none}\nloop: {period_us: 1000, priority: 70}\n");
  SlaveConfig c =
      load_slave_config(write(dir, "top.yaml", "extends: base.yaml\nloop: {period_us: 500}\n"));
  const std::string yaml = effective_yaml(c);
  EXPECT_NE(yaml.find("period_us: 500"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("priority: 70"), std::string::npos) << yaml;
  EXPECT_EQ(yaml.find("extends"), std::string::npos) << yaml;
}

TEST(Extends, TheMasterConfigExtendsToo) {
  const std::string dir = folder("master");
  write(dir, "base.yaml", "net: {auth: none}\nfeedback_timeout_s: 0.2\nforce: {limit_n: 2}\n");
  const MasterConfig c =
      load_master_config(write(dir, "top.yaml", "extends: base.yaml\nforce: {limit_n: 1.5}\n"));
  EXPECT_EQ(c.feedback_timeout_s, 0.2);
  EXPECT_EQ(c.force.limit_n, 1.5);
}

}  // namespace
}  // namespace rtms::config
