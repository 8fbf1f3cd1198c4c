// The CiA 402 start-up adapting to the drive it meets (issue 30): 0x60C2 within the
// drive's limits, the torque mode its 0x6502 offers, 0x6071/0x6077 of the size it has,
// the config's vendor writes before the scaling check, and a refused mapping entry named —
// from the drive's EDS when the config gives one, else from the drive's answers, each
// against the simulated drive made to answer as a real one does, each with the line it
// leaves in the driver log.

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/canopen/device_setup.hpp"
#include "rtms/drivers/canopen/eds.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/rt/alloc_guard.hpp"

namespace rtms::drivers::testing {
namespace {

using canopen::AxisPlan;
using canopen::PdoMapping;
using canopen::StartupError;
namespace sdo = canopen::sdo;

/// A drive's EDS with the objects this file's rules read, and `extra` sections (CiA 306).
std::shared_ptr<const canopen::EdsDevice> eds_with(const std::string& extra,
                                                   const std::string& target_type = "0x0003",
                                                   const std::string& actual_type = "0x0003") {
  const std::string text =
      "[DeviceInfo]\nVendorName=Test Motion\n\n"
      "[6071]\nParameterName=Target torque\nDataType=" +
      target_type +
      "\nAccessType=rww\nPDOMapping=1\n\n"
      "[6077]\nParameterName=Torque actual value\nDataType=" +
      actual_type + "\nAccessType=ro\nPDOMapping=1\n\n" + extra;
  return std::make_shared<const canopen::EdsDevice>(canopen::parse_eds(text, "test.eds"));
}

const std::string kModesCst =
    "[6502]\nParameterName=Supported drive modes\nDataType=0x0007\n"
    "AccessType=ro\nDefaultValue=0x000003ED\n\n";
const std::string kModesPtOnly =
    "[6502]\nParameterName=Supported drive modes\nDataType=0x0007\n"
    "AccessType=ro\nDefaultValue=0x0000000D\n\n";
// Technosoft iPOS v1.04: no torque mode at all.
const std::string kModesNoTorque =
    "[6502]\nParameterName=Supported drive modes\n"
    "DataType=0x0007\nAccessType=ro\nDefaultValue=0x001F0065\n\n";

std::string period_object(const std::string& sub2_limits) {
  return "[60C2]\nParameterName=Interpolation time period\nObjectType=0x9\nSubNumber=3\n\n"
         "[60C2sub0]\nParameterName=n\nDataType=0x0005\nAccessType=ro\nDefaultValue=2\n\n"
         "[60C2sub1]\nParameterName=value\nDataType=0x0005\nAccessType=rww\nDefaultValue=1\n\n"
         "[60C2sub2]\nParameterName=index\nDataType=0x0002\nAccessType=rww\nDefaultValue=-3\n" +
         sub2_limits + "\n";
}

bool plan_has(const canopen::NodeStartup& st, std::uint16_t index, std::uint8_t sub) {
  for (std::size_t k = 0; k < st.step_count(); ++k)
    if (st.step_at(k).index == index && st.step_at(k).sub == sub) return true;
  return false;
}

// --- Objects CiA 402 and CiA 301 make optional ------------------------------------------

TEST(Cia402Adapt, ADriveWithoutMaxTorqueCyclePeriodOrQuickStopOptionStartsAndSaysWhatActs) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  // ZeroErr's eDriver has neither 0x6072 nor 0x605A, maxon's EPOS4 no 0x1006: each is
  // optional, and what acts instead is logged.
  for (const std::uint16_t index :
       {std::uint16_t{0x6072}, std::uint16_t{0x605A}, std::uint16_t{0x1006}})
    rig.drive(2).abort_sdo_on(index, 0, canopen::sdo::kAbortNoObject);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(2).phase, canopen::AxisPhase::kReady);
  const auto lines = drain(*log);
  EXPECT_TRUE(any_line(
      lines, {"axis 3 (node 3)", "0x6072 (max torque) not on the drive", "max_torque_permille"}))
      << ::testing::PrintToString(lines);
  EXPECT_TRUE(any_line(lines, {"axis 3 (node 3)",
                               "0x605A (quick stop option code) not on the "
                               "drive",
                               "dropping a gravity-loaded axis"}))
      << ::testing::PrintToString(lines);
  EXPECT_FALSE(any_line(lines, {"axis 1 (node 1)", "not on the drive: its own torque limit"}))
      << "a drive that has 0x6072 gets no such line";
}

