// The CANopen start-up's rules against devices that test them (issue 13): identity and
// scaling checked or taken from the device, PDO set-up that a device without RTR or with
// a fixed mapping accepts, the cycle (0x1006 and 0x60C2), the fault reactions and the
// config's extra writes, the encoders' measuring range and their alarms by SDO, and a
// failed encoder start-up tried again with a back-off — each through the drivers' cycle
// on the virtual clock, each with the message it leaves in the driver log.

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/canopen/device_setup.hpp"
#include "rtms/drivers/driver_log.hpp"

namespace rtms::drivers::testing {
namespace {

using canopen::AxisFault;
using canopen::PdoMapping;
using canopen::StartupError;

RigOptions encoders_only() {
  RigOptions o;
  o.servo = false;
  return o;
}

// --- Identity -------------------------------------------------------------------------

TEST(CanopenStartup, IdentityNameAndVersionsAreReadAndLogged) {
  CanRig rig;
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.encoder().set_log(log);
  ASSERT_TRUE(rig.start_up());
  const auto lines = drain(*log);
  // Each device's identity, and each drive's guard against a dead master.
  ASSERT_EQ(lines.size(), 18U) << ::testing::PrintToString(lines);
  EXPECT_TRUE(any_line(lines, {"cia402 axis 3 (node 3): CiA 402 device \"rtms simulated CiA 402 "
                               "servo drive\", hardware \"1.0\", software \"rtms-sim 1.0\", "
                               "vendor 0x0052544D, product 0x00000192, revision 0x00010000, "
                               "serial 0x00000003, rated torque 640 mN·m (0x6076) agrees"}))
      << ::testing::PrintToString(lines);
  EXPECT_TRUE(any_line(lines, {"cia406 encoder 1 (node 11): CiA 406 device \"rtms simulated CiA "
                               "406 absolute encoder\"",
                               "262144 counts/rev", "alarms and warnings read by SDO"}))
      << ::testing::PrintToString(lines);
  EXPECT_EQ(rig.servo().startup(0).text(canopen::slot::kTextName),
            "rtms simulated CiA 402 servo drive")
      << "a 34-byte name: a segmented upload";
}

TEST(CanopenStartup, ADeviceWithoutSegmentedTransferStartsWithoutItsName) {
  CanRig rig(drives_only());
  rig.drive(3).set_expedited_only(true);  // the name and software version are > 4 bytes
  ASSERT_TRUE(rig.enable());
  EXPECT_EQ(rig.servo().startup(3).text(canopen::slot::kTextName), "");
  EXPECT_EQ(rig.servo().startup(3).text(canopen::slot::kTextHardware), "1.0") << "expedited";
  EXPECT_EQ(rig.servo().startup(2).text(canopen::slot::kTextName),
            "rtms simulated CiA 402 servo drive");
}

TEST(CanopenStartup, ADeviceOfAnotherProfileIsRefused) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(1).set_device_type(0x0002'0196);  // an encoder where a drive should be
  rig.run(300);
  EXPECT_FALSE(rig.servo().started());
  const auto& a = rig.servo().axis(1);
  EXPECT_EQ(a.fault, AxisFault::kStartupFailed);
  EXPECT_EQ(a.startup_error, StartupError::kWrongDevice);
  EXPECT_EQ(a.startup_failed_index, 0x1000);
  EXPECT_TRUE(any_line(drain(*log), {"cia402 axis 2 (node 2): start-up failed",
                                     "0x1000:00 (device type) expected 402", "found 406"}));
  EXPECT_FALSE(rig.servo().status().enabled);
}

TEST(CanopenStartup, AnExpectedVendorOrProductRefusesAnotherDevice) {
  RigOptions o = drives_only();
  o.servo_config.identity.vendor_id = canopen::kSimVendorId;
  o.servo_config.identity.product_code = 402;
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(4).set_identity(0x0000'059A, 402, 0x0001'0000, 5);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(4).startup_error, StartupError::kWrongDevice);
  EXPECT_EQ(rig.servo().axis(4).startup_failed_index, 0x1018);
  EXPECT_EQ(rig.servo().axis(4).startup_failed_sub, 1);
  EXPECT_EQ(rig.servo().axis(3).fault, AxisFault::kNone) << "the right devices start";
  EXPECT_TRUE(any_line(drain(*log), {"node 5",
                                     "0x1018:01 (vendor id) expected 0x0052544D, "
                                     "found 0x0000059A"}));
}

// --- Scaling: 0x6076 ----------------------------------------------------------------

TEST(CanopenStartup, ARatedTorqueThatDiffersFromTheConfigIsRefusedWithTheMessage) {
  CanRig rig(drives_only());  // the config says 0.64 N·m on every axis
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(2).define(0x6076, 0, 700, 4, false);
  rig.run(300);
  const auto& a = rig.servo().axis(2);
  EXPECT_EQ(a.fault, AxisFault::kStartupFailed);
  EXPECT_EQ(a.startup_error, StartupError::kWrongScaling);
  EXPECT_EQ(a.rated_torque_mnm, 700U);
  const auto lines = drain(*log);
  EXPECT_TRUE(any_line(lines, {"cia402 axis 3 (node 3): start-up failed: the device's scaling "
                               "differs from the config: 0x6076:00 (motor rated torque (mN·m)) "
                               "expected 640, found 700"}))
      << ::testing::PrintToString(lines);
  ASSERT_TRUE(rig.servo().status().fault);
  rig.servo().enable();
  rig.run(50);
  EXPECT_FALSE(rig.servo().status().enabled) << "a refused drive never takes torque";
  for (std::size_t i = 0; i < canopen::kAxes; ++i) EXPECT_EQ(rig.drive(i).applied_permille(), 0);
}

TEST(CanopenStartup, ARatedTorqueWithinTheToleranceIsAccepted) {
  CanRig rig(drives_only());
  rig.drive(2).define(0x6076, 0, 650, 4, false);  // 1.6 % off, tolerance 2 %
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.servo().axis(2).fault, AxisFault::kNone);
}

