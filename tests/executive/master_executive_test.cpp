// The master executive in process, on the virtual clock, with the scripted Touch the sim
// config opens (config/sim-master.yaml) and a slave link of the test's as its peer: the
// force it renders fades to zero through the slew limiter on feedback loss, on a device
// fault and on a stop, and never exceeds what the limiter allows.

#include "rtms/executive/master_executive.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "executive_fakes.hpp"
#include "rtms/config/programs.hpp"
#include "rtms/net/link.hpp"

namespace rtms::executive {
namespace {

using kinematics::Vec3;
using testing::RecordingHaptic;
using testing::wait_for;

/// The master on its link, the test's slave link as its peer, stepped in lock step.
struct Master {
  /// `telemetry_path` not empty: the master writes its telemetry there.
  /// `joint_torque`: the device asks for joint torques (output: joint_torque).
  explicit Master(const std::string& telemetry_path = {}, bool joint_torque = false) {
    net::LinkConfig s;
    s.auth = net::AuthMode::kNone;
    s.bind_address = "127.0.0.1";
    s.allowed_peers = {{"127.0.0.1", 0}};  // and replies to the master's address
    slave = std::make_unique<net::SlaveLink>(s, clock);
    slave->start();

    auto cfg =
        config::load_master_config(RTMS_SOURCE_DIR "/config/sim-master.yaml",
                                   {"telemetry.enabled=false", "telemetry.live.enabled=false"});
    cfg.net.auth = net::AuthMode::kNone;
    cfg.net.key_file.clear();
    cfg.net.bind_port = 0;
    cfg.net.dest_port = slave->local_port();
    cfg.telemetry.enabled = !telemetry_path.empty();
    period_s = rt::ns_to_s(cfg.loop.loop.period_ns);
    slew_n = cfg.force.slew_n_per_ms * period_s * 1e3;
    timeout_s = cfg.feedback_timeout_s;
    MasterOptions opt;
    opt.telemetry_path = telemetry_path;
    opt.wrap_haptic = [this, joint_torque](std::unique_ptr<drivers::HapticDevice> inner) {
      auto f = std::make_unique<RecordingHaptic>(std::move(inner));
      f->joint_torque = joint_torque;
      haptic = f.get();
      return std::unique_ptr<drivers::HapticDevice>(std::move(f));
    };
    exec = std::make_unique<MasterExecutive>(cfg, clock, std::move(opt));
    exec->start_io();
  }

  /// One master cycle; its sample is awaited at the slave link, and when `force` is given
  /// the slave answers with it and the answer is awaited at the master before returning.
  void cycle(const Vec3* force) {
    const std::uint64_t at_slave = slave->stats().datagrams_received;
    const std::uint64_t sent = exec->link().stats().tx_pushed;
    exec->run(1);
    if (exec->link().stats().tx_pushed == sent) return;  // stopping: nothing sent
    ASSERT_TRUE(wait_for([&] { return slave->stats().datagrams_received > at_slave; }));
    net::Received<net::MasterSample> in;
    if (slave->poll_newest(in)) {
      last_sample_state = in.message.state;
      last_buttons = in.message.buttons;
    }
    if (force == nullptr) return;
    net::SlaveFeedback fb;
    for (int i = 0; i < 3; ++i) fb.force_n[static_cast<std::size_t>(i)] = (*force)[i];
    fb.state = net::PeerState::kRunning;
    if (send_tau) {
      fb.has_master_torque = true;
      fb.master_torque_nm = tau_m;
    }
    const std::uint64_t at_master = exec->link().stats().datagrams_received;
    ASSERT_TRUE(slave->send(fb));
    ASSERT_TRUE(wait_for([&] { return exec->link().stats().datagrams_received > at_master; }));
  }

  /// Feeds `force` until the master renders it in full (it ramps up at the slew rate).
  void render(const Vec3& force) {
    for (int k = 0; k < 5000 && !(haptic->forces.size() && haptic->forces.back() == force); ++k)
      cycle(&force);
    ASSERT_TRUE(exec->feedback_live());
    ASSERT_EQ(haptic->forces.back(), force);
  }