// --- A refused mapping entry is named ---------------------------------------------------

TEST(Cia402Adapt, ARefusedTpdoEntryIsNamedWithItsAbortNotAsAnEmptyMapping) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  // The drive takes the remap (count 0 written) but cannot map its position: the mapping
  // is then empty, not the drive's own, and "its own mapping of 0 objects lacks the
  // statusword" would send the reader looking for the wrong thing.
  rig.drive(3).set_unmappable(0x6064);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(3).startup_error, StartupError::kMappingRefused);
  const auto lines = drain(*log);
  EXPECT_TRUE(any_line(lines, {"axis 4 (node 4)",
                               "TPDO1 mapping: the drive refused 0x6064:00 (position actual "
                               "value), 32 bit (abort 0x06040041 object cannot be mapped to "
                               "the PDO)"}))
      << ::testing::PrintToString(lines);
  EXPECT_FALSE(any_line(lines, {"lacks"})) << ::testing::PrintToString(lines);
}

TEST(Cia402Adapt, ARefusedRpdoEntryIsNamedToo) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(0).set_unmappable(0x6040);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(0).startup_error, StartupError::kMappingRefused);
  EXPECT_EQ(rig.servo().axis(0).startup_failed_index, 0x1600);
  EXPECT_TRUE(any_line(drain(*log), {"RPDO1 mapping: the drive refused 0x6040:00 (controlword), "
                                     "16 bit (abort 0x06040041"}));
}

TEST(Cia402Adapt, WithAnEdsTheTorqueActualValueIsNamedWhenTheDriveRefusesIt) {
  RigOptions o = drives_only();
  o.servo_config.eds[2] = eds_with(kModesCst);  // says 0x6077 is a mappable INTEGER16
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(2).set_unmappable(0x6077);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(2).startup_error, StartupError::kMappingRefused);
  EXPECT_TRUE(any_line(drain(*log), {"TPDO1 mapping: the drive refused 0x6077:00 (torque actual "
                                     "value), 16 bit (abort 0x06040041"}));
}

// --- Torque objects of the size the drive has ------------------------------------------

TEST(Cia402Adapt, WithoutAnEdsA32BitTargetTorqueIsMappedOnTheRefusalAndPackedSignExtended) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  SimCia402Drive& d = rig.drive(1);
  d.define(0x6071, 0, 0, 4);         // INTEGER32 (Kollmorgen AKD2G)
  d.define(0x6077, 0, 0, 4, false);  // the 16-bit entry is refused: 0x06040041
  ASSERT_TRUE(rig.enable());
  const auto& a = rig.servo().axis(1);
  EXPECT_EQ(a.rpdo_mapping, PdoMapping::kFallback);
  EXPECT_EQ(a.tpdo_mapping, PdoMapping::kFallback);
  EXPECT_EQ(d.get(0x1600, 2), 0x6071'0020U);
  EXPECT_EQ(d.get(0x1A00, 0), 2U) << "a 32-bit torque actual value does not fit: left out";
  EXPECT_EQ(a.target_torque_bits, 32);
  EXPECT_EQ(a.torque_actual_bits, 0);
  EXPECT_EQ(rig.servo().axis(0).target_torque_bits, 16) << "the other drives as they were";
  JointVec t = JointVec::Zero();
  t[1] = 0.1 * 0.64 * 50;  // 100 ‰, axis 2's direction −1: −100 ‰ at the drive
  rig.run(3, t);
  EXPECT_EQ(d.get(0x6071, 0), static_cast<std::uint32_t>(-100)) << "sign-extended to 32 bit";
  EXPECT_EQ(d.applied_permille(), -100);
  EXPECT_TRUE(any_line(drain(*log), {"axis 2", "target torque 32 bit, torque actual not mapped"}));
}