TEST(CanopenStartup, ARatedTorqueLeftOutOfTheConfigIsTakenFromTheDrive) {
  RigOptions o = drives_only();
  o.servo_config.rated_torque_from_drive.fill(true);
  CanRig rig(o);
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    rig.drive(i).define(0x6076, 0, 1270, 4, false);  // the config's 0.64 is not used
  ASSERT_TRUE(rig.enable());
  EXPECT_DOUBLE_EQ(rig.servo().config().scale[3].rated_torque_nm, 1.27);
  // 0.635 N·m of motor torque at gear 50: 31.75 N·m on the joint, 500 ‰ of 1.27 N·m.
  JointVec t = JointVec::Zero();
  t[3] = 31.75 * rig.servo().config().scale[3].direction;
  rig.run(2, t);
  EXPECT_EQ(rig.drive(3).applied_permille(), 500);
}

// --- PDOs -------------------------------------------------------------------------

TEST(CanopenStartup, ADriveWithoutRtrKeepsBit30AndStarts) {
  CanRig rig(drives_only());
  for (std::size_t i = 0; i < canopen::kAxes; ++i) rig.drive(i).set_no_rtr(true);
  ASSERT_TRUE(rig.enable()) << "a COB-ID written with bit 30 clear is refused (0x06090030)";
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    EXPECT_EQ(rig.drive(i).get(0x1800, 1),
              canopen::cob::kPdoNoRtr | (0x180U + rig.drive(i).node()));
  EXPECT_EQ(rig.drive(0).get(0x1400, 1), 0x201U) << "an RTR-capable RPDO stays as it was";
}

