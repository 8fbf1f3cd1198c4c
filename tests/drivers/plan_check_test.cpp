// The drives' start-up plan held against real vendors' EDS files (tests/data/eds), and
// against copies of them with one object taken out or changed, generated here: what
// `rtms-slave --check-config` prints and refuses (canopen/plan_check.hpp).

#include "rtms/drivers/canopen/plan_check.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <sstream>

#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/canopen/cia406.hpp"

namespace rtms::drivers::canopen {
namespace {

std::string eds_text(const std::string& name) {
  std::ifstream f(std::string(RTMS_SOURCE_DIR) + "/tests/data/eds/" + name, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// The file without object `index` (4 hex digits): its [XXXX] and [XXXXsubN] sections.
std::string without_object(const std::string& text, const std::string& index) {
  std::istringstream in(text);
  std::string out, line;
  bool skip = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '[') {
      const std::string name = lower(line.substr(1, line.find(']') - 1));
      skip =
          name.rfind(lower(index), 0) == 0 && (name.size() == 4 || name.compare(4, 3, "sub") == 0);
    }
    if (!skip) out += line + "\n";
  }
  return out;
}

// The file with `key` of section `section` set to `value`.
std::string with_key(const std::string& text, const std::string& section, const std::string& key,
                     const std::string& value) {
  std::istringstream in(text);
  std::string out, line;
  bool in_section = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '[')
      in_section = lower(line.substr(1, line.find(']') - 1)) == lower(section);
    if (in_section && lower(line).rfind(lower(key) + "=", 0) == 0) line = key + "=" + value;
    out += line + "\n";
  }
  return out;
}

struct Offline {
  rt::RealClock clock;
  std::shared_ptr<CanopenBus> bus =
      std::make_shared<CanopenBus>(silent_transport(), clock, BusConfig{});
};

// The plan of axis 1 of a servo whose every drive has `eds`, held against it.
PlanReport check_servo(const EdsDevice& eds, Cia402Config c = {},
                       const std::vector<ObjectKey>& keys = {}) {
  auto shared = std::make_shared<const EdsDevice>(eds);
  c.eds.fill(shared);
  Offline o;
  const Cia402Servo servo(o.bus, c);
  return check_plan({&servo.startup(0), shared.get(), "cia402 axis 1 (node 1)",
                     "drivers.servo.params", od301::kProfileDrive, c.identity, keys});
}

// The Copley file with drive_master_timeout_ms 0: Copley's dictionary has no 0x1016.
Cia402Config copley_config() {
  Cia402Config c;
  c.drive_master_timeout_ms = 0;
  c.cycle_period_us = 1000;
  return c;
}

const StepReport* line_of(const PlanReport& r, const std::string& part) {
  for (const auto& s : r.steps)
    if (s.line.find(part) != std::string::npos) return &s;
  return nullptr;
}

std::string all(const PlanReport& r) {
  std::string s;
  for (const auto& l : r.steps) s += l.line + "\n";
  for (const auto& e : r.errors) s += "error: " + e + "\n";
  return s;
}

TEST(PlanCheck, CopleysDictionaryTakesTheWholePlan) {
  const EdsDevice eds = parse_eds(eds_text("copley-accelnet.eds"), "copley-accelnet.eds");
  const PlanReport r = check_servo(eds, copley_config());
  EXPECT_TRUE(r.ok()) << all(r);
  // One line per step of the plan the servo builds from this EDS, branches included.
  Cia402Config c = copley_config();
  c.eds.fill(std::make_shared<const EdsDevice>(eds));
  Offline o;
  const Cia402Servo servo(o.bus, c);
  ASSERT_EQ(r.steps.size(), servo.startup(0).step_count()) << "one line per step";
  for (std::size_t k = 0; k < r.steps.size(); ++k) EXPECT_EQ(r.steps[k].step, k);
  // Objects Copley lacks that the start-up may do without: skipped, each a note.
  for (const char* absent : {"0x1400:05", "0x1029:01", "0x60FE:02"}) {
    const StepReport* s = line_of(r, absent);
    ASSERT_NE(s, nullptr) << absent;
    EXPECT_EQ(s->verdict, StepVerdict::kNote) << s->line;
  }
  const StepReport* decel = line_of(r, "write 0x6085:00");
  ASSERT_NE(decel, nullptr);
  EXPECT_EQ(decel->verdict, StepVerdict::kOk) << decel->line;
  // The fixed-mapping read-back is the branch a refused remap would take: Copley's EDS
  // says it remaps, so it is held against the dictionary as an alternative.
  const StepReport* fixed = line_of(r, "read 0x1A00:00");
  ASSERT_NE(fixed, nullptr);
  EXPECT_EQ(fixed->verdict, StepVerdict::kAlternative) << fixed->line;
  EXPECT_NE(fixed->line.find("alternative (if the device refuses steps 33-37)"), std::string::npos)
      << fixed->line;
  EXPECT_NE(fixed->line.find("): ok"), std::string::npos) << fixed->line;
  const StepReport* word = line_of(r, "write 0x1A00:03 = 0x60770010");
  ASSERT_NE(word, nullptr);
  EXPECT_NE(word->line.find("maps 0x6077:00 Torque actual value (16 bits)"), std::string::npos)
      << word->line;
}

