// The MuJoCo arm against rtms's kinematics, its load errors, and allocation-free steps.

#include "rtms/sim/sim_arm.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <fstream>

#include "random_poses.hpp"
#include "rtms/kinematics/hp3j.hpp"
#include "rtms/registry/registry.hpp"
#include "rtms/rt/alloc_guard.hpp"

namespace rtms::drivers {
namespace {

const std::string kModel = std::string(RTMS_SOURCE_DIR) + "/config/hp3j.xml";

TEST(SimArm, ToolPointEqualsForwardKinematics) {
  SimArm arm({kModel});
  const kinematics::Hp3j fk;
  double worst_p = 0.0, worst_R = 0.0;
  for (const auto& q : testing::random_hp3j_poses(1'000, 4242)) {
    arm.set_state(q);
    kinematics::Vec3 p;
    kinematics::Mat3 R;
    arm.tool_pose(p, R);
    const kinematics::Pose t = fk.fk(q);
    worst_p = std::max(worst_p, (p - t.p).cwiseAbs().maxCoeff());
    worst_R = std::max(worst_R, (R - t.R).cwiseAbs().maxCoeff());
  }
  RecordProperty("worst_position_m", ::testing::PrintToString(worst_p));
  std::printf("worst_position_m = %.3e\n", worst_p);
  EXPECT_LE(worst_p, 1e-9);
  EXPECT_LE(worst_R, 1e-9);
}

TEST(SimArm, LoadErrorsNameTheFileAndMujocosMessage) {
  try {
    SimArm arm({"/nonexistent/hp3j.xml"});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/hp3j.xml"), std::string::npos) << e.what();
  }
  const std::string bad = ::testing::TempDir() + "/bad.xml";
  std::ofstream(bad) << "<mujoco><worldbody><body><joint type='hinge'/></body></worldbod></mujoco>";
  try {
    SimArm arm({bad});
    FAIL();
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(bad), std::string::npos) << msg;
    EXPECT_NE(msg.find("MuJoCo could not load"), std::string::npos) << msg;
    EXPECT_GT(msg.size(), bad.size() + 40) << "MuJoCo's own message is included: " << msg;
  }
}

TEST(SimArm, GravityPullsAnUnpoweredArm) {
  SimArm arm({kModel});
  JointVec q0 = JointVec::Zero();
  q0[1] = 0.5;  // lower arm tilted forward: gravity drives q2 further forward
  arm.set_state(q0);
  for (int k = 0; k < 200; ++k) arm.step(JointVec::Zero());
  EXPECT_GT(arm.q_rad()[1], 0.5 + 1e-3);
  // The step is one loop period: 200 steps are 0.2 s.
  EXPECT_NEAR(arm.time_s(), 0.2, 1e-9);
  // The brakes take their engage time (50 ms) to close, then hold exactly.
  for (int k = 0; k < 51; ++k) arm.step_braked();
  EXPECT_EQ(arm.brakes_holding(), 0x3FU);
  const JointVec held = arm.q_rad();
  for (int k = 0; k < 500; ++k) arm.step_braked();
  EXPECT_EQ(arm.q_rad(), held);
  EXPECT_EQ(arm.qdot_rad_s(), JointVec::Zero());
}

// Axis 2 held at rest against gravity by its motor (the template's pose), then its torque
// removed: how far it falls before its brake holds (degrees), and the samples until then.
struct Sag {
  double deg = 0.0;
  int steps_to_hold = 0;
};
Sag sag_of_axis_2(double brake_engage_ms) {
  SimArmConfig c{kModel};
  c.brake_engage_ms = JointVec::Constant(brake_engage_ms);
  c.initial_q_rad << 0.0, 30.0, 20.0, 0.0, -50.0, 0.0;
  c.initial_q_rad *= std::numbers::pi / 180.0;
  SimArm arm(c);
  constexpr std::uint32_t kAxis2 = 1U << 1;
  // Every joint but axis 2 stays braked; axis 2's motor holds it: the gravity torque and
  // a stiff PD on its start angle (a servo holding θ).
  const double q0 = c.initial_q_rad[1];
  for (int k = 0; k < 500; ++k) {
    JointVec u = arm.bias_torque_nm();
    u[1] += 2000.0 * (q0 - arm.q_rad()[1]) - 100.0 * arm.qdot_rad_s()[1];
    arm.step(u, 0x3FU & ~kAxis2);
  }
  EXPECT_LT(std::abs(arm.qdot_rad_s()[1]), 1e-3) << "axis 2 at rest before the stop";
  const double q_before = arm.q_rad()[1];
  Sag sag;
  for (int k = 0; k < 300; ++k) {
    arm.step_braked();
    if ((arm.brakes_holding() & kAxis2) != 0 && sag.steps_to_hold == 0) sag.steps_to_hold = k + 1;
    sag.deg = std::max(sag.deg, std::abs(arm.q_rad()[1] - q_before) * 180.0 / std::numbers::pi);
  }
  return sag;
}

TEST(SimArmBrake, A50MsBrakeLetsGravitySagADisabledAxisThenHoldsIt) {
  const Sag sag = sag_of_axis_2(50.0);
  RecordProperty("axis2_sag_deg_50ms", ::testing::PrintToString(sag.deg));
  std::printf("axis 2 sag with a 50 ms brake: %.3f deg, held after %d ms\n", sag.deg,
              sag.steps_to_hold);
  EXPECT_GT(sag.deg, 1.0) << "free for 50 ms under gravity";
  EXPECT_LT(sag.deg, 2.0) << "a free fall of 50 ms, no more";
  EXPECT_EQ(sag.steps_to_hold, 51) << "the brake holds 50 ms after the torque went off";
}

TEST(SimArmBrake, AnIdealBrakeHoldsADisabledAxisWhereItWas) {
  const Sag sag = sag_of_axis_2(0.0);
  EXPECT_EQ(sag.deg, 0.0);
  EXPECT_EQ(sag.steps_to_hold, 1);
}

TEST(SimArmBrake, TheBrakeStartsHoldingAndADriveOnOpensIt) {
  SimArmConfig c{kModel};
  c.initial_q_rad[1] = 0.5;
  SimArm arm(c);
  EXPECT_EQ(arm.brakes_holding(), 0x3FU) << "closed at power-up";
  for (int k = 0; k < 20; ++k) arm.step_braked();
  EXPECT_EQ(arm.q_rad()[1], 0.5) << "no sag at power-up: the brakes already hold";
  arm.step(JointVec::Zero(), 0x3FU & ~2U);
  EXPECT_EQ(arm.brakes_holding(), 0x3DU);
  for (int k = 0; k < 20; ++k) arm.step(JointVec::Zero(), 0x3FU & ~2U);
  EXPECT_GT(arm.q_rad()[1], 0.5) << "released: gravity pulls axis 2";
}

TEST(SimArm, EncoderQuantisation) {
  SimArmConfig c{kModel};
  c.encoder_counts_per_rev = 4096;
  c.initial_q_rad[0] = 0.001;  // 0.65 counts of 1.53 mrad: reads as one count
  SimArm arm(c);
  const double per_count = 2 * 3.14159265358979323846 / 4096;
  EXPECT_NEAR(arm.q_rad()[0], per_count, 1e-15);
}

TEST(SimArm, StepsAllocateNothing) {
  DriverContext ctx;
  ctx.config_dir = std::string(RTMS_SOURCE_DIR) + "/config";
  Params p;
  auto encoder = open_encoder("sim", p, ctx);
  auto servo = open_servo("sim", p, ctx);
  servo->enable();
  JointReading r;
  JointVec u = JointVec::Zero();
  u[1] = 20.0;
  ASSERT_TRUE(rt::AllocGuard::hooks_active());
  rt::AllocGuard guard;
  guard.arm();
  for (int k = 0; k < 5'000; ++k) {
    (void)encoder->read(r);
    (void)servo->command(u);
  }
  guard.disarm();
  EXPECT_EQ(guard.counts().total(), 0u);
  EXPECT_TRUE(servo->status().enabled);
  EXPECT_TRUE(r.q_rad.allFinite());
}

TEST(SimArm, InjectedDriveFaultLatchesUntilReset) {
  DriverContext ctx;
  ctx.config_dir = std::string(RTMS_SOURCE_DIR) + "/config";
  Params p;
  p.set("fault_at_s", "0.05");
  p.set("fault_axis", "3");
  auto servo = open_servo("sim", p, ctx);
  servo->enable();
  for (int k = 0; k < 49; ++k) ASSERT_EQ(servo->command(JointVec::Zero()), IoStatus::kOk);
  for (int k = 0; k < 10; ++k) (void)servo->command(JointVec::Ones());
  ServoStatus s = servo->status();
  EXPECT_TRUE(s.fault);
  EXPECT_FALSE(s.enabled);
  EXPECT_EQ(s.fault_axes, 1u << 2);
  EXPECT_EQ(s.fault_code, 0x2310u);
  servo->enable();  // refused while faulted
  EXPECT_FALSE(servo->status().enabled);
  servo->reset_fault();
  EXPECT_FALSE(servo->status().fault);
  servo->enable();
  EXPECT_TRUE(servo->status().enabled);
  // A drive that stays in fault.
  Params sticky;
  sticky.set("fault_at_s", "0.001");
  sticky.set("fault_persists", "true");
  DriverContext ctx2;
  ctx2.config_dir = ctx.config_dir;
  auto bad = open_servo("sim", sticky, ctx2);
  (void)bad->command(JointVec::Zero());
  (void)bad->command(JointVec::Zero());
  bad->reset_fault();
  EXPECT_TRUE(bad->status().fault);
}

TEST(Registry, UnknownNameListsTheKnownOnes) {
  DriverContext ctx;
  try {
    (void)open_encoder("simm", Params{}, ctx);
    FAIL();
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("unknown encoder driver 'simm'"), std::string::npos) << msg;
    EXPECT_NE(msg.find(" sim"), std::string::npos) << msg;
  }
  EXPECT_NE(list_drivers_text().find("sim"), std::string::npos);
}

TEST(Params, TypedGettersSayWhatWasWrong) {
  Params p("drivers.servo.params");
  p.set("rate", "fast", "sim.yaml:12:9");
  p.set("gains", std::vector<std::string>{"1", "2"}, "sim.yaml:13:9");
  p.set("node", "0x7f");
  p.set("typo", "1");
  try {
    (void)p.number("rate", 1.0, 0.0, 10.0);
    FAIL();
  } catch (const ParamError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("sim.yaml:12:9: drivers.servo.params.rate = 'fast'"), std::string::npos)
        << msg;
    EXPECT_NE(msg.find("a number within 0 … 10"), std::string::npos) << msg;
  }
  EXPECT_THROW((void)p.numbers("gains", 3, {}, 0, 10), ParamError);
  EXPECT_EQ(p.integer("node", 1, 1, 127), 127);
  EXPECT_EQ(p.number("absent", 2.5, 0, 10), 2.5);
  const auto unused = p.unused();
  ASSERT_EQ(unused.size(), 1u);
  EXPECT_NE(unused[0].find("typo"), std::string::npos);
}