TEST(CanopenStartup, ADriveWithAFixedMappingRunsOnItsOwnLayout) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  // Another order, the mode in the RPDO, no torque actual value in the TPDO.
  rig.drive(1).set_fixed_mapping({0x6060'0008, 0x6071'0010, 0x6040'0010},
                                 {0x6064'0020, 0x6041'0010});
  rig.drive(1).set_motor_angle_rad(2 * std::numbers::pi);  // one motor turn
  ASSERT_TRUE(rig.enable());
  const auto& a = rig.servo().axis(1);
  EXPECT_EQ(a.rpdo_mapping, PdoMapping::kFixed);
  EXPECT_EQ(a.tpdo_mapping, PdoMapping::kFixed);
  EXPECT_EQ(rig.servo().axis(0).tpdo_mapping, PdoMapping::kWanted);
  EXPECT_EQ(rig.drive(1).get(0x1A00, 1), 0x6064'0020U) << "left as the drive has it";
  EXPECT_EQ(a.position_counts, 131072) << "the position decoded from its own place";
  EXPECT_EQ(a.drive_state, canopen::DriveState::kOperationEnabled);
  JointVec t = JointVec::Zero();
  t[1] = -0.1 * 0.64 * 50;  // 100 ‰ (axis 2's direction is −1)
  rig.run(2, t);
  EXPECT_EQ(rig.drive(1).applied_permille(), 100) << "the torque reached its own place";
  EXPECT_EQ(rig.drive(1).get(0x6060, 0), 10U) << "the mode it maps is filled with 10";
  EXPECT_TRUE(any_line(drain(*log), {"axis 2", "RPDO1 mapping fixed by the drive (3 objects)",
                                     "TPDO1 mapping fixed by the drive (2 objects)"}));
}

TEST(CanopenStartup, AFixedMappingWithoutWhatIsNeededIsRefusedNamingTheObject) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(5).set_fixed_mapping({0x6040'0010, 0x6071'0010}, {0x6041'0010, 0x6077'0010});
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(5).startup_error, StartupError::kMappingUnusable);
  const auto lines = drain(*log);
  EXPECT_TRUE(any_line(lines, {"axis 6 (node 6)",
                               "0x1A00:00 (TPDO1 mapping) refused remapping "
                               "(0x06010002 attempt to write a read-only object) and its own "
                               "mapping of 2 objects lacks 0x6064:00 (position actual value)"}))
      << ::testing::PrintToString(lines);
}

TEST(CanopenStartup, AFixedRpdoWithAnObjectRtmsCannotFillIsRefused) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(0).define(0x2000, 0, 0, 2);
  rig.drive(0).set_fixed_mapping({0x6040'0010, 0x6071'0010, 0x2000'0010},
                                 {0x6041'0010, 0x6064'0020, 0x6077'0010});
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(0).startup_error, StartupError::kMappingUnusable);
  EXPECT_TRUE(any_line(drain(*log), {"axis 1", "carries an object rtms cannot fill: 0x2000:00"}));
}

// --- The cycle, the fault reactions, the extra writes -------------------------------------

TEST(CanopenStartup, TheCycleGoesTo0x1006And0x60C2AndTheFaultReactionsAreSet) {
  RigOptions o = drives_only();
  o.servo_config.cycle_period_us = 2500;
  o.servo_config.max_motor_speed_rpm = {3000, 3000, 3000, 4500, 4500, 4500};
  CanRig rig(o);
  ASSERT_TRUE(rig.start_up());
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    const SimCia402Drive& d = rig.drive(i);
    EXPECT_EQ(d.get(0x1006, 0), 2500U);
    EXPECT_EQ(d.get(0x60C2, 1), 25U) << "25 · 10^-4 s";
    EXPECT_EQ(static_cast<std::int8_t>(d.get(0x60C2, 2)), -4);
    EXPECT_EQ(d.get(0x605A, 0), 6U) << "quick stop: the ramp, then stay in quick stop active";
    EXPECT_EQ(d.get(0x605E, 0), 2U) << "fault reaction: slow down on the quick-stop ramp";
    EXPECT_EQ(d.get(0x6087, 0), 10000U);
    EXPECT_EQ(d.get(0x6080, 0), i < 3 ? 3000U : 4500U);
    EXPECT_EQ(d.get(0x60FE, 2), 1U) << "the brake output's mask: rtms's set brake acts";
    EXPECT_EQ(d.get(0x60FE, 1), 0U) << "the brake open";
  }
}