TEST(PlanCheck, RunTimeBranchesAreCheckedAsAlternativesNeverAsErrors) {
  // Elmo's 0x6502 has no default: the start-up reads it and decides the mode at run
  // time (10, or 4 by the check's branch or on a refusal of 10).
  const std::string elmo = eds_text("elmo-gold.eds");
  Cia402Config c;
  c.cycle_period_us = 1000;
  c.drive_master_timeout_ms = 0;
  PlanReport r = check_servo(parse_eds(elmo, "elmo.eds"), c);
  EXPECT_TRUE(r.ok()) << all(r);
  const StepReport* cst = line_of(r, "write 0x6060:00 = 0x0A");
  ASSERT_NE(cst, nullptr);
  EXPECT_EQ(cst->verdict, StepVerdict::kOk) << cst->line;
  const StepReport* pt = line_of(r, "write 0x6060:00 = 0x04");
  ASSERT_NE(pt, nullptr) << all(r);
  EXPECT_EQ(pt->verdict, StepVerdict::kAlternative) << pt->line;
  EXPECT_NE(pt->line.find("alternative (if the driver's check at step "), std::string::npos)
      << pt->line;
  EXPECT_NE(pt->line.find(" or the device refuses step "), std::string::npos) << pt->line;
  EXPECT_NE(pt->line.find("): ok"), std::string::npos) << pt->line;
  // An alternative the dictionary refuses is told, not an error: 0x6060 limited to 5…10
  // refuses mode 4, which the start-up writes only if the drive refuses 10.
  const std::string limited = with_key(elmo, "6060", "LowLimit", "5");
  r = check_servo(parse_eds(limited, "elmo-5.eds"), c);
  EXPECT_TRUE(r.ok()) << all(r);
  pt = line_of(r, "write 0x6060:00 = 0x04");
  ASSERT_NE(pt, nullptr);
  EXPECT_EQ(pt->verdict, StepVerdict::kAlternative);
  EXPECT_NE(pt->line.find("the device would refuse it (the start-up writes 4, the EDS's limits "
                          "are 5…10"),
            std::string::npos)
      << pt->line;
  EXPECT_NE(pt->line.find("its branch to step "), std::string::npos) << pt->line;
}

TEST(PlanCheck, ADriveWithoutAnObjectThePlanWritesIsRefusedWithTheFix) {
  const std::string text = without_object(eds_text("copley-accelnet.eds"), "6085");
  const EdsDevice eds = parse_eds(text, "copley-without-6085.eds");
  ASSERT_EQ(eds.find(0x6085, 0), nullptr);
  const std::vector<ObjectKey> keys = {
      {0x6085, 0, "quick_stop_decel_rad_s2", "quick_stop_decel_rad_s2: 0 for this axis"}};
  const PlanReport r = check_servo(eds, copley_config(), keys);
  ASSERT_EQ(r.errors.size(), 1U) << all(r);
  const std::string& e = r.errors[0];
  EXPECT_NE(e.find("drivers.servo.params: cia402 axis 1 (node 1)"), std::string::npos) << e;
  EXPECT_NE(e.find("0x6085:00"), std::string::npos) << e;
  EXPECT_NE(e.find("not in the device's dictionary"), std::string::npos) << e;
  EXPECT_NE(e.find("fix: quick_stop_decel_rad_s2: 0 for this axis"), std::string::npos) << e;
  // Without the write (0: the drive's own ramp) the plan passes again.
  Cia402Config c = copley_config();
  c.quick_stop_decel_rad_s2.fill(0);
  EXPECT_TRUE(check_servo(eds, c, keys).ok());
}