TEST(Cia402Adapt, WithAnEdsTheTorqueObjectsTakeItsDataTypes) {
  RigOptions o = drives_only();
  o.servo_config.eds[4] = eds_with(kModesCst, "0x0004", "0x0004");
  CanRig rig(o);
  const AxisPlan& p = rig.servo().plan(4);
  EXPECT_TRUE(p.from_eds);
  EXPECT_EQ(p.target_torque_bits, 32);
  EXPECT_EQ(p.torque_actual_bits, 0);
  EXPECT_FALSE(p.torque_size_at_start_up);
  SimCia402Drive& d = rig.drive(4);
  d.define(0x6071, 0, 0, 4);
  d.define(0x6077, 0, 0, 4, false);
  ASSERT_TRUE(rig.enable());
  EXPECT_EQ(rig.servo().axis(4).rpdo_mapping, PdoMapping::kWanted) << "no 16-bit try first";
  EXPECT_EQ(d.get(0x1600, 2), 0x6071'0020U);
  EXPECT_EQ(d.get(0x1A00, 0), 2U);
}

TEST(Cia402Adapt, AnEdsWithoutAMappableTargetTorqueIsRefusedAtConstruction) {
  RigOptions o = drives_only();
  o.servo_config.eds[0] = std::make_shared<const canopen::EdsDevice>(
      canopen::parse_eds("[DeviceInfo]\nVendorName=Faulhaber\n", "mcbl.eds"));
  try {
    CanRig rig(o);
    ADD_FAILURE() << "constructed";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("axis 1 (node 1, EDS mcbl.eds): 0x6071 (target torque) "
                                         "is not in its EDS"),
              std::string::npos)
        << e.what();
  }
}

// --- The mode ------------------------------------------------------------------------

TEST(Cia402Adapt, ADriveWithout0x6502GetsModeTenAndSaysSo) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  ASSERT_TRUE(rig.enable());
  EXPECT_EQ(rig.servo().axis(0).mode, 10);
  EXPECT_EQ(rig.drive(0).get(0x6060, 0), 10U);
  EXPECT_TRUE(any_line(drain(*log), {"axis 1",
                                     "mode 10 (cyclic synchronous torque), target torque 16 bit, "
                                     "torque actual 16 bit, 0x60C2 = 1 × 10^-3 s"}));
}

TEST(Cia402Adapt, ADriveWhose0x6502OffersOnlyProfileTorqueGetsModeFour) {
  CanRig rig(drives_only());
  rig.drive(2).define(0x6502, 0, 0x0000'000D, 4, false);  // PP, PV, TQ
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.drive(2).get(0x6060, 0), 4U);
  EXPECT_EQ(rig.servo().axis(2).mode, 4);
  EXPECT_EQ(rig.drive(3).get(0x6060, 0), 10U);
}

TEST(Cia402Adapt, ADriveWithout0x6502ThatRefusesModeTenGetsModeFour) {
  CanRig rig(drives_only());
  rig.drive(5).abort_sdo_write_of(0x6060, 0, 10, sdo::kAbortValueRange);
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.drive(5).get(0x6060, 0), 4U);
  EXPECT_EQ(rig.servo().axis(5).mode, 4);
}

TEST(Cia402Adapt, InProfileTorqueBit12IsNotTakenForNotFollowing) {
  // The simulated drive sets bit 12 in mode 10 only: in mode 4 CiA 402 gives it no
  // meaning, so a drive in profile torque must not fault for it.
  CanRig rig(drives_only());
  rig.drive(1).define(0x6502, 0, 0x0000'0008, 4, false);
  ASSERT_TRUE(rig.enable());
  rig.run(50);
  EXPECT_EQ(rig.servo().axis(1).fault, canopen::AxisFault::kNone);
  EXPECT_TRUE(rig.servo().status().enabled);
}

TEST(Cia402Adapt, ADriveWithoutATorqueModeIsRefusedNaming0x6502AndItsValue) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(4).define(0x6502, 0, 0x001F'0065, 4, false);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(4).startup_error, StartupError::kUnsupported);
  EXPECT_EQ(rig.servo().axis(4).startup_failed_index, 0x6502);
  const auto lines = drain(*log);
  EXPECT_TRUE(any_line(lines, {"axis 5 (node 5)",
                               "0x6502:00 (supported drive modes) = 0x001F0065: the drive offers "
                               "neither cyclic synchronous torque (bit 9) nor profile torque"}))
      << ::testing::PrintToString(lines);
  EXPECT_EQ(rig.drive(4).get(0x6060, 0), 0U) << "no mode written";
}

TEST(Cia402Adapt, ADriveThatRefusesBothTorqueModesIsRefusedNamingTheFix) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(0).abort_sdo_write_of(0x6060, 0, 10, sdo::kAbortValueRange);
  rig.drive(0).abort_sdo_write_of(0x6060, 0, 4, sdo::kAbortValueRange);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(0).startup_error, StartupError::kUnsupported);
  EXPECT_TRUE(any_line(drain(*log), {"0x6060:00 (modes of operation) refused (abort 0x06090030",
                                     "neither mode 10 (cyclic synchronous torque) nor mode 4"}));
}