TEST(CanopenStartup, TheQuickStopDecelerationGoesTo0x6085InMotorCountsPerSecondSquared) {
  RigOptions o = drives_only();
  o.servo_config.quick_stop_decel_rad_s2 = {10, 10, 20, 0, 5, 5};
  o.servo_config.scale[0].gear_ratio = 100;
  CanRig rig(o);
  ASSERT_TRUE(rig.start_up());
  const double counts = o.servo_config.scale[2].counts_per_rev;
  EXPECT_EQ(rig.drive(0).get(0x6085, 0),
            static_cast<std::uint32_t>(std::lround(10 * 100 * counts / (2 * std::numbers::pi))))
      << "joint rad/s² · gear ratio · counts per motor revolution / 2π";
  const double gear = o.servo_config.scale[2].gear_ratio;
  EXPECT_EQ(rig.drive(2).get(0x6085, 0),
            static_cast<std::uint32_t>(std::lround(20 * gear * counts / (2 * std::numbers::pi))));
  EXPECT_EQ(rig.drive(3).get(0x6085, 0), 0x7FFF'FFFFU) << "0: not written, the drive's own";
}

TEST(CanopenStartup, InterpolationPeriodsAreTheCoarsestExactOnes) {
  using canopen::interpolation_period;
  const auto ip = [](std::uint32_t us) {
    const auto p = interpolation_period(us);
    return p ? std::pair{int{p->value}, int{p->index}} : std::pair{0, 0};
  };
  EXPECT_EQ(ip(1000), (std::pair{1, -3}));
  EXPECT_EQ(ip(2500), (std::pair{25, -4}));
  EXPECT_EQ(ip(250), (std::pair{25, -5}));
  EXPECT_EQ(ip(4000), (std::pair{4, -3}));
  EXPECT_EQ(ip(200000), (std::pair{2, -1}));
  EXPECT_EQ(ip(255), (std::pair{255, -6}));
  EXPECT_EQ(ip(1234), (std::pair{0, 0})) << "1234 µs has no value ≤ 255";
  canopen::Cia402Config c;
  c.cycle_period_us = 1234;
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

TEST(CanopenStartup, ADriveWithout0x60C2SkipsIt) {
  CanRig rig(drives_only());
  rig.drive(2).abort_sdo_on(0x60C2, 1, canopen::sdo::kAbortNoObject);
  rig.drive(2).abort_sdo_on(0x60C2, 2, canopen::sdo::kAbortNoObject);
  ASSERT_TRUE(rig.enable());
  EXPECT_EQ(rig.drive(2).get(0x1006, 0), 1000U);
}

TEST(CanopenStartup, ADriveThatRefusesAFaultReactionFailsNamingItAndTheAbort) {
  CanRig rig(drives_only());
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(3).abort_sdo_on(0x605E, 0, canopen::sdo::kAbortValueRange);
  rig.run(300);
  EXPECT_EQ(rig.servo().axis(3).startup_error, StartupError::kSdoAborted);
  EXPECT_EQ(rig.servo().axis(3).startup_abort_code, canopen::sdo::kAbortValueRange);
  EXPECT_TRUE(any_line(drain(*log), {"axis 4",
                                     "at 0x605E:00 (fault reaction option code): "
                                     "0x06090030 invalid value for parameter"}));
}

TEST(CanopenStartup, ExtraSdoWritesAreWrittenAndReadBack) {
  RigOptions o = drives_only();
  o.servo_config.sdo_writes = {{0x2100, 1, 2, 0x1234, 0x3F}, {0x2101, 0, 1, 7, 0b000110}};
  CanRig rig(o);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    rig.drive(i).define(0x2100, 1, 0, 2);
    rig.drive(i).define(0x2101, 0, 0, 1);
  }
  ASSERT_TRUE(rig.start_up());
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_EQ(rig.drive(i).get(0x2100, 1), 0x1234U);
    EXPECT_EQ(rig.drive(i).get(0x2101, 0), (i == 1 || i == 2) ? 7U : 0U) << "axes 2 and 3 only";
  }
}

TEST(CanopenStartup, AnExtraWriteTheDriveDoesNotKeepFailsItsReadBack) {
  RigOptions o = drives_only();
  o.servo_config.sdo_writes = {{0x2100, 1, 2, 0x1234, 0x01}};
  o.servo_config.state_timeout_ns = 5 * rt::kNsPerMs;
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(0).define(0x2100, 1, 0, 1);  // a 1-byte object: the drive takes the low byte
  rig.drive(0).abort_sdo_on(0x2100, 2, canopen::sdo::kAbortNoObject);
  rig.run(300);
  // The write of 2 bytes into a 1-byte object aborts (length); that is the failure named.
  EXPECT_EQ(rig.servo().axis(0).startup_error, StartupError::kSdoAborted);
  EXPECT_TRUE(any_line(drain(*log), {"axis 1", "at 0x2100:01", "0x06070010"}));
}