TEST(PlanCheck, AnOptionalObjectsAbsenceIsANoteNotAnError) {
  // Copley without 0x6007 (the abort connection option, written and read back if the
  // drive has it): the start-up skips both steps.
  const EdsDevice eds =
      parse_eds(without_object(eds_text("copley-accelnet.eds"), "6007"), "no-6007.eds");
  const PlanReport r = check_servo(eds, copley_config());
  EXPECT_TRUE(r.ok()) << all(r);
  for (const char* step : {"write 0x6007:00", "read back 0x6007:00"}) {
    const StepReport* s = line_of(r, step);
    ASSERT_NE(s, nullptr) << step;
    EXPECT_EQ(s->verdict, StepVerdict::kNote) << s->line;
    EXPECT_NE(s->line.find("skipped"), std::string::npos) << s->line;
  }
  // Without 0x60C2 the plan leaves it out (the drive's cycle is 0x1006's): nothing to hold.
  const EdsDevice no60c2 =
      parse_eds(without_object(eds_text("copley-accelnet.eds"), "60C2"), "no-60c2.eds");
  const PlanReport p = check_servo(no60c2, copley_config());
  EXPECT_TRUE(p.ok()) << all(p);
  EXPECT_EQ(line_of(p, "0x60C2"), nullptr) << all(p);
  EXPECT_EQ(line_of(p, "write 0x1006:00")->verdict, StepVerdict::kOk);
  EXPECT_NE(accepted_periods(no60c2).find("no 0x60C2 in its EDS"), std::string::npos);
}

// A plan of the given steps on node 1 (the walker takes any plan, not only a driver's).
PlanReport check_steps(const EdsDevice& eds, const std::function<void(NodeStartup&)>& build) {
  NodeStartup st(1, StartupTimeouts{});
  build(st);
  return check_plan({&st,
                     &eds,
                     "cia402 axis 1 (node 1)",
                     "drivers.servo.params",
                     od301::kProfileDrive,
                     ExpectedIdentity{},
                     {}});
}

TEST(PlanCheck, SignedLimitsReadAsTheirTypeAndThePeriodsFollowFromThem) {
  // EPOS2 writes 0x60C2:2's limits as 0xFD: INTEGER8 −3, whole milliseconds only.
  const EdsDevice epos2 = parse_eds(eds_text("maxon-epos2-347717.eds"), "epos2.eds");
  const auto pair = [](std::uint8_t value, std::int8_t index) {
    return [=](NodeStartup& st) {
      st.add_write(0x60C2, 1, value, 1);
      st.add_write(0x60C2, 2, static_cast<std::uint8_t>(index), 1);
    };
  };
  PlanReport r = check_steps(epos2, pair(25, -4));  // 2500 us
  const StepReport* index = line_of(r, "write 0x60C2:02");
  ASSERT_NE(index, nullptr);
  EXPECT_EQ(index->verdict, StepVerdict::kError) << index->line;
  EXPECT_NE(index->line.find("writes -4, the EDS's limits are -3…-3"), std::string::npos)
      << index->line;
  r = check_steps(epos2, pair(1, -3));  // 1000 us: what EPOS2 takes
  EXPECT_TRUE(r.ok()) << all(r);
  EXPECT_EQ(line_of(r, "write 0x60C2:02 = 0xFD (-3)")->verdict, StepVerdict::kOk) << all(r);
  // The servo's own plan on a drive whose EDS writes the limits so (Copley's 0x60C2:2
  // given EPOS2's 0xFD…0xFD): it writes (1, −3) for 1 ms, and the check passes it.
  const std::string copley = with_key(eds_text("copley-accelnet.eds"), "60c2sub2", "PDOMapping",
                                      "1\nLowLimit=0xFD\nHighLimit=0xFD");
  const EdsDevice ms_only = parse_eds(copley, "copley-ms.eds");
  ASSERT_NE(ms_only.find(0x60C2, 2)->low_limit, std::nullopt);
  r = check_servo(ms_only, copley_config());
  EXPECT_TRUE(r.ok()) << all(r);
  EXPECT_EQ(line_of(r, "write 0x60C2:02 = 0xFD (-3)")->verdict, StepVerdict::kOk) << all(r);
  // The periods the drives take are cia402's accepted_periods, the start-up's own reading.
  EXPECT_EQ(accepted_periods(epos2), "1000…1000 us in steps of 1000 us (index -3)");
  EXPECT_NE(accepted_periods(parse_eds(eds_text("elmo-gold.eds"), "elmo.eds"))
                .find("10…2550 us in steps of 10 us (index -5)"),
            std::string::npos);
}

