// The Touch drivers: scripted, replay (with its CSV), and openhaptics on a fake HD API.

#include <HD/hd.h>
#include <gtest/gtest.h>

#include <fstream>
#include <numbers>

#include "fake_hd_control.hpp"
#include "openhaptics.hpp"
#include "rtms/drivers/master_csv.hpp"
#include "rtms/drivers/registry.hpp"
#include "rtms/drivers/scripted_touch.hpp"
#include "rtms/rt/alloc_guard.hpp"

namespace rtms::drivers {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(ScriptedTouch, SinesPoseAndSweep) {
  ScriptedTouchConfig c;
  c.mode = ScriptedTouchConfig::Mode::kSines;
  const ScriptedTouch sines(c);
  // Quarter period of axis 1 (0.05 Hz): offset + amplitude.
  EXPECT_NEAR(sines.angles_at(5.0)[0], (c.offset_deg[0] + c.amplitude_deg[0]) * kDeg, 1e-12);
  c.mode = ScriptedTouchConfig::Mode::kPose;
  const ScriptedTouch pose(c);
  EXPECT_NEAR(pose.angles_at(0.0)[1], c.offset_deg[1] * kDeg, 1e-12);
  EXPECT_NEAR(pose.angles_at(c.ramp_s / 2)[1], 0.5 * (c.offset_deg[1] + c.target_deg[1]) * kDeg,
              1e-12);
  EXPECT_NEAR(pose.angles_at(100.0)[1], c.target_deg[1] * kDeg, 1e-12);
  c.mode = ScriptedTouchConfig::Mode::kSweep;
  const ScriptedTouch sweep(c);
  EXPECT_NEAR(sweep.angles_at(2.0)[1], (c.sweep_from_deg + 2 * c.sweep_speed_deg_s) * kDeg, 1e-12);
  EXPECT_NEAR(sweep.angles_at(1000.0)[1], c.sweep_to_deg * kDeg, 1e-12);
}

TEST(ScriptedTouch, DemoIsContinuousAndEndsInTheAxis2Limit) {
  ScriptedTouchConfig c;  // demo: sines 30 s, ramp, sweep to 89°
  const ScriptedTouch demo(c);
  double worst_jump = 0.0;
  JointVec prev = demo.angles_at(0.0);
  for (int k = 1; k < 60'000; ++k) {
    const JointVec now = demo.angles_at(k * 0.001);
    worst_jump = std::max(worst_jump, (now - prev).cwiseAbs().maxCoeff());
    prev = now;
  }
  EXPECT_LE(worst_jump, 0.001);  // < 0.06° per ms anywhere: no step in the script
  EXPECT_NEAR(demo.angles_at(1000.0)[1], 89.0 * kDeg, 1e-12);
}

TEST(ScriptedTouch, ReadAdvancesOnePeriodAndParamsAreChecked) {
  DriverContext ctx;
  ctx.period_s = 0.002;
  Params p;
  p.set("mode", "sweep");
  auto dev = open_haptic("scripted", p, ctx);
  HapticReading r;
  (void)dev->read(r);
  (void)dev->read(r);
  EXPECT_EQ(r.t_ns, 2'000'000u);
  Params bad;
  bad.set("mode", "circle");
  EXPECT_THROW((void)open_haptic("scripted", bad, ctx), ParamError);
}

TEST(MasterCsv, LoadsAndInterpolates) {
  const std::string path = write_file("ok.csv",
                                      "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n"
                                      "0,0,10,0,0,-50,0\n"
                                      "1,10,20,0,0,-50,0\r\n"
                                      "2,10,30,0,0,-50,0\n");
  const MasterTrack t = MasterTrack::load(path);
  EXPECT_EQ(t.rows(), 3u);
  EXPECT_NEAR(t.sample(0.5)[0], 5.0 * kDeg, 1e-12);
  EXPECT_NEAR(t.sample(1.75)[1], 27.5 * kDeg, 1e-12);
  EXPECT_NEAR(t.sample(-1.0)[1], 10.0 * kDeg, 1e-12);
  EXPECT_NEAR(t.sample(9.0)[1], 30.0 * kDeg, 1e-12);
  EXPECT_NEAR(t.sample(0.25)[0], 2.5 * kDeg, 1e-12);  // backwards after forwards
}

TEST(MasterCsv, MalformedFilesNameLineAndColumn) {
  struct Case {
    const char* text;
    const char* where;
  };
  const Case cases[] = {
      {"t,m1\n", ":1:1: expected the header"},
      {"t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n0,1,2,x,4,5,6\n",
       ":2:7: column 4: expected a finite number, got 'x'"},
      {"t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n0,1,2,3\n",
       ":2:8: expected 7 comma-separated columns, found 4"},
      {"t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n0,1,2,3,4,5,6,7\n",
       ":2:14: expected 7 columns, found more"},
      {"t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n1,1,2,3,4,5,6\n1,1,2,3,4,5,6\n",
       ":3:1: t_s must increase"},
      {"t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n0,nan,2,3,4,5,6\n", ":2:3: column 2"},
      {"t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n", "no samples"},
  };
  int i = 0;
  for (const auto& c : cases) {
    const std::string path = write_file("bad" + std::to_string(i++) + ".csv", c.text);
    try {
      (void)MasterTrack::load(path);
      ADD_FAILURE() << "accepted: " << c.text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(c.where), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).rfind(path, 0), 0u) << e.what();
    }
  }
  EXPECT_THROW((void)MasterTrack::load("/nonexistent.csv"), std::runtime_error);
}