// --- Encoders -----------------------------------------------------------------------

TEST(CanopenStartup, AnEncoderWithA2To20RangeWrapsWithoutAJumpInQ) {
  RigOptions o = encoders_only();
  o.encoder_config.range_from_device.fill(true);
  CanRig rig(o);
  constexpr std::uint32_t kRange = 1U << 20;  // 4 turns of 2^18
  std::uint32_t counter = kRange - 40'000;    // just below the wrap point
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    rig.encoder_device(i).define(0x6002, 0, kRange, 4);
    rig.encoder_device(i).set_source([&counter] { return counter; });
  }
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.encoder().config().scale[0].range_counts, kRange) << "taken from 0x6002";
  rig.run(3);
  double last = rig.reading().q_rad[0];
  double largest_step = 0;
  bool wrapped = false;
  for (int k = 0; k < 40; ++k) {  // 2,000 counts a cycle: across the wrap and on
    counter += 2'000;
    rig.cycle();
    ASSERT_EQ(rig.read_status(), IoStatus::kOk);
    const double q = rig.reading().q_rad[0];
    largest_step = std::max(largest_step, std::fabs(q - last));
    last = q;
    wrapped = wrapped || rig.encoder().encoder(0).raw < 10'000;
  }
  EXPECT_TRUE(wrapped) << "the raw value went through 2^20 → 0";
  EXPECT_LT(largest_step, 2 * 2'000 * 2 * std::numbers::pi / 262144) << "no jump at the wrap";
}

TEST(CanopenStartup, AnEncoderRangeThatDiffersFromTheConfigIsRefused) {
  RigOptions o = encoders_only();
  o.encoder_config.scale[3].range_counts = 1U << 30;
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  for (std::size_t i = 0; i < canopen::kEncoders; ++i)
    rig.encoder_device(i).define(0x6002, 0, i == 3 ? 1U << 20 : 0U, 4);
  rig.run(300);
  EXPECT_FALSE(rig.encoder().encoder(3).running);
  EXPECT_EQ(rig.encoder().encoder(3).startup_error, StartupError::kWrongScaling);
  EXPECT_TRUE(rig.encoder().encoder(2).running);
  EXPECT_TRUE(any_line(drain(*log), {"cia406 encoder 4 (node 14): start-up failed",
                                     "0x6002:00 (total measuring range) expected 0x40000000, "
                                     "found 0x00100000"}));
}

TEST(CanopenStartup, AFailedEncoderStartupIsTriedAgainWithABackOffAndAMessageEachTime) {
  RigOptions o = encoders_only();
  o.encoder_config.retry_initial_ns = 10 * rt::kNsPerMs;
  o.encoder_config.retry_max_ns = 80 * rt::kNsPerMs;
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  rig.encoder_device(2).abort_sdo_on(0x1017, 0, canopen::sdo::kAbortGeneral);
  rig.run(600);
  const auto& s = rig.encoder().encoder(2);
  // Start-ups of ≈ 30 ms each, then waits of 10, 20, 40, 80, 80 … ms.
  EXPECT_GE(s.startup_failures, 4U);
  EXPECT_LE(s.startup_failures, 8U) << "not one reset per start-up's length";
  const auto lines = drain(*log);
  int failures = 0;
  for (const auto& l : lines)
    if (l.find("cia406 encoder 3 (node 13): start-up failed: SDO aborted by the node at "
               "0x1017:00 (producer heartbeat time): 0x08000000 general error; try ") == 0)
      ++failures;
  EXPECT_EQ(failures, static_cast<int>(s.startup_failures)) << ::testing::PrintToString(lines);
  EXPECT_TRUE(any_line(lines, {"; try 2 in 10 ms"}));
  EXPECT_TRUE(any_line(lines, {"; try 4 in 40 ms"}));
  EXPECT_TRUE(any_line(lines, {"in 80 ms"}));
  EXPECT_FALSE(any_line(lines, {"in 160 ms"})) << "capped at retry_max_ms";
  // One reset per try: the failed ones, and the one under way or waiting for its back-off.
  EXPECT_GE(rig.encoder_device(2).resets_received(), static_cast<int>(s.startup_failures));
  EXPECT_LE(rig.encoder_device(2).resets_received(), static_cast<int>(s.startup_failures) + 1);
}