TEST(Cia402Adapt, WithAnEdsThe0x6502DefaultDecidesTheModeAtConstruction) {
  RigOptions o = drives_only();
  o.servo_config.eds[0] = eds_with(kModesCst);
  o.servo_config.eds[1] = eds_with(kModesPtOnly);
  o.servo_config.eds[2] = eds_with("");  // Elmo: 0x6502 without a default… here none at all
  CanRig rig(o);
  EXPECT_EQ(rig.servo().plan(0).mode, 10);
  EXPECT_FALSE(rig.servo().plan(0).mode_at_start_up);
  EXPECT_FALSE(plan_has(rig.servo().startup(0), 0x6502, 0)) << "nothing to ask the drive";
  EXPECT_EQ(rig.servo().plan(1).mode, 4);
  EXPECT_TRUE(rig.servo().plan(2).mode_at_start_up);
  EXPECT_FALSE(plan_has(rig.servo().startup(2), 0x6502, 0)) << "not in its EDS: not read";
  EXPECT_TRUE(plan_has(rig.servo().startup(3), 0x6502, 0)) << "no EDS: read";
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.drive(1).get(0x6060, 0), 4U);
  EXPECT_EQ(rig.servo().axis(1).mode, 4);
  EXPECT_EQ(rig.drive(0).get(0x6060, 0), 10U);
  EXPECT_NE(canopen::describe(rig.servo().plan(1)).find("mode 4 (profile torque)"),
            std::string::npos);
}

TEST(Cia402Adapt, AnEdsWithoutATorqueModeIsRefusedAtConstructionNamingTheValue) {
  RigOptions o = drives_only();
  o.servo_config.eds[3] = eds_with(kModesNoTorque);
  try {
    CanRig rig(o);
    ADD_FAILURE() << "constructed";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("axis 4 (node 4, EDS test.eds): 0x6502 (supported drive modes) = "
                     "0x001F0065 in its EDS offers neither"),
              std::string::npos)
        << m;
  }
}

// --- 0x60C2 within the drive's limits ----------------------------------------------------

TEST(Cia402Adapt, WithAnEdsThePeriodIsThePairItsLimitsAllow) {
  // maxon EPOS2: index 0xFD..0xFD (−3 only, as an unsigned byte); Elmo: −6..−2.
  const auto epos2 = eds_with(period_object("LowLimit=0xFD\nHighLimit=0xFD\n"));
  const auto elmo = eds_with(period_object("LowLimit=-6\nHighLimit=-2\n"));
  const auto p = canopen::interpolation_period(2000, *epos2);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->value, 2);
  EXPECT_EQ(p->index, -3);
  EXPECT_FALSE(canopen::interpolation_period(2500, *epos2)) << "2.5 ms is no whole ms";
  const auto q = canopen::interpolation_period(100000, *elmo);
  ASSERT_TRUE(q);
  EXPECT_EQ(q->value, 10);
  EXPECT_EQ(q->index, -2) << "index −1 is outside Elmo's limits: 10 × 10^-2 s";
  EXPECT_EQ(canopen::accepted_periods(*epos2), "1000…255000 us in steps of 1000 us (index -3)");
  const auto ranges = canopen::accepted_interpolation_ranges(*elmo);
  ASSERT_TRUE(ranges);
  EXPECT_EQ(ranges->size(), 5U);
  EXPECT_FALSE(canopen::accepted_interpolation_ranges(*eds_with("")))
      << "no 0x60C2: the drive's cycle is 0x1006's";
}