TEST(ReplayTouch, PlaysTheFileAtTheLoopRateAndHoldsTheEnd) {
  const std::string path = write_file("replay.csv",
                                      "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n"
                                      "10,0,0,0,0,0,0\n10.01,10,0,0,0,0,0\n");
  DriverContext ctx;
  ctx.period_s = 0.001;
  Params p;
  p.set("csv", path);
  auto dev = open_haptic("replay", p, ctx);
  HapticReading r;
  for (int k = 0; k < 6; ++k) ASSERT_EQ(dev->read(r), IoStatus::kOk);
  EXPECT_NEAR(r.angles_rad[0], 5.0 * kDeg, 1e-9);  // the 6th read is at t = 10.005
  for (int k = 0; k < 10; ++k) (void)dev->read(r);
  EXPECT_EQ(r.angles_rad[0], 10.0 * kDeg);
  EXPECT_EQ(dev->read(r), IoStatus::kStale);
}

class OpenHapticsTest : public ::testing::Test {
 protected:
  void SetUp() override { fake_hd::reset(); }
};

TEST_F(OpenHapticsTest, StartsTheSchedulerAndShutsDownCleanly) {
  {
    OpenHapticsTouch touch(OpenHapticsConfig{});
    EXPECT_TRUE(fake_hd::state().scheduler_running);
    EXPECT_TRUE(fake_hd::state().force_enabled);
    EXPECT_EQ(fake_hd::state().scheduler_rate, 1000u);
  }
  const auto& calls = fake_hd::state().calls;
  ASSERT_GE(calls.size(), 4u);
  EXPECT_EQ(calls.front(), "hdInitDevice:default");
  EXPECT_EQ(calls.back(), "hdDisableDevice");
  EXPECT_FALSE(fake_hd::state().scheduler_running);
}

TEST_F(OpenHapticsTest, InitFailureNamesTheHdError) {
  fake_hd::state().init_error = HD_COMM_ERROR;
  try {
    OpenHapticsTouch touch(OpenHapticsConfig{});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("hdInitDevice failed: HD error 0x200"), std::string::npos)
        << e.what();
  }
}