TEST(Params, RecordsCountsTheItemsOfAListOfMapsUpToTheFirstGap) {
  Params p;
  p.set("steps.0.t_s", "0");
  p.set("steps.1.mask", "1");  // an item counts with any of its fields
  p.set("steps.10.t_s", "5");  // after the gap at 2: not an item of the list
  p.set("steps_old.3.t_s", "1");
  p.set("stepsx.0.t_s", "1");
  p.set("stepsx.10.t_s", "1");  // item 10 is not item 1
  EXPECT_EQ(p.records("steps"), 2u);
  EXPECT_EQ(p.records("stepsx"), 1u);
  EXPECT_EQ(p.records("steps_old"), 0u);
  EXPECT_EQ(p.records("absent"), 0u);
  EXPECT_EQ(p.unused().size(), 6u);  // counting reads no field
  // The list's own key: an empty list is no items (and read), a scalar is refused.
  p.set("cleared", std::vector<std::string>{});
  EXPECT_EQ(p.records("cleared"), 0u);
  EXPECT_EQ(p.unused().size(), 6u);
  p.set("scalar", "3", "sim.yaml:4:12");
  try {
    (void)p.records("scalar");
    ADD_FAILURE() << "a scalar taken for a list of records";
  } catch (const ParamError& e) {
    EXPECT_NE(std::string(e.what()).find("sim.yaml:4:12: scalar = '3': expected a list of maps"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace rtms::drivers