TEST(Cia402Adapt, AnEdsThatCannotTakeThePeriodIsRefusedAtConstructionListingWhatItTakes) {
  RigOptions o = drives_only();
  o.servo_config.cycle_period_us = 2500;
  o.servo_config.eds[5] = eds_with(kModesCst + period_object("LowLimit=0xFD\nHighLimit=0xFD\n"));
  try {
    CanRig rig(o);
    ADD_FAILURE() << "constructed";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("axis 6 (node 6, EDS test.eds): 0x60C2 (interpolation time period) cannot "
                     "give the loop period 2500 us within its EDS's limits; the drive takes "
                     "1000…255000 us in steps of 1000 us (index -3): set loop.period_us"),
              std::string::npos)
        << m;
  }
}

TEST(Cia402Adapt, WithAnEdsThePlanWritesItsPairOrLeaves0x60C2Out) {
  RigOptions o = drives_only();
  o.servo_config.cycle_period_us = 10000;
  o.servo_config.eds[0] = eds_with(kModesCst + period_object("LowLimit=-6\nHighLimit=-3\n"));
  o.servo_config.eds[1] = eds_with(kModesCst);
  CanRig rig(o);
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.drive(0).get(0x60C2, 1), 10U);
  EXPECT_EQ(static_cast<std::int8_t>(rig.drive(0).get(0x60C2, 2)), -3);
  EXPECT_FALSE(plan_has(rig.servo().startup(1), 0x60C2, 1)) << "not in its EDS";
  EXPECT_FALSE(rig.servo().axis(1).period_written);
  EXPECT_EQ(rig.drive(2).get(0x60C2, 1), 1U) << "no EDS: the coarsest exact pair";
  EXPECT_EQ(static_cast<std::int8_t>(rig.drive(2).get(0x60C2, 2)), -2);
}

TEST(Cia402Adapt, WithoutAnEdsARefusedIndexIsTriedAgainInWholeMilliseconds) {
  RigOptions o = drives_only();
  o.servo_config.cycle_period_us = 10000;  // 1 × 10^-2 s preferred
  CanRig rig(o);
  rig.drive(3).abort_sdo_write_of(0x60C2, 2, 0xFE, sdo::kAbortValueRange);  // −2 refused
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.drive(3).get(0x60C2, 1), 10U);
  EXPECT_EQ(static_cast<std::int8_t>(rig.drive(3).get(0x60C2, 2)), -3);
  const auto& a = rig.servo().axis(3);
  EXPECT_TRUE(a.period_written);
  EXPECT_EQ(a.period.value, 10);
  EXPECT_EQ(a.period.index, -3);
  EXPECT_EQ(rig.servo().axis(0).period.index, -2);
}

TEST(Cia402Adapt, WithoutAnEdsARefusedPeriodThatIsNoWholeMillisecondNamesTheFix) {
  RigOptions o = drives_only();
  o.servo_config.cycle_period_us = 2500;
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  // Nanotec, Delta: index −3 only.
  rig.drive(2).abort_sdo_write_of(0x60C2, 2, 0xFC, sdo::kAbortValueRange);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(2).startup_error, StartupError::kUnsupported);
  EXPECT_EQ(rig.servo().axis(2).startup_failed_index, 0x60C2);
  const auto lines = drain(*log);
  EXPECT_TRUE(any_line(lines, {"axis 3",
                               "0x60C2:02 (interpolation time index) refused (abort "
                               "0x06090030",
                               "not as 25 × 10^-4 s, and it is not a whole number of ms",
                               "set loop.period_us to a whole number of ms"}))
      << ::testing::PrintToString(lines);
}