TEST(PlanCheck, AModeThe6502DoesNotOfferIsRefused) {
  // Technosoft's iPOS: 0x6502 = 0x001F0065, no cyclic synchronous torque (bit 9). The
  // servo refuses its EDS before planning (the config check's plan error); a plan that
  // writes mode 10 to it anyway is refused by the check.
  const EdsDevice eds = parse_eds(eds_text("technosoft-ipos-v1.04.eds"), "ipos.eds");
  const PlanReport r = check_steps(eds, [](NodeStartup& st) { st.add_write(0x6060, 0, 10, 1); });
  const StepReport* mode = line_of(r, "write 0x6060:00");
  ASSERT_NE(mode, nullptr);
  EXPECT_EQ(mode->verdict, StepVerdict::kError) << mode->line;
  EXPECT_NE(mode->line.find("does not offer it (bit 9 clear)"), std::string::npos) << mode->line;
  EXPECT_THROW(check_servo(eds), std::invalid_argument);
}

TEST(PlanCheck, MappingWordsAreHeldAgainstTheMappedObjects) {
  const std::string copley = eds_text("copley-accelnet.eds");
  // A 32-bit statusword: the plan maps 16 bits (the cycle decodes 16), so the entry is
  // refused after the count went to 0 — the start-up would read back an empty mapping.
  {
    const PlanReport r = check_servo(
        parse_eds(with_key(copley, "6041", "DataType", "7"), "wide.eds"), copley_config());
    ASSERT_FALSE(r.ok());
    const StepReport* word = line_of(r, "write 0x1A00:01");
    EXPECT_EQ(word->verdict, StepVerdict::kError);
    EXPECT_NE(word->line.find("maps 16 bits of 0x6041:00"), std::string::npos) << word->line;
    EXPECT_NE(word->line.find("UNSIGNED32 (32 bits)"), std::string::npos) << word->line;
    EXPECT_NE(word->line.find("empty mapping"), std::string::npos) << word->line;
  }
  // The torque objects are sized from the EDS: a 32-bit target torque is mapped as 32
  // bits, a 32-bit torque actual value left out — both pass.
  {
    const std::string wide =
        with_key(with_key(copley, "6071", "DataType", "4"), "6077", "DataType", "4");
    const PlanReport r = check_servo(parse_eds(wide, "wide-torque.eds"), copley_config());
    EXPECT_TRUE(r.ok()) << all(r);
    EXPECT_NE(line_of(r, "write 0x1600:02 = 0x60710020")->line.find("(32 bits)"),
              std::string::npos);
    EXPECT_EQ(line_of(r, "0x60770010"), nullptr) << all(r);
  }
  // Not PDO-mappable.
  {
    const PlanReport r = check_servo(
        parse_eds(with_key(copley, "6040", "PDOMapping", "0"), "nomap.eds"), copley_config());
    const StepReport* word = line_of(r, "write 0x1600:01");
    EXPECT_EQ(word->verdict, StepVerdict::kError);
    EXPECT_NE(word->line.find("not PDO-mappable"), std::string::npos) << word->line;
  }
  // The PDO's communication object missing: its COB-ID cannot be set (an error), and the
  // remap of its mapping is refused (a note: the start-up falls back to reading it).
  {
    const PlanReport r =
        check_servo(parse_eds(without_object(copley, "1400"), "norpdo.eds"), copley_config());
    EXPECT_FALSE(r.ok());
    EXPECT_EQ(line_of(r, "write 0x1400:01")->verdict, StepVerdict::kError);
    const StepReport* clear = line_of(r, "write 0x1600:00 = 0x00");
    EXPECT_NE(clear->line.find("communication object 0x1400:01 is not in the EDS"),
              std::string::npos)
        << clear->line;
  }
  // A fixed mapping (count read-only): the remap is refused at its first step and the
  // start-up takes its branch to the device's own mapping — a note, as it would run.
  {
    const PlanReport r = check_servo(
        parse_eds(with_key(copley, "1a00sub0", "AccessType", "RO"), "fixed.eds"), copley_config());
    EXPECT_TRUE(r.ok()) << all(r);
    const StepReport* clear = line_of(r, "write 0x1A00:00 = 0x00");
    EXPECT_EQ(clear->verdict, StepVerdict::kNote) << clear->line;
    EXPECT_NE(clear->line.find("takes its branch"), std::string::npos) << clear->line;
    EXPECT_EQ(line_of(r, "read 0x1A00:00")->verdict, StepVerdict::kOk);
    EXPECT_EQ(line_of(r, "write 0x1A00:01")->verdict, StepVerdict::kNotReached);
  }
}