TEST(CanopenStartup, AlarmsNotInTheTpdoAreReadBySdoOffTheCycle) {
  CanRig rig(encoders_only());  // map_alarms: false, the default
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.encoder_device(0).get(0x1A00, 0), 1U) << "position only";
  EXPECT_FALSE(rig.encoder().encoder(0).alarms_in_tpdo);
  rig.encoder_device(4).set_warnings(0x0004);
  rig.run(120);
  EXPECT_EQ(rig.encoder().encoder(4).warnings, 0x0004);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk) << "a warning leaves the reading good";
  rig.encoder_device(4).set_alarms(0x0001, /*emcy=*/false);
  rig.run(120);
  EXPECT_EQ(rig.encoder().encoder(4).alarms, 0x0001);
  EXPECT_EQ(rig.read_status(), IoStatus::kFault);
  // Two reads per 100 ms per encoder, each its own slot: 240 cycles ≈ 4–5 each.
  EXPECT_GE(rig.encoder().encoder(4).alarm_polls, 4U);
  EXPECT_LE(rig.encoder().encoder(4).alarm_polls, 6U);
}

TEST(CanopenStartup, AnEncoderThatCannotMapItsAlarmsFallsBackToPositionAndSdo) {
  RigOptions o = encoders_only();
  o.encoder_config.map_alarms = true;
  CanRig rig(o);
  rig.encoder_device(1).set_unmappable(0x6503);
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.encoder().encoder(1).tpdo_mapping, PdoMapping::kFallback);
  EXPECT_FALSE(rig.encoder().encoder(1).alarms_in_tpdo);
  EXPECT_EQ(rig.encoder_device(1).get(0x1A00, 0), 1U);
  EXPECT_TRUE(rig.encoder().encoder(0).alarms_in_tpdo);
  rig.encoder_device(1).set_alarms(0x0001, false);
  rig.run(120);
  EXPECT_EQ(rig.encoder().encoder(1).health, IoStatus::kFault) << "its alarms come by SDO";
}

TEST(CanopenStartup, AnEncoderWithAFixedMappingIsUsedAsItIs) {
  CanRig rig(encoders_only());
  rig.encoder_device(5).set_fixed_mapping({0x6505'0010, 0x6004'0020});
  rig.encoder_device(5).set_source([] { return 131072U; });  // half a turn
  ASSERT_TRUE(rig.start_up());
  rig.run(3);
  EXPECT_EQ(rig.encoder().encoder(5).tpdo_mapping, PdoMapping::kFixed);
  EXPECT_EQ(rig.encoder().encoder(5).raw, 131072U);
  EXPECT_NEAR(rig.reading().q_rad[5], -std::numbers::pi, 1e-9) << "direction −1, half a turn";
}

TEST(CanopenStartup, NoHeapCallInAnyPhaseOfTheNewStartup) {
  RigOptions o;
  o.encoder_config.map_alarms = true;
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.encoder().set_log(log);
  rig.drive(1).set_fixed_mapping({0x6060'0008, 0x6071'0010, 0x6040'0010},
                                 {0x6064'0020, 0x6041'0010});
  rig.drive(2).set_no_rtr(true);
  rig.encoder_device(1).set_unmappable(0x6503);
  rig.encoder_device(3).abort_sdo_on(0x1017, 0, canopen::sdo::kAbortGeneral);
  rt::AllocGuard guard;
  for (int k = 0; k < 400; ++k) rig.cycle(JointVec::Zero(), &guard);
  rig.servo().enable();
  for (int k = 0; k < 100; ++k) rig.cycle(JointVec::Constant(0.5), &guard);
  EXPECT_TRUE(rig.servo().status().enabled);
  EXPECT_EQ(guard.counts().allocations(), 0U)
      << "identity, segmented reads, fixed mappings, log lines, retries";
  EXPECT_GT(drain(*log).size(), 12U);
}

}  // namespace
}  // namespace rtms::drivers::testing