  /// Cycles the slew limiter needs to bring `from` to zero.
  [[nodiscard]] std::size_t fade_cycles(const Vec3& from) const {
    return static_cast<std::size_t>(std::ceil(from.cwiseAbs().maxCoeff() / slew_n - 1e-9));
  }

  /// The rendered force fades from `from` to zero by one slew step a cycle, starting at
  /// cycle `start` of the record (the cycle after the last full one).
  void expect_fade(std::size_t start, const Vec3& from) const {
    const auto& f = haptic->forces;
    ASSERT_GT(f.size(), start);
    const std::size_t steps = fade_cycles(from);
    ASSERT_GE(f.size(), start + steps) << "not faded yet";
    for (std::size_t k = start; k < start + steps; ++k) {
      const Vec3 d = f[k - 1] - f[k];
      ASSERT_LE(d.cwiseAbs().maxCoeff(), slew_n + 1e-12) << "a step at cycle " << k;
      ASSERT_GT(f[k - 1].norm(), f[k].norm()) << "not fading at cycle " << k;
    }
    EXPECT_TRUE(f[start + steps - 1].isZero(1e-12)) << "not zero after " << steps << " cycles";
  }

  rt::VirtualClock clock;
  std::unique_ptr<net::SlaveLink> slave;
  RecordingHaptic* haptic = nullptr;
  std::unique_ptr<MasterExecutive> exec;
  net::PeerState last_sample_state = net::PeerState::kBoot;
  std::uint8_t last_buttons = 0;
  bool send_tau = false;  ///< the feedback carries tau_m (a slave with master_joint)
  std::array<double, 3> tau_m{};
  double period_s = 0.001, slew_n = 0.002, timeout_s = 0.1;
};

TEST(MasterExecutive, RendersTheSlavesForceRampedUpAtTheSlewRate) {
  Master m;
  const Vec3 force(0.5, -0.3, 0.2);
  m.render(force);
  const auto& f = m.haptic->forces;
  for (std::size_t k = 1; k < f.size(); ++k)
    ASSERT_LE((f[k] - f[k - 1]).cwiseAbs().maxCoeff(), m.slew_n + 1e-12) << "cycle " << k;
  EXPECT_GE(f.size(), static_cast<std::size_t>(0.5 / m.slew_n));
}

TEST(MasterExecutive, FeedbackLostFadesTheForceAfterTheTimeout) {
  Master m;
  const Vec3 force(0.6, 0.0, -0.4);
  m.render(force);
  const std::size_t last_fb = m.haptic->forces.size();
  const auto timeout_cycles = static_cast<std::size_t>(std::llround(m.timeout_s / m.period_s));
  for (std::size_t k = 0; k < timeout_cycles + 400; ++k) m.cycle(nullptr);
  const auto& f = m.haptic->forces;
  // Held while the last feedback is younger than the timeout …
  for (std::size_t k = last_fb; k < last_fb + timeout_cycles - 1; ++k)
    ASSERT_EQ(f[k], force) << "cycle " << k - last_fb << " after the last feedback";
  // … then faded through the slew limiter.
  std::size_t start = last_fb;
  while (start < f.size() && f[start] == force) ++start;
  EXPECT_LE(start - last_fb, timeout_cycles + 1);
  m.expect_fade(start, force);
  EXPECT_FALSE(m.exec->feedback_live());
  EXPECT_EQ(m.exec->feedback_losses(), 1u);
}

double number(const std::string& json, const std::string& key) {
  const std::string k = "\"" + key + "\":";
  const std::size_t at = json.find(k);
  if (at == std::string::npos) return -1;
  return std::stod(json.substr(at + k.size(), 32));
}

TEST(MasterExecutive, TheFeedbacksSuccessRateAndLongestMissRunCountTheCyclesWithoutOne) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "rtms_master_rx_quality.csv").string();
  Master m(path);
  const Vec3 force(0.1, 0.0, 0.0);
  m.cycle(&force);  // the first feedback (RUNNING): from the next cycle on, cycles count
  // The slave skips its answer after cycles 10, 50–52 and 120–126: the cycle after each
  // has no new feedback — 11 misses in 200 counted cycles, the longest run 7.
  auto skipped = [](int k) { return k == 10 || (k >= 50 && k <= 52) || (k >= 120 && k <= 126); };
  for (int k = 0; k < 200; ++k) m.cycle(skipped(k) ? nullptr : &force);
  const std::string json = m.exec->summary_json();
  EXPECT_EQ(number(json, "rx_counted_cycles"), 200.0) << json;
  EXPECT_NEAR(number(json, "rx_success_rate"), 189.0 / 200.0, 1e-6) << json;
  EXPECT_EQ(number(json, "rx_consecutive_misses_max"), 7.0);
  const std::string status = m.exec->status_line();
  EXPECT_NE(status.find(" rx_success_rate=0.93"), std::string::npos) << status;