TEST(PlanCheck, AccessSizeAndRangeOfAWrite) {
  const std::string copley = eds_text("copley-accelnet.eds");
  // Read-only: the write is refused.
  PlanReport r = check_servo(parse_eds(with_key(copley, "6072", "AccessType", "RO"), "ro.eds"),
                             copley_config());
  EXPECT_NE(line_of(r, "write 0x6072:00")->line.find("AccessType=ro"), std::string::npos);
  EXPECT_FALSE(r.ok());
  // The wrong size: 0x6072 typed UNSIGNED32, the start-up sends 2 bytes.
  r = check_servo(parse_eds(with_key(copley, "6072", "DataType", "7"), "wide.eds"),
                  copley_config());
  EXPECT_NE(line_of(r, "write 0x6072:00")->line.find("sends 2 bytes"), std::string::npos);
  // Out of the limits: max torque 1000 ‰ against a HighLimit of 500, the fix names the key.
  const std::string limited =
      with_key(copley, "6072", "ParameterName", "Max Torque\nHighLimit=500");
  r = check_servo(parse_eds(limited, "limit.eds"), copley_config(),
                  {{0x6072, 0, "max_torque_permille", ""}});
  ASSERT_EQ(r.errors.size(), 1U) << all(r);
  EXPECT_NE(r.errors[0].find("writes 1000, the EDS's limits are at most 500"), std::string::npos)
      << r.errors[0];
  EXPECT_NE(r.errors[0].find("fix: drivers.servo.params.max_torque_permille: a value at most 500"),
            std::string::npos)
      << r.errors[0];
}

TEST(PlanCheck, TheEdsOfAnotherDeviceIsTheWrongFile) {
  const EdsDevice eds = parse_eds(eds_text("copley-accelnet.eds"), "copley.eds");
  Cia402Config c = copley_config();
  c.identity.vendor_id = 0x9A;  // Elmo's
  PlanReport r = check_servo(eds, c);
  ASSERT_EQ(r.errors.size(), 1U) << all(r);
  EXPECT_NE(r.errors[0].find("0x1018:01 vendor id: the config expects 0x0000009A, the EDS's "
                             "VendorNumber is 0x000000AB"),
            std::string::npos)
      << r.errors[0];
  // A CiA 406 file given to a drive.
  const std::string text =
      with_key(eds_text("copley-accelnet.eds"), "1000", "DefaultValue", "0x00010196");
  r = check_servo(parse_eds(text, "encoder.eds"), copley_config());
  EXPECT_FALSE(r.ok());
  EXPECT_NE(all(r).find("is of a CiA 406 device, the driver needs CiA 402"), std::string::npos);
}

// The encoders' plan against CiA's generic CiA 406 profile (kacanopen's 406.eds; 0x1000 0:
// no profile to hold against). The template leaves its position value 0x6004 with
// PDOMapping=0, so the plan's TPDO1 cannot carry it; with the flag set, it passes.
PlanReport check_encoder(const EdsDevice& eds) {
  auto shared = std::make_shared<const EdsDevice>(eds);
  Cia406Config c;
  c.eds.fill(shared);
  Offline o;
  const Cia406Encoder encoder(o.bus, c);
  return check_plan({&encoder.startup(0),
                     shared.get(),
                     "cia406 encoder 1 (node 11)",
                     "drivers.encoder.params",
                     od301::kProfileEncoder,
                     c.identity,
                     {}});
}

TEST(PlanCheck, AnEncodersPlanAgainstTheCia406Profile) {
  const std::string text = eds_text("cia406-generic-profile.eds");
  const PlanReport profile = check_encoder(parse_eds(text, "406.eds"));
  ASSERT_EQ(profile.errors.size(), 1U) << all(profile);
  EXPECT_NE(profile.errors[0].find("drivers.encoder.params: cia406 encoder 1 (node 11)"),
            std::string::npos);
  EXPECT_NE(profile.errors[0].find("maps 0x6004:00 Position Value, which the EDS says is not "
                                   "PDO-mappable"),
            std::string::npos)
      << profile.errors[0];
  const PlanReport r = check_encoder(parse_eds(with_key(text, "6004", "PDOMapping", "1"), "m.eds"));
  EXPECT_TRUE(r.ok()) << all(r);
  EXPECT_EQ(line_of(r, "write 0x1A00:01 = 0x60040020")->verdict, StepVerdict::kOk);
  EXPECT_EQ(line_of(r, "write 0x6200:00")->verdict, StepVerdict::kOk);
  EXPECT_EQ(line_of(r, "read 0x1000:00")->verdict, StepVerdict::kOk);
}

}  // namespace
}  // namespace rtms::drivers::canopen
