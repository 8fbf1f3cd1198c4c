// The operator's controls through the whole slave executive, replayed on the virtual
// clock with the simulated arm (config/sim.yaml): the master's buttons come from the
// track's `buttons` column, as rtms-replay reads them from a CSV. Each rule: the deadman,
// the clutch, the approach, a scale change's wait, the config's refusal, SIGHUP's reload,
// and the telemetry and summary that report them.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "slave_harness.hpp"

namespace rtms::executive {
namespace {

using kinematics::JointVec;
using rt::SupervisorState;
using testing::kDeg;
using testing::number;
using testing::read_csv;
using testing::sim_config;
using testing::Slave;
using testing::start_pose;

constexpr std::uint32_t kDeadman = 1u, kClutch = 2u;

/// A track of (t, pose, buttons) rows: angles interpolate, buttons step.
struct Row {
  double t_s;
  JointVec pose;
  std::uint32_t buttons;
};
drivers::MasterTrack track_of(const std::vector<Row>& rows) {
  std::vector<double> t;
  std::vector<JointVec> q;
  std::vector<std::uint32_t> b;
  for (const Row& r : rows) {
    t.push_back(r.t_s);
    q.push_back(r.pose);
    b.push_back(r.buttons);
  }
  return drivers::MasterTrack(std::move(t), std::move(q), std::move(b));
}

JointVec plus_axis1(double deg) {
  JointVec p = start_pose();
  p[0] += deg * kDeg;
  return p;
}

std::string temp(const char* name) {
  return (std::filesystem::temp_directory_path() / name).string();
}

/// The rows of the telemetry CSV as numbers of one column.
std::vector<double> column(std::map<std::string, std::vector<std::string>>& cols,
                           const std::string& name) {
  std::vector<double> v;
  for (const auto& s : cols[name]) v.push_back(std::stod(s));
  return v;
}

/// Index of the first row at or after t_s.
std::size_t row_at(const std::vector<double>& t, double t_s) {
  return static_cast<std::size_t>(std::lower_bound(t.begin(), t.end(), t_s - 1e-9) - t.begin());
}

config::SlaveConfig operator_config(std::vector<std::string> more = {}) {
  more.emplace_back("operator.deadman_button=1");
  more.emplace_back("operator.clutch_button=2");
  return sim_config(more);
}

TEST(OperatorControlsExecutive, DeadmanReleasedHoldsThetaDToANanoradianAndTheForceFades) {
  // Axis 2 driven to 89° (the slave holds at its +80° limit, in the barrier: a force);
  // the deadman is let go at 6 s while the master moves axis 1 by 20°.
  JointVec up = start_pose();
  up[1] = 89.0 * kDeg;
  JointVec up_moved = up;
  up_moved[0] += 20.0 * kDeg;
  const auto track = track_of({{0.0, start_pose(), kDeadman},
                               {3.0, up, kDeadman},
                               {6.0, up, 0},
                               {8.0, up_moved, 0},
                               {100.0, up_moved, 0}});
  const std::string path = temp("rtms_op_deadman.csv");
  auto cfg = operator_config();
  cfg.telemetry.enabled = true;
  Slave s(cfg, &track, path);
  ASSERT_TRUE(s.run_until(SupervisorState::kRunning));
  s.exec->run(9000);
  s.exec->finish();
  EXPECT_EQ(s.exec->supervisor().state(), SupervisorState::kRunning) << "the supervisor runs on";

  auto cols = read_csv(path);
  const auto t = column(cols, "t_s");
  const auto engaged = column(cols, "engaged");
  const auto buttons = column(cols, "buttons");
  // The release in the telemetry itself: the first row with buttons 0, at 6 s.
  std::size_t r0 = 0;
  while (r0 < buttons.size() && buttons[r0] != 0) ++r0;
  ASSERT_LT(r0, buttons.size());
  ASSERT_EQ(r0, row_at(t, 6.0));
  EXPECT_EQ(engaged[r0 - 1], 1.0);
  EXPECT_EQ(engaged[r0], 0.0);
  const double slew = cfg.control.limiter.slew_n_per_ms;
  for (int axis = 1; axis <= 6; ++axis) {
    const auto thd = column(cols, "thd" + std::to_string(axis) + "_deg");
    for (std::size_t k = r0; k < thd.size(); ++k)
      ASSERT_NEAR(thd[k] * kDeg, thd[r0] * kDeg, 1e-9) << "axis " << axis << " row " << k;
  }
  const auto fx = column(cols, "Fd_x"), fy = column(cols, "Fd_y"), fz = column(cols, "Fd_z");
  auto largest = [&](std::size_t k) {
    return std::max({std::abs(fx[k]), std::abs(fy[k]), std::abs(fz[k])});
  };
  ASSERT_GT(largest(r0 - 1), 0.5) << "the precondition: a force when the deadman goes";
  // The force fades at the slew rate: its largest axis by slew a cycle, to zero.
  std::size_t k = r0;
  for (; k < fx.size() && largest(k - 1) > slew; ++k)
    ASSERT_NEAR(largest(k), largest(k - 1) - slew, 2e-6) << "row " << k;  // the CSV's 1e-6
  EXPECT_LT(k, fx.size());
  EXPECT_EQ(largest(fx.size() - 1), 0.0);
  const std::string json = s.exec->summary_json();
  EXPECT_EQ(number(json, "deadman_releases"), 1.0) << json;
  EXPECT_EQ(number(json, "heap_calls"), 0.0) << json;
  EXPECT_GT(number(json, "disengaged"), 2900.0) << "flag_cycles counts the held cycles";
  std::filesystem::remove(path);
}

TEST(OperatorControlsExecutive, ClutchHeldTheSlaveStaysThenContinuesFromWhereItWas) {
  // Following (axis 1 at rest), the clutch is held from 4 to 6 s while the master moves
  // axis 1 by 20°; released, the master moves another 10° from 7 to 8 s.
  const auto track = track_of({{0.0, start_pose(), kDeadman},
                               {4.0, start_pose(), kDeadman | kClutch},
                               {6.0, plus_axis1(20), kDeadman | kClutch},
                               {6.5, plus_axis1(20), kDeadman},
                               {7.0, plus_axis1(20), kDeadman},
                               {8.0, plus_axis1(30), kDeadman},
                               {100.0, plus_axis1(30), kDeadman}});
  const std::string path = temp("rtms_op_clutch.csv");
  auto cfg = operator_config();
  cfg.telemetry.enabled = true;
  Slave s(cfg, &track, path);
  ASSERT_TRUE(s.run_until(SupervisorState::kRunning));
  s.exec->run(14000);
  s.exec->finish();

  auto cols = read_csv(path);
  const auto t = column(cols, "t_s"), buttons = column(cols, "buttons");
  const auto m1 = column(cols, "m1_deg"), th1 = column(cols, "th1_deg");
  const auto q1 = column(cols, "q1_deg"), thd1 = column(cols, "thd1_deg");
  const auto off1 = column(cols, "off1_deg");
  std::size_t press = 0;
  while (press < buttons.size() && buttons[press] != 3) ++press;
  std::size_t release = press;
  while (release < buttons.size() && buttons[release] == 3) ++release;
  ASSERT_LT(release, buttons.size());
  const double m_moved = m1[release] - m1[press];
  ASSERT_NEAR(m_moved, 20.0, 0.05) << "the precondition: the master moved 20° while clutched";
  // Held: the slave does not move (θ_d to 1e-9 rad; q within the PID's holding error).
  for (std::size_t k = press; k < release; ++k) {
    ASSERT_NEAR(thd1[k] * kDeg, thd1[press] * kDeg, 1e-9) << "row " << k;
    ASSERT_NEAR(q1[k], q1[press], 0.02) << "row " << k;
  }
  // Released: θ within one cycle's master motion of its value before the clutch.
  const double one_cycle = std::abs(m1[release] - m1[release - 1]);
  EXPECT_LE(std::abs(th1[release] - th1[press - 1]), one_cycle + 2e-6);
  EXPECT_NEAR(off1[release], off1[press - 1] - 20.0, 0.05) << "the offset took the 20°";
  // Then it follows the master's motion from there: +10° at the end.
  EXPECT_NEAR(th1.back(), th1[press - 1] + 10.0, 1e-3);
  EXPECT_NEAR(q1.back(), th1[press - 1] + 10.0, 0.5);
  // The largest change of θ in a cycle anywhere: the master's own 0.01° a cycle, no jump.
  double worst = 0;
  for (std::size_t k = 1; k < th1.size(); ++k)
    worst = std::max(worst, std::abs(th1[k] - th1[k - 1]));
  EXPECT_LE(worst, 0.01 + 2e-6);
  EXPECT_GT(worst, 0.009) << "the precondition: θ followed the master's 10°";
  const std::string json = s.exec->summary_json();
  EXPECT_EQ(number(json, "clutches"), 1.0) << json;
  // The rt thread allocated nothing (the guard is armed from the 1000th cycle on).
  EXPECT_EQ(number(json, "heap_calls"), 0.0) << json;
  EXPECT_NE(json.find("\"offsets_deg\":[-20"), std::string::npos) << json;
  EXPECT_NE(s.exec->status_line().find("offsets_deg=-20.00,"), std::string::npos)
      << s.exec->status_line();
  std::filesystem::remove(path);
}

TEST(OperatorControlsExecutive, ApproachMovesThetaAtTheConfiguredRate) {
  // The deadman is pressed at 2 s with the master 30° away on axis 1: θ approaches at
  // 15 °/s (2 s), then follows absolutely.
  const auto track = track_of({{0.0, start_pose(), 0},
                               {1.0, plus_axis1(30), 0},
                               {2.0, plus_axis1(30), kDeadman},
                               {100.0, plus_axis1(30), kDeadman}});
  const std::string path = temp("rtms_op_approach.csv");
  auto cfg = operator_config({"operator.approach_deg_per_s=15"});
  cfg.telemetry.enabled = true;
  Slave s(cfg, &track, path);
  ASSERT_TRUE(s.run_until(SupervisorState::kRunning));
  s.exec->run(6000);
  s.exec->finish();
  auto cols = read_csv(path);
  const auto th1 = column(cols, "th1_deg"), m1 = column(cols, "m1_deg");
  const auto flags = column(cols, "flags");
  const double step_deg = 15.0 * 1e-3;
  int approaching = 0;
  double worst = 0;
  for (std::size_t k = 1; k < th1.size(); ++k) {
    const double d = std::abs(th1[k] - th1[k - 1]);
    worst = std::max(worst, d);
    if (static_cast<std::uint32_t>(flags[k]) & control::kFlagApproaching) {
      ++approaching;
      ASSERT_NEAR(d, step_deg, 2e-6) << "row " << k;
    }
  }
  EXPECT_LE(worst, step_deg + 2e-6);
  EXPECT_NEAR(approaching, 2000, 2) << "30° at 15 °/s";
  EXPECT_NEAR(th1.back(), m1.back(), 1e-6) << "following absolutely";
  EXPECT_NEAR(number(s.exec->summary_json(), "engage_step_max_deg"), step_deg, 1e-9);
  std::filesystem::remove(path);
}

TEST(OperatorControlsExecutive, AScaleChangeWhileEngagedWaitsForTheDeadmanRelease) {
  // Scale 0.5 requested at 2 s while following; the master moves axis 1 +10° by 3 s (at
  // scale 1: +10° at the slave), the deadman goes at 4 s (applied), comes back at 4.5 s
  // (approach: θ to the new mapping), and +10° more by 6 s gives +5°.
  const auto track = track_of({{0.0, start_pose(), kDeadman},
                               {2.0, start_pose(), kDeadman},
                               {3.0, plus_axis1(10), kDeadman},
                               {4.0, plus_axis1(10), 0},
                               {4.5, plus_axis1(10), kDeadman},
                               {5.0, plus_axis1(10), kDeadman},
                               {6.0, plus_axis1(20), kDeadman},
                               {100.0, plus_axis1(20), kDeadman}});
  auto cfg = operator_config({"operator.engage=index"});
  Slave s(cfg, &track);
  ASSERT_TRUE(s.run_until(SupervisorState::kRunning));
  s.exec->run(2000);
  ASSERT_TRUE(s.exec->request_scale({0.5, 1, 1, 1, 1, 1}));
  EXPECT_FALSE(s.exec->request_scale({0.0, 1, 1, 1, 1, 1})) << "out of bounds: refused";
  const double th0 = s.exec->control().output().theta_rad[0];
  s.exec->run(1500);  // 3.5 s
  EXPECT_EQ(s.exec->control().state().map.scale[0], 1.0) << "waits while engaged";
  EXPECT_NE(s.exec->status_line().find(" scale_pending"), std::string::npos);
  EXPECT_NEAR(s.exec->control().output().theta_rad[0], th0 + 10 * kDeg, 1e-6);
  s.exec->run(1000);  // 4.5 s: released at 4 s
  EXPECT_EQ(s.exec->control().state().map.scale[0], 0.5);
  s.exec->run(2000);  // 6.5 s
  EXPECT_NEAR(s.exec->control().output().theta_rad[0], th0 + 15 * kDeg, 1e-6);
  const std::string json = s.exec->summary_json();
  EXPECT_EQ(number(json, "scale_changes"), 1.0);
  EXPECT_NE(json.find("\"scale\":[0.5,1.0,1.0,1.0,1.0,1.0]"), std::string::npos) << json;
}

TEST(OperatorControlsExecutive, OneButtonForDeadmanAndClutchIsRefusedAtLoad) {
  try {
    (void)sim_config({"operator.deadman_button=2", "operator.clutch_button=2"});
    FAIL() << "loaded";
  } catch (const config::ConfigErrors& e) {
    EXPECT_NE(std::string(e.what()).find("both button 2"), std::string::npos) << e.what();
  }
}

TEST(OperatorControlsExecutive, ReloadAppliesTheFilesScaleAndRefusesABadFile) {
  const std::string file = temp("rtms_op_reload.yaml");
  auto write = [&](const std::string& scale) {
    std::ofstream(file) << "extends: " RTMS_SOURCE_DIR "/config/sim.yaml\n"
                        << "telemetry: {enabled: false, live: {enabled: false}}\n"
                        // This file is in the temp folder: the model by its full path.
                        << "drivers: {encoder: {params: {model: " RTMS_SOURCE_DIR
                           "/config/hp3j.xml}}}\n"
                        << "joint_map: {scale: " << scale << "}\n";
  };
  write("[1, 1, 1, 1, 1, 1]");
  const auto cfg = config::load_slave_config(file, {"operator.deadman_button=1"});
  const auto track = testing::still_track(start_pose());
  Slave s(cfg, &track);
  auto joined = [](const std::vector<std::string>& lines) {
    std::string all;
    for (const auto& l : lines) all += l + "\n";
    return all;
  };
  std::string out = joined(s.exec->reload());
  EXPECT_NE(out.find("joint_map.scale unchanged"), std::string::npos) << out;
  write("[2, 1, 1, 1, 1, 0.5]");
  out = joined(s.exec->reload());
  EXPECT_NE(out.find("[1, 1, 1, 1, 1, 1] -> [2, 1, 1, 1, 1, 0.5]"), std::string::npos) << out;
  EXPECT_NE(out.find("restart"), std::string::npos) << out;
  s.exec->run(10);  // the deadman is not held: disengaged, so it applies at once
  EXPECT_EQ(s.exec->control().state().map.scale[0], 2.0);
  EXPECT_EQ(s.exec->control().config().joint_map.scale[0], 1.0);
  write("[20, 1, 1, 1, 1, 1]");  // beyond the bound
  out = joined(s.exec->reload());
  EXPECT_NE(out.find("error(s); nothing changed"), std::string::npos) << out;
  EXPECT_NE(out.find("joint_map.scale"), std::string::npos) << out;
  s.exec->run(10);
  EXPECT_EQ(s.exec->control().state().map.scale[0], 2.0);
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace rtms::executive