  // fb_seq: the slave's number of the newest feedback — one more in a cycle with a new
  // one, the same in a cycle without (row 0 had none yet: 0).
  m.exec->finish();
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  {
    std::stringstream hs(line);
    for (std::string c; std::getline(hs, c, ',');) header.push_back(c);
  }
  auto column = [&header](const std::string& name) {
    const auto at = std::find(header.begin(), header.end(), name);
    EXPECT_NE(at, header.end()) << "no " << name << " column";
    return static_cast<std::size_t>(at - header.begin());
  };
  const std::size_t fb_col = column("fb_seq");
  const std::size_t tx_col = column("tx_seq");
  std::vector<std::uint64_t> seq, tx;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::vector<std::string> cells;
    for (std::string c; std::getline(ls, c, ',');) cells.push_back(c);
    ASSERT_GT(cells.size(), std::max(fb_col, tx_col)) << line;
    seq.push_back(std::stoull(cells[fb_col]));
    tx.push_back(std::stoull(cells[tx_col]));
  }
  ASSERT_EQ(seq.size(), 201u);
  EXPECT_EQ(seq[0], 0u);
  for (int k = 0; k < 200; ++k) {
    const auto row = static_cast<std::size_t>(k + 1);
    const bool missed = k > 0 && skipped(k - 1);
    ASSERT_EQ(seq[row], missed ? seq[row - 1] : seq[row - 1] + 1) << "cycle " << k;
  }
  // tx_seq: every cycle sent one sample, numbered from 1 on.
  for (std::size_t row = 0; row < tx.size(); ++row) ASSERT_EQ(tx[row], row + 1) << "row " << row;
  std::filesystem::remove(path);
}

TEST(MasterExecutive, ADeviceFaultFadesTheForceAndTellsTheSlave) {
  Master m;
  const Vec3 force(0.0, 0.8, 0.0);
  m.render(force);
  EXPECT_EQ(m.last_sample_state, net::PeerState::kRunning);
  m.haptic->device_fault = true;
  const std::size_t start = m.haptic->forces.size();
  for (int k = 0; k < 500; ++k) m.cycle(&force);  // the slave keeps sending its force
  EXPECT_TRUE(m.exec->feedback_live());
  m.expect_fade(start, force);
  EXPECT_EQ(m.last_sample_state, net::PeerState::kFault);
}

