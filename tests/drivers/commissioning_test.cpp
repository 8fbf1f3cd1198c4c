// Commissioning (commissioning.hpp): the bring-up reads every node and the objects the
// start-up would write without sending a PDO; a silent node is reset again and then
// named; drives that boot late start (the 10 s boot wait) and one that missed its first
// reset starts on the retry, logged; the jog's direction check passes a right sign and
// refuses a wrong one with both readings; the brake test refuses a drive without 0x60FE.

#include <gtest/gtest.h>

#include <functional>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/canopen/commissioning.hpp"
#include "rtms/drivers/driver_log.hpp"

namespace rtms::drivers::testing {
namespace {

using canopen::AxisScale;
using canopen::Bringup;
using canopen::BringupNode;
using canopen::Jog;
using canopen::JogLimits;
using canopen::JogOptions;

constexpr double kDeg = std::numbers::pi / 180.0;

bool contains(const std::vector<std::string>& lines, const std::string& part) {
  for (const auto& l : lines)
    if (l.find(part) != std::string::npos) return true;
  return false;
}

RigOptions devices_only() {
  RigOptions o;
  o.servo = false;
  o.encoders = false;
  return o;
}

// The six drives' and six encoders' plans, taken from drivers made for the purpose and
// let go again before anything was sent.
std::vector<BringupNode> rig_nodes(CanRig& rig) {
  std::vector<BringupNode> nodes;
  {
    canopen::Cia402Servo servo(rig.canopen_ptr(), rig_servo_config());
    for (std::size_t i = 0; i < canopen::kAxes; ++i)
      nodes.push_back({rig.canopen_ptr(), "can0", rig_servo_config().node_ids[i],
                       "cia402 axis " + std::to_string(i + 1), canopen::plan_of(servo.startup(i))});
  }
  {
    canopen::Cia406Encoder encoder(rig.canopen_ptr(), rig_encoder_config());
    for (std::size_t i = 0; i < canopen::kEncoders; ++i)
      nodes.push_back({rig.canopen_ptr(), "can0", rig_encoder_config().node_ids[i],
                       "cia406 encoder " + std::to_string(i + 1),
                       canopen::plan_of(encoder.startup(i))});
  }
  return nodes;
}

struct BringupRun {
  std::vector<std::string> progress, listing;
  std::vector<std::size_t> silent;
  std::string candump;
};

BringupRun run_bringup(CanRig& rig, canopen::BringupOptions options, int max_cycles) {
  BringupRun out;
  std::ostringstream log;
  rig.record_to(log);
  Bringup b(rig_nodes(rig), rig.clock(), options,
            [&](const std::string& l) { out.progress.push_back(l); });
  for (int k = 0; k < max_cycles && !b.step(); ++k) rig.cycle();
  for (std::size_t i = 0; i < b.nodes().size(); ++i)
    for (auto& l : canopen::describe_scan(b.nodes()[i], b.scans()[i])) out.listing.push_back(l);
  out.silent = b.silent_nodes();
  out.candump = log.str();
  return out;
}

// --- The bring-up ------------------------------------------------------------------------

TEST(Bringup, ListsEveryNodeWithItsIdentityAndThePlanAndSendsNoPdo) {
  CanRig rig(devices_only());
  const BringupRun r = run_bringup(rig, {}, 20000);
  EXPECT_TRUE(r.silent.empty());
  for (int node = 1; node <= 6; ++node) {
    EXPECT_TRUE(contains(r.listing, "node " + std::to_string(node) + " (cia402 axis " +
                                        std::to_string(node) + ", can0): identity: device type"))
        << node;
  }
  EXPECT_TRUE(contains(r.listing, "cia406 encoder 6, can0): identity"));
  // The value each write would replace: 0x6072 (max torque) as the drive has it now.
  EXPECT_TRUE(contains(r.listing, "write  0x6072:00 = 0x03E8 (1000) [optional]; now "));
  // Mode 10, and mode 4 where the drive refuses it (its branch), each with what it has now.
  EXPECT_TRUE(any_line(r.listing, {"write  0x6060:00 = 0x0A (10) [if refused: step ", "; now "}));
  EXPECT_TRUE(any_line(r.listing, {"write  0x6060:00 = 0x04 (4) [if refused: step ", "; now "}));
  // No RPDO (0x201…0x27F), no SYNC (0x080) and no NMT start: only resets and SDOs.
  std::istringstream in(r.candump);
  std::string line;
  int frames = 0;
  while (std::getline(in, line)) {
    ++frames;
    const auto hash = line.find('#');
    ASSERT_NE(hash, std::string::npos) << line;
    const auto id = std::stoul(line.substr(line.rfind(' ', hash) + 1, hash), nullptr, 16);
    EXPECT_FALSE(id >= 0x201 && id <= 0x27F) << line;
    EXPECT_NE(id, 0x080U) << line;
    if (id == 0) {
      EXPECT_EQ(line.substr(hash + 1, 2), "82") << "only reset communication: " << line;
    }
  }
  EXPECT_GT(frames, 12 * 20);
}

TEST(Bringup, ASilentNodeIsResetAgainThenNamed) {
  CanRig rig(devices_only());
  rig.drive(2).set_silent(true);
  canopen::BringupOptions o;
  o.boot_timeout_ns = 200 * rt::kNsPerMs;
  o.boot_retries = 2;
  const BringupRun r = run_bringup(rig, o, 20000);
  ASSERT_EQ(r.silent.size(), 1U);
  EXPECT_EQ(r.silent[0], 2U);
  EXPECT_TRUE(contains(r.progress,
                       "node 3 (cia402 axis 3, can0): no boot-up within 200 ms, NMT "
                       "reset again (retry 1 of 2)"));
  EXPECT_TRUE(contains(r.progress, "retry 2 of 2"));
  EXPECT_TRUE(contains(r.progress, "after 3 resets: not booted"));
  EXPECT_TRUE(contains(r.listing, "node 3 (cia402 axis 3, can0): NOT BOOTED"));
}

// --- The boot wait and its retry --------------------------------------------------------

TEST(BootWait, DrivesThatBootAfterThreeSecondsStart) {
  RigOptions o;
  o.encoders = false;
  o.servo_config.boot_retries = 0;  // the default wait alone, no retry to cover for it
  CanRig rig(o);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) rig.drive(i).set_boot_delay_ns(3 * rt::kNsPerS);
  // The constructor's reset has not gone out yet: the delay applies to it.
  EXPECT_TRUE(rig.start_up(5000));
  EXPECT_GE(rig.cycles(), 3000);
}

TEST(BootWait, ANodeThatMissedItsFirstResetStartsOnTheRetryLogged) {
  RigOptions o;
  o.encoders = false;
  o.servo_config.boot_timeout_ns = 2 * rt::kNsPerS;
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(0).set_silent(true);  // still powering up: deaf to the first reset
  rig.run(2500);
  rig.drive(0).set_silent(false);
  EXPECT_TRUE(rig.start_up(3000));
  std::vector<std::string> lines;
  LogLine l;
  while (log->pop(l)) lines.emplace_back(l.text());
  EXPECT_TRUE(contains(lines,
                       "cia402 axis 1 (node 1): no boot-up within 2000 ms, NMT reset again "
                       "(retry 1 of 2)"));
}

TEST(BootWait, WithoutRetriesTheSameNodeFailsItsStartup) {
  RigOptions o;
  o.encoders = false;
  o.servo_config.boot_timeout_ns = 2 * rt::kNsPerS;
  o.servo_config.boot_retries = 0;
  CanRig rig(o);
  rig.drive(0).set_silent(true);
  rig.run(2500);
  rig.drive(0).set_silent(false);
  EXPECT_FALSE(rig.start_up(3000));
  EXPECT_EQ(rig.servo().axis(0).startup_error, canopen::StartupError::kNoBootUp);
}

TEST(EnableSteps, ADriveThatHoldsAStepForASecondIsEnabledWithinTheDefault) {
  RigOptions o;
  o.encoders = false;
  CanRig rig(o);
  ASSERT_TRUE(rig.start_up());
  rig.drive(3).set_ignore_controlword(true);  // its brake releasing, its DC bus charging
  rig.servo().enable();
  rig.run(1000);
  EXPECT_FALSE(rig.servo().status().fault) << "1 s is within the 2 s enable-step timeout";
  rig.drive(3).set_ignore_controlword(false);
  EXPECT_TRUE(rig.run_until([&] { return rig.servo().status().enabled; }, 100));
}

// --- The direction check -----------------------------------------------------------------

AxisScale scale(double direction) {
  AxisScale s;
  s.counts_per_rev = 131072;
  s.gear_ratio = 100;
  s.direction = direction;
  return s;
}

TEST(DirectionCheck, TheSameWayByTheRatioPasses) {
  // 1° at the joint: 131072 · 100 / 360 counts.
  const auto v = canopen::judge_direction(0, scale(1), 36409, 1.0 * kDeg, {});
  EXPECT_TRUE(v.ok) << v.message;
}

TEST(DirectionCheck, OppositeWaysAreRefusedWithBothReadings) {
  const auto v = canopen::judge_direction(1, scale(-1), 36409, 1.0 * kDeg, {});
  EXPECT_FALSE(v.ok);
  EXPECT_NE(v.message.find("axis 2: the drive's 0x6064 moved +36409 counts (-1.000° at the joint"),
            std::string::npos)
      << v.message;
  EXPECT_NE(v.message.find("the joint encoder +1.000°"), std::string::npos) << v.message;
  EXPECT_NE(v.message.find("opposite ways"), std::string::npos) << v.message;
}

TEST(DirectionCheck, AWrongRatioAndNoMotionAreRefused) {
  EXPECT_FALSE(canopen::judge_direction(0, scale(1), 2 * 36409, 1.0 * kDeg, {}).ok);
  const auto still = canopen::judge_direction(0, scale(1), 10, 0.0, {});
  EXPECT_FALSE(still.ok);
  EXPECT_NE(still.message.find("too little motion"), std::string::npos);
}

TEST(BrakeCheck, MotionBeyondTheToleranceIsRefused) {
  EXPECT_TRUE(canopen::judge_brake(0, scale(1), 100, 0.01 * kDeg, {}).ok);
  const auto v = canopen::judge_brake(0, scale(1), 36409, 1.0 * kDeg, {});
  EXPECT_FALSE(v.ok);
  EXPECT_NE(v.message.find("moved with the brake closed"), std::string::npos);
}

// --- The jog on the rig -------------------------------------------------------------------

// The rig's drives and encoders started by the real drivers (the servo's 0x6072 at the
// jog's limit and its direction for axis 1 as given), the servo then let go, and the jog
// run to its verdict.
canopen::JogVerdict jog_on_rig(double servo_direction_axis1, bool brake_test,
                               const std::function<void(CanRig&, int)>& during = {}) {
  CanRig rig(devices_only());
  canopen::Cia402Config sc = rig_servo_config();
  sc.max_torque_permille = 50;
  sc.scale[0].direction = servo_direction_axis1;
  auto servo = std::make_unique<canopen::Cia402Servo>(rig.canopen_ptr(), sc);
  canopen::Cia406Encoder encoder(rig.canopen_ptr(), rig_encoder_config());
  JointReading reading;
  const auto tick = [&rig] {
    rig.clock().advance_ns(200 * rt::kNsPerUs);
    rig.step_devices();
    rig.clock().advance_ns(800 * rt::kNsPerUs);
  };
  bool running = false;
  for (int k = 0; k < 2000 && !running; ++k) {
    encoder.cycle_start();
    running = encoder.read(reading) == IoStatus::kOk && servo->started();
    servo->command(JointVec::Zero());
    tick();
  }
  EXPECT_TRUE(running);
  servo.reset();
  JogOptions o;
  o.axis = 0;
  o.torque_permille = 50;
  o.brake_test = brake_test;
  std::vector<std::string> progress;
  Jog jog(rig.canopen_ptr(), sc.node_ids, sc.scale[0], encoder, o,
          [&](const std::string& l) { progress.push_back(l); });
  for (int k = 0; k < 5000 && !jog.step(); ++k) {
    if (during) during(rig, k);
    tick();
  }
  EXPECT_TRUE(contains(progress, "operation enabled") || brake_test) << jog.verdict().message;
  return jog.verdict();
}

TEST(Jog, TheRightSignPassesTheDirectionCheck) {
  const auto v = jog_on_rig(1.0, false);
  EXPECT_TRUE(v.ok) << v.message;
  EXPECT_GT(std::abs(v.encoder_rad), 0.05 * kDeg);
}

TEST(Jog, AWrongSignIsRefusedWithBothReadings) {
  const auto v = jog_on_rig(-1.0, false);
  EXPECT_FALSE(v.ok);
  EXPECT_NE(v.message.find("the drive's 0x6064 moved"), std::string::npos) << v.message;
  EXPECT_NE(v.message.find("the joint encoder"), std::string::npos) << v.message;
  EXPECT_NE(v.message.find("opposite ways"), std::string::npos) << v.message;
}

TEST(Jog, AnEncoderLostDuringTheJogRefusesTheAxis) {
  const auto v = jog_on_rig(1.0, false, [](CanRig& rig, int k) {
    if (k == 20) rig.encoder_device(0).set_silent(true);
  });
  EXPECT_FALSE(v.ok);
  EXPECT_NE(v.message.find("the joint encoder's reading was lost"), std::string::npos) << v.message;
}

TEST(Jog, ABrakeTestOnADriveWithout60FEIsRefused) {
  const auto v = jog_on_rig(1.0, true, [](CanRig& rig, int k) {
    if (k == 0) rig.drive(0).abort_sdo_on(0x60FE, 2, canopen::sdo::kAbortNoObject);
  });
  EXPECT_FALSE(v.ok);
  EXPECT_NE(v.message.find("0x60FE:02"), std::string::npos) << v.message;
}

TEST(Jog, ABrakeThatDoesNotHoldFailsTheBrakeTest) {
  // The rig's drives take 0x60FE, but their one-mass plants have no brake: the small
  // torque moves the axis with the brake "closed", as a worn or unwired brake would.
  const auto v = jog_on_rig(1.0, true);
  EXPECT_FALSE(v.ok);
  EXPECT_NE(v.message.find("moved with the brake closed"), std::string::npos) << v.message;
}

}  // namespace
}  // namespace rtms::drivers::testing