TEST_F(OpenHapticsTest, AnglesButtonsForceAndTorqueConventions) {
  Params p;
  p.set("angle_sign", std::vector<std::string>{"1", "-1", "1", "1", "1", "1"});
  p.set("angle_offset_deg", std::vector<std::string>{"0", "0", "10", "0", "0", "0"});
  p.set("force_sign", std::vector<std::string>{"1", "1", "-1"});
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(p));
  HapticReading r;
  EXPECT_EQ(touch.read(r), IoStatus::kStale);  // no servo frame yet
  fake_hd::state().joint_angles = {0.1, 0.2, 0.3};
  fake_hd::state().gimbal_angles = {0.4, 0.5, 0.6};
  fake_hd::state().buttons = 3;
  fake_hd::tick();
  ASSERT_EQ(touch.read(r), IoStatus::kOk);
  EXPECT_NEAR(r.angles_rad[1], -0.2, 1e-15);
  EXPECT_NEAR(r.angles_rad[2], 0.3 + 10 * kDeg, 1e-15);
  EXPECT_NEAR(r.angles_rad[5], 0.6, 1e-15);
  EXPECT_EQ(r.buttons, 3u);
  (void)touch.apply_force(Vec3(1.0, -2.0, 0.5));
  fake_hd::tick();
  EXPECT_EQ(fake_hd::state().force, (std::array<double, 3>{1.0, -2.0, -0.5}));
  (void)touch.apply_joint_torque(Vec3(0.1, 0.02, 0.0));
  fake_hd::tick();
  EXPECT_NEAR(fake_hd::state().joint_torque[0], 100.0, 1e-12);  // HD takes mN·m
  EXPECT_EQ(fake_hd::state().force, (std::array<double, 3>{0.0, 0.0, 0.0}));
  (void)touch.apply_force(Vec3(std::nan(""), 1.0, 0.0));  // never sent to the device
  fake_hd::tick();
  EXPECT_EQ(fake_hd::state().force[0], 0.0);
  EXPECT_EQ(touch.stats().frames, 4u);
}

TEST_F(OpenHapticsTest, HdErrorsAreCountedAndFaultsReported) {
  OpenHapticsTouch touch(OpenHapticsConfig{});
  fake_hd::state().frame_error = HD_EXCEEDED_MAX_FORCE;
  fake_hd::tick();
  fake_hd::state().frame_error = HD_EXCEEDED_MAX_VELOCITY;
  fake_hd::tick();
  HapticReading r;
  EXPECT_EQ(touch.read(r), IoStatus::kOk);  // safety errors: counted, device still up
  fake_hd::state().frame_error = HD_DEVICE_FAULT;
  fake_hd::tick();
  EXPECT_EQ(touch.read(r), IoStatus::kFault);
  const OpenHapticsStats s = touch.stats();
  EXPECT_EQ(s.max_force_errors, 1u);
  EXPECT_EQ(s.max_velocity_errors, 1u);
  EXPECT_EQ(s.other_errors, 1u);
  EXPECT_TRUE(fake_hd::state().force_enabled);  // re-enabled after HD's safety cut
}

TEST_F(OpenHapticsTest, CycleCallsAllocateNothing) {
  OpenHapticsTouch touch(OpenHapticsConfig{});
  ScriptedTouch scripted(ScriptedTouchConfig{});
  const MasterTrack track({0.0, 1.0}, {JointVec::Zero(), JointVec::Ones()});
  fake_hd::tick();
  HapticReading r;
  rt::AllocGuard guard;
  guard.arm();
  double sink = 0.0;
  for (int k = 0; k < 5'000; ++k) {
    (void)touch.read(r);
    (void)touch.apply_force(Vec3(0.1, 0.0, 0.0));
    (void)scripted.read(r);
    (void)scripted.apply_force(Vec3::Zero());
    sink += track.sample(k * 1e-4)[0];
  }
  guard.disarm();
  EXPECT_GT(sink, 0.0);
  EXPECT_EQ(guard.counts().total(), 0u);
}

}  // namespace
}  // namespace rtms::drivers