TEST(MasterExecutive, AStopFadesTheForceThenEndsTheLoopAndSendsNoMore) {
  Master m;
  const Vec3 force(-0.4, 0.4, 0.4);
  m.render(force);
  const std::size_t start = m.haptic->forces.size();
  const std::uint64_t sent = m.exec->link().stats().tx_pushed;
  m.exec->request_stop();
  const std::uint64_t ran = m.exec->run(10'000);  // ends by itself
  m.expect_fade(start, force);
  EXPECT_TRUE(m.haptic->forces.back().isZero(0.0));
  EXPECT_EQ(ran, m.fade_cycles(force)) << "the loop ends in the cycle the force reaches zero";
  EXPECT_EQ(m.exec->link().stats().tx_pushed, sent) << "samples sent after the stop";
}

TEST(MasterExecutive, ADeviceNotReadySendsTheSlaveNothingAndTheStatusLineSaysWhy) {
  Master m;
  m.haptic->not_ready = true;  // a Touch that needs calibration
  const std::uint64_t sent = m.exec->link().stats().tx_pushed;
  for (int k = 0; k < 100; ++k) m.exec->run(1);
  EXPECT_EQ(m.exec->link().stats().tx_pushed, sent) << "samples of an uncalibrated device";
  EXPECT_TRUE(m.exec->device_not_ready());
  const std::string status = m.exec->status_line();
  EXPECT_NE(status.find("device=not-ready (calibrating: put the stylus in the inkwell)"),
            std::string::npos)
      << status;
  std::string log;
  for (const auto& l : m.exec->drain_log(0)) log += l + "\n";
  EXPECT_NE(log.find("not ready (calibrating: put the stylus in the inkwell)"), std::string::npos)
      << log;
  for (const auto& f : m.haptic->forces) EXPECT_TRUE(f.isZero(0.0));
  m.haptic->not_ready = false;  // calibrated: samples from this cycle on
  const Vec3 force(0.1, 0.0, 0.0);
  for (int k = 0; k < 5; ++k) m.cycle(&force);
  EXPECT_EQ(m.exec->link().stats().tx_pushed, sent + 5);
  EXPECT_EQ(m.last_sample_state, net::PeerState::kRunning);
  EXPECT_FALSE(m.exec->device_not_ready());
  EXPECT_EQ(m.exec->status_line().find("not-ready"), std::string::npos);
  log.clear();
  for (const auto& l : m.exec->drain_log(0)) log += l + "\n";
  EXPECT_NE(log.find("the device is ready: samples to the slave"), std::string::npos) << log;
}

TEST(MasterExecutive, BothButtonsReachTheSlaveAndTheTelemetryEveryCycle) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "rtms_master_buttons.csv").string();
  Master m(path);
  const Vec3 force(0.0, 0.0, 0.0);
  const std::uint32_t pattern[] = {0, 1, 2, 3, 0};
  std::vector<std::uint8_t> at_slave;
  for (std::uint32_t b : pattern) {
    m.haptic->buttons = b;
    m.cycle(&force);
    at_slave.push_back(m.last_buttons);
  }
  EXPECT_EQ(at_slave, (std::vector<std::uint8_t>{0, 1, 2, 3, 0}));
  m.exec->finish();
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  ASSERT_GE(line.size(), 8u);
  EXPECT_EQ(line.substr(line.size() - 8), ",buttons") << line;
  std::vector<std::string> col;
  while (std::getline(in, line)) col.push_back(line.substr(line.rfind(',') + 1));
  EXPECT_EQ(col, (std::vector<std::string>{"0", "1", "2", "3", "0"}));
  std::filesystem::remove(path);
}

TEST(MasterExecutive, AJointTorqueDeviceGetsTheSlavesTauMAndZeroWithoutFeedback) {
  Master m({}, true);
  m.send_tau = true;
  m.tau_m = {0.1, -0.2, 0.05};
  const Vec3 force(1.0, 0.0, 0.0);  // the Cartesian force is not what this device gets
  for (int k = 0; k < 20; ++k) m.cycle(&force);
  ASSERT_FALSE(m.haptic->torques.empty());
  EXPECT_TRUE(m.haptic->forces.empty());
  EXPECT_EQ(m.haptic->torques.back(), Vec3(0.1, -0.2, 0.05));
  // Feedback lost: zero at once (the driver's slew brings its torque back gently).
  const auto timeout_cycles = static_cast<int>(m.timeout_s / m.period_s) + 5;
  for (int k = 0; k < timeout_cycles; ++k) m.cycle(nullptr);
  EXPECT_TRUE(m.haptic->torques.back().isZero(0.0));
}

}  // namespace
}  // namespace rtms::executive