TEST(Cia402Adapt, WithoutAnEdsAPeriodRefusedBothWaysNamesTheFix) {
  RigOptions o = drives_only();
  o.servo_config.cycle_period_us = 10000;
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(1).abort_sdo_write_of(0x60C2, 2, 0xFE, sdo::kAbortValueRange);
  rig.drive(1).abort_sdo_write_of(0x60C2, 1, 10, sdo::kAbortValueRange);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(1).startup_error, StartupError::kUnsupported);
  EXPECT_TRUE(any_line(drain(*log), {"0x60C2:01 (interpolation time period value) refused",
                                     "neither as 1 × 10^-2 s nor as 10 × 10^-3 s"}));
}

// --- The config's vendor writes before the scaling check --------------------------------

TEST(Cia402Adapt, AConfigCanSet0x6076OnADriveThatShipsItZero) {
  RigOptions o = drives_only();
  o.servo_config.sdo_writes.push_back({0x6076, 0, 4, 640, 1U << 0});
  CanRig rig(o);
  rig.drive(0).define(0x6076, 0, 0, 4);  // Elmo's default
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.servo().axis(0).rated_torque_mnm, 640U);
}

TEST(Cia402Adapt, AWrongDeviceGetsNoneOfTheConfigsVendorWrites) {
  RigOptions o = drives_only();
  o.servo_config.sdo_writes.push_back({0x2100, 0, 2, 7, 0x3F});
  o.servo_config.identity.vendor_id = 0x0000'009A;  // Elmo's
  CanRig rig(o);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) rig.drive(i).define(0x2100, 0, 0, 2);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(0).startup_error, StartupError::kWrongDevice);
  const auto& writes = rig.drive(0).sdo_writes();
  EXPECT_TRUE(std::none_of(writes.begin(), writes.end(), [](const auto& w) {
    return (w.first >> 8) == 0x2100;
  })) << "a vendor's setting written to another vendor's device";
}

// --- What was decided, for the logs, the table and the check -----------------------------

TEST(Cia402Adapt, ThePlanSaysWhatItLeavesToTheDrive) {
  RigOptions o = drives_only();
  o.servo_config.cycle_period_us = 10000;
  CanRig rig(o);
  const std::string d = canopen::describe(rig.servo().plan(0));
  EXPECT_NE(d.find("0x60C2 = 1 × 10^-2 s (10 × 10^-3 s on a refusal)"), std::string::npos) << d;
  EXPECT_NE(d.find("no EDS"), std::string::npos) << d;
}

TEST(Cia402Adapt, EveryBranchOfTheAdaptingStartupAllocatesNothing) {
  RigOptions o = drives_only();
  o.servo_config.cycle_period_us = 10000;
  CanRig rig(o);
  rig.drive(0).define(0x6502, 0, 0x0000'0008, 4, false);                    // mode 4 by 0x6502
  rig.drive(1).abort_sdo_write_of(0x6060, 0, 10, sdo::kAbortValueRange);    // 4 on a refusal
  rig.drive(2).abort_sdo_write_of(0x60C2, 2, 0xFE, sdo::kAbortValueRange);  // index −3
  rig.drive(3).define(0x6071, 0, 0, 4);                                     // 32-bit torque
  rig.drive(3).define(0x6077, 0, 0, 4, false);
  rig.drive(4).define(0x6502, 0, 0x0000'0065, 4, false);  // refused
  rig.drive(5).set_unmappable(0x6064);                    // refused entry
  auto log = std::make_shared<DriverLog>();               // the failures' and the plan's lines too
  rig.servo().set_log(log);
  rt::AllocGuard guard;
  for (int k = 0; k < 300; ++k) rig.cycle(JointVec::Zero(), &guard);
  for (std::size_t i = 0; i < 4; ++i)
    EXPECT_EQ(rig.servo().axis(i).phase, canopen::AxisPhase::kReady) << i;
  EXPECT_EQ(rig.servo().axis(4).startup_error, StartupError::kUnsupported);
  EXPECT_EQ(rig.servo().axis(5).startup_error, StartupError::kMappingRefused);
  EXPECT_TRUE(rt::AllocGuard::hooks_active());
  EXPECT_EQ(guard.counts().allocations(), 0U);
  EXPECT_TRUE(any_line(drain(*log), {"axis 6", "TPDO1 mapping: the drive refused 0x6064:00"}));
}

}  // namespace
}  // namespace rtms::drivers::testing
