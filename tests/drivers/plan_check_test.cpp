// The drives' start-up plan held against real vendors' EDS files (tests/data/eds), and
// against copies of them with one object taken out or changed, generated here: what
// `rtms-slave --check-config` prints and refuses (canopen/plan_check.hpp).

#include "rtms/drivers/canopen/plan_check.hpp"

#include <gtest/gtest.h>

#include <fstream>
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
  Offline o;
  const Cia402Servo servo(o.bus, copley_config());
  EXPECT_EQ(r.steps.size(), servo.startup(0).step_count()) << "one line per step";
  // Objects Copley lacks that the start-up may do without: skipped, each a note.
  for (const char* absent : {"0x1400:05", "0x1029:01", "0x60FE:02"}) {
    const StepReport* s = line_of(r, absent);
    ASSERT_NE(s, nullptr) << absent;
    EXPECT_EQ(s->verdict, StepVerdict::kNote) << s->line;
  }
  const StepReport* decel = line_of(r, "write 0x6085:00");
  ASSERT_NE(decel, nullptr);
  EXPECT_EQ(decel->verdict, StepVerdict::kOk) << decel->line;
  // The fixed-mapping read-back is a branch Copley (remappable) does not take.
  const StepReport* fixed = line_of(r, "read 0x1A00:00");
  ASSERT_NE(fixed, nullptr);
  EXPECT_EQ(fixed->verdict, StepVerdict::kNotReached);
  const StepReport* word = line_of(r, "write 0x1A00:03 = 0x60770010");
  ASSERT_NE(word, nullptr);
  EXPECT_NE(word->line.find("maps 0x6077:00 Torque actual value (16 bits)"), std::string::npos)
      << word->line;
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
  // Copley without 0x60C2: the drive takes its cycle from 0x1006; the start-up skips it.
  const EdsDevice eds =
      parse_eds(without_object(eds_text("copley-accelnet.eds"), "60C2"), "no-60c2.eds");
  const PlanReport r = check_servo(eds, copley_config());
  EXPECT_TRUE(r.ok()) << all(r);
  const StepReport* s = line_of(r, "write 0x60C2:01");
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->verdict, StepVerdict::kNote);
  EXPECT_NE(s->line.find("skipped"), std::string::npos) << s->line;
}

TEST(PlanCheck, SignedLimitsReadAsTheirTypeAndThePeriodsFollowFromThem) {
  // EPOS2 writes 0x60C2:2's limits as 0xFD: INTEGER8 −3, whole milliseconds only.
  const EdsDevice epos2 = parse_eds(eds_text("maxon-epos2-347717.eds"), "epos2.eds");
  Cia402Config c;
  c.cycle_period_us = 2500;  // (25, −4)
  PlanReport r = check_servo(epos2, c);
  const StepReport* index = line_of(r, "write 0x60C2:02");
  ASSERT_NE(index, nullptr);
  EXPECT_EQ(index->verdict, StepVerdict::kError) << index->line;
  EXPECT_NE(index->line.find("writes -4, the EDS's limits are -3…-3"), std::string::npos)
      << index->line;
  c.cycle_period_us = 1000;  // (1, −3): what EPOS2 takes
  r = check_servo(epos2, c);
  EXPECT_EQ(line_of(r, "write 0x60C2:01")->verdict, StepVerdict::kOk);
  EXPECT_EQ(line_of(r, "write 0x60C2:02")->verdict, StepVerdict::kOk);

  const AcceptedPeriods p = eds_periods(epos2);
  EXPECT_TRUE(p.has_object);
  EXPECT_TRUE(p.accepts(1000));
  EXPECT_FALSE(p.accepts(2000));
  EXPECT_FALSE(p.accepts(2500));
  EXPECT_NE(describe_periods(p, 2500).find("1000…1000 us in steps of 1000 us"), std::string::npos);
  EXPECT_NE(describe_periods(p, 2500).find("NOT accepted"), std::string::npos);
  // Elmo: index −6…−2 — 2500 µs is (25, −4), accepted; 0.5 µs steps are not.
  const AcceptedPeriods elmo = eds_periods(parse_eds(eds_text("elmo-gold.eds"), "elmo.eds"));
  EXPECT_EQ(elmo.index_lo, -6);
  EXPECT_EQ(elmo.index_hi, -2);
  EXPECT_TRUE(elmo.accepts(2500));
  EXPECT_TRUE(elmo.accepts(1000));
  EXPECT_FALSE(elmo.accepts(2'560'000));  // 256 × 10^−2 s: past the value's 255
}

TEST(PlanCheck, AModeThe6502DoesNotOfferIsRefused) {
  // Technosoft's iPOS: 0x6502 = 0x001F0065, no cyclic synchronous torque (bit 9).
  const EdsDevice eds = parse_eds(eds_text("technosoft-ipos-v1.04.eds"), "ipos.eds");
  const PlanReport r = check_servo(eds);
  const StepReport* mode = line_of(r, "write 0x6060:00");
  ASSERT_NE(mode, nullptr);
  EXPECT_EQ(mode->verdict, StepVerdict::kError) << mode->line;
  EXPECT_NE(mode->line.find("does not offer it (bit 9 clear)"), std::string::npos) << mode->line;
}

TEST(PlanCheck, MappingWordsAreHeldAgainstTheMappedObjects) {
  const std::string copley = eds_text("copley-accelnet.eds");
  // A 32-bit torque actual value (AKD2G's): the 16-bit entry is refused, after the count
  // went to 0 — the start-up would read back an empty mapping.
  {
    const PlanReport r = check_servo(
        parse_eds(with_key(copley, "6077", "DataType", "4"), "wide.eds"), copley_config());
    ASSERT_FALSE(r.ok());
    const StepReport* word = line_of(r, "write 0x1A00:03");
    EXPECT_EQ(word->verdict, StepVerdict::kError);
    EXPECT_NE(word->line.find("maps 16 bits of 0x6077:00"), std::string::npos) << word->line;
    EXPECT_NE(word->line.find("INTEGER32 (32 bits)"), std::string::npos) << word->line;
    EXPECT_NE(word->line.find("empty mapping"), std::string::npos) << word->line;
  }
  // Not PDO-mappable.
  {
    const PlanReport r = check_servo(
        parse_eds(with_key(copley, "6071", "PDOMapping", "0"), "nomap.eds"), copley_config());
    const StepReport* word = line_of(r, "write 0x1600:02");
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
