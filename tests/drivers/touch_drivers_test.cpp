// The Touch drivers: scripted, replay (with its CSV), and openhaptics on a fake HD API.

#include <HD/hd.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numbers>
#include <thread>

#include "fake_hd_control.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/drivers/touch/openhaptics.hpp"
#include "rtms/registry/registry.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/sim/master_csv.hpp"
#include "rtms/sim/scripted_touch.hpp"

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

/// A scripted Touch's params with a button schedule of (t_s, mask) items.
Params with_buttons(const std::vector<std::pair<std::string, std::string>>& steps) {
  Params p("drivers.haptic.params");
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const std::string k = "buttons." + std::to_string(i) + ".";
    p.set(k + "t_s", steps[i].first, "master.yaml:" + std::to_string(20 + i) + ":17");
    p.set(k + "mask", steps[i].second, "master.yaml:" + std::to_string(20 + i) + ":27");
  }
  return p;
}

std::string param_error(const Params& p) {
  DriverContext ctx;
  try {
    (void)open_haptic("scripted", p, ctx);
  } catch (const ParamError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(ScriptedTouch, PressesTheButtonsOnTheSchedule) {
  DriverContext ctx;
  ctx.period_s = 0.001;
  const Params p = with_buttons({{"0.003", "1"}, {"0.005", "3"}, {"0.0075", "2"}, {"0.01", "0"}});
  auto dev = open_haptic("scripted", p, ctx);
  EXPECT_TRUE(p.unused().empty());
  // Read k is at t = k ms; a step is pressed from the first read at or after its t_s.
  const std::uint32_t expected[] = {0, 0, 0, 1, 1, 3, 3, 3, 2, 2, 0, 0, 0};
  for (std::size_t k = 0; k < std::size(expected); ++k) {
    HapticReading r;
    r.buttons = 0xFF;  // the driver must write the field, not leave it
    (void)dev->read(r);
    EXPECT_EQ(r.buttons, expected[k]) << "read " << k;
  }
  // On the cycle of a step's time even where cycle · period rounds below it: in doubles
  // 5 · 0.011 < 0.055 and 9 · 0.011 < 0.099.
  ctx.period_s = 0.011;
  auto odd = open_haptic("scripted", with_buttons({{"0.055", "1"}, {"0.099", "2"}}), ctx);
  const std::uint32_t by_cycle[] = {0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2};
  for (std::size_t k = 0; k < std::size(by_cycle); ++k) {
    HapticReading r;
    (void)odd->read(r);
    EXPECT_EQ(r.buttons, by_cycle[k]) << "read " << k;
  }
  // No schedule: never a button.
  auto none = open_haptic("scripted", Params{}, ctx);
  for (int k = 0; k < 5; ++k) {
    HapticReading r;
    r.buttons = 0xFF;
    (void)none->read(r);
    EXPECT_EQ(r.buttons, 0u);
  }
  // A schedule from t = 0 holds from the first read.
  ScriptedTouchConfig c;
  c.buttons[0] = {0.0, 2};
  c.button_steps = 1;
  EXPECT_EQ(ScriptedTouch(c).buttons_at(0.0), 2u);
  EXPECT_EQ(ScriptedTouch(c).buttons_at(1e6), 2u);
}

TEST(ScriptedTouch, BadButtonSchedulesNameTheKey) {
  struct Case {
    Params p;
    const char* message;
  };
  std::vector<std::pair<std::string, std::string>> too_many;
  for (int i = 0; i < 33; ++i) too_many.emplace_back(std::to_string(i), "1");
  Params no_mask("drivers.haptic.params");
  no_mask.set("buttons.0.t_s", "1");
  const Case cases[] = {
      {with_buttons({{"1", "1"}, {"2", "3"}, {"2", "0"}}),
       "master.yaml:22:17: drivers.haptic.params.buttons.2.t_s = 2: expected a time after item "
       "1's 2 s (times increase strictly)"},
      {with_buttons({{"1", "1"}, {"0.5", "0"}}), "drivers.haptic.params.buttons.1.t_s = 0.5"},
      {with_buttons({{"1", "1"}, {"2", "4"}}),
       "master.yaml:21:27: drivers.haptic.params.buttons.1.mask = '4': expected an integer "
       "within 0 … 3"},
      {with_buttons({{"-1", "1"}}),
       "drivers.haptic.params.buttons.0.t_s = '-1': expected a number"},
      {with_buttons(too_many),
       "drivers.haptic.params.buttons: 33 items, at most 32 (the schedule is a fixed array"},
      {no_mask, "drivers.haptic.params.buttons.0.mask: missing; each buttons item is {t_s"},
  };
  for (const auto& c : cases) {
    const std::string msg = param_error(c.p);
    EXPECT_NE(msg.find(c.message), std::string::npos) << msg;
  }
  too_many.pop_back();  // 32 fit
  EXPECT_EQ(param_error(with_buttons(too_many)), "(accepted)");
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

TEST(MasterCsv, AButtonsColumnIsAStepHeldAtBothEnds) {
  const std::string path = write_file("buttons.csv",
                                      "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg,buttons\n"
                                      "1,0,10,0,0,-50,0,2\n"
                                      "2,10,20,0,0,-50,0, 1 \r\n"
                                      "3,10,30,0,0,-50,0,3\n"
                                      "4,10,30,0,0,-50,0,0\n");
  const MasterTrack t = MasterTrack::load(path);
  EXPECT_EQ(t.rows(), 4u);
  EXPECT_TRUE(t.has_buttons());
  EXPECT_NEAR(t.sample(1.5)[1], 15.0 * kDeg, 1e-12);  // the angles still interpolate
  EXPECT_EQ(t.buttons_at(0.0), 2u);                   // before the first row: its mask
  EXPECT_EQ(t.buttons_at(1.0), 2u);
  EXPECT_EQ(t.buttons_at(1.999), 2u);  // a step: the row before holds until the next
  EXPECT_EQ(t.buttons_at(2.0), 1u);
  EXPECT_EQ(t.buttons_at(2.999), 1u);
  EXPECT_EQ(t.buttons_at(3.0), 3u);
  EXPECT_EQ(t.buttons_at(3.5), 3u);
  EXPECT_EQ(t.buttons_at(4.0), 0u);
  EXPECT_EQ(t.buttons_at(100.0), 0u);  // after the last row: its mask
  EXPECT_EQ(t.buttons_at(1.5), 2u);    // backwards after forwards
  EXPECT_EQ(t.buttons_at(std::nan("")), 2u);
}

TEST(MasterCsv, SevenColumnsHaveNoButtons) {
  const std::string path = write_file("no_buttons.csv",
                                      "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n"
                                      "0,0,10,0,0,-50,0\n1,10,20,0,0,-50,0\n");
  const MasterTrack t = MasterTrack::load(path);
  EXPECT_FALSE(t.has_buttons());
  EXPECT_EQ(t.buttons_at(-1.0), 0u);
  EXPECT_EQ(t.buttons_at(0.5), 0u);
  EXPECT_EQ(t.buttons_at(5.0), 0u);
  const MasterTrack in_memory({0.0, 1.0}, {JointVec::Zero(), JointVec::Ones()});
  EXPECT_FALSE(in_memory.has_buttons());
  EXPECT_EQ(in_memory.buttons_at(0.5), 0u);
  const MasterTrack with({0.0, 1.0}, {JointVec::Zero(), JointVec::Ones()}, {1u, 3u});
  EXPECT_TRUE(with.has_buttons());
  EXPECT_EQ(with.buttons_at(0.5), 1u);
  EXPECT_EQ(with.buttons_at(1.0), 3u);
  EXPECT_THROW(MasterTrack({0.0, 1.0}, {JointVec::Zero(), JointVec::Ones()}, {1u}),
               std::invalid_argument);
}

TEST(MasterCsv, MalformedButtonsNameLineAndColumn) {
  const std::string header = "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg,buttons\n";
  struct Case {
    std::string row;
    const char* where;
  };
  const Case cases[] = {
      {"0,1,2,3,4,5,6,-1",
       ":2:15: column 8 (buttons): expected an integer bit mask 0…255, "
       "got '-1'"},
      {"0,1,2,3,4,5,6,1.5",
       ":2:15: column 8 (buttons): expected an integer bit mask 0…255, "
       "got '1.5'"},
      {"0,1,2,3,4,5,6,256",
       ":2:15: column 8 (buttons): expected an integer bit mask 0…255, "
       "got '256'"},
      {"0,1,2,3,4,5,6,", ":2:15: column 8 (buttons): expected an integer bit mask 0…255, got ''"},
      {"0,1,2,3,4,5,6,+1", ":2:15: column 8 (buttons)"},
      {"0,1,2,3,4,5,6,0x3", ":2:15: column 8 (buttons)"},
      {"0,1,2,3,4,5,6,1,0", ":2:16: expected 8 columns, found more"},
      {"0,1,2,3,4,5,6", ":2:14: expected 8 comma-separated columns, found 7"},
      // A good row first: the defect is found on the row that has it, not the first one.
      {"0,1,2,3,4,5,6,1\n1,1,2,3,4,5,6", ":3:14: expected 8 comma-separated columns, found 7"},
  };
  int i = 0;
  for (const auto& c : cases) {
    const std::string path =
        write_file("bad_buttons" + std::to_string(i++) + ".csv", header + c.row + "\n");
    try {
      (void)MasterTrack::load(path);
      ADD_FAILURE() << "accepted: " << c.row;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(c.where), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).rfind(path, 0), 0u) << e.what();
    }
  }
  // Under the seven-column header an eighth column is one too many, with a hint.
  const std::string path = write_file("bad_buttons_header.csv",
                                      "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n"
                                      "0,1,2,3,4,5,6,1\n");
  try {
    (void)MasterTrack::load(path);
    ADD_FAILURE() << "an eighth column under a seven-column header accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(":2:14: expected 7 columns, found more (a buttons "
                                         "column needs ',buttons' in the header)"),
              std::string::npos)
        << e.what();
  }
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

TEST(ReplayTouch, ReportsTheFilesButtonsEachCycle) {
  // Read k is at t = 10 + k ms; the rows sit half-way between reads, clear of rounding:
  // button 1 from read 2, both from read 4, button 2 from read 6 and past the end.
  const std::string path = write_file("replay_buttons.csv",
                                      "t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg,buttons\n"
                                      "10,0,0,0,0,0,0,0\n"
                                      "10.0015,0,0,0,0,0,0,1\n"
                                      "10.0035,0,0,0,0,0,0,3\n"
                                      "10.0055,0,0,0,0,0,0,2\n");
  DriverContext ctx;
  ctx.period_s = 0.001;
  Params p;
  p.set("csv", path);
  auto dev = open_haptic("replay", p, ctx);
  const std::uint32_t expected[] = {0, 0, 1, 1, 3, 3, 2, 2, 2};
  for (std::size_t k = 0; k < std::size(expected); ++k) {
    HapticReading r;
    r.buttons = 0xFF;  // the driver must write the field, not leave it
    (void)dev->read(r);
    EXPECT_EQ(r.buttons, expected[k]) << "read " << k;
  }
}

// --- openhaptics, against the fake HD library and its own 1 kHz servo thread ---

/// Stands in for the rtms thread: every ms it reads the device and sends the command the
/// test set, with an AllocGuard armed on it, until stalled or stopped.
class RtThread {
 public:
  explicit RtThread(OpenHapticsTouch& touch) : touch_(touch), thread_([this] { run(); }) {}
  ~RtThread() {
    stop_.store(true);
    thread_.join();
  }
  void set(double x, double y, double z) {
    x_.store(x);
    y_.store(y);
    z_.store(z);
  }
  void torque(bool on) { torque_.store(on); }
  void stall(bool on) { stall_.store(on); }
  [[nodiscard]] std::uint64_t heap_calls() const { return heap_calls_.load(); }
  [[nodiscard]] IoStatus last_status() const { return status_.load(); }

 private:
  void run() {
    rt::AllocGuard guard;
    guard.arm();
    HapticReading r;
    auto next = std::chrono::steady_clock::now();
    while (!stop_.load()) {
      next += std::chrono::milliseconds(1);
      std::this_thread::sleep_until(next);
      if (stall_.load()) continue;
      status_.store(touch_.read(r));
      const Vec3 v(x_.load(), y_.load(), z_.load());
      if (torque_.load())
        (void)touch_.apply_joint_torque(v);
      else
        (void)touch_.apply_force(v);
      heap_calls_.store(guard.counts().total());
    }
    guard.disarm();
  }
  OpenHapticsTouch& touch_;
  std::atomic<double> x_{0}, y_{0}, z_{0};
  std::atomic<bool> torque_{false}, stall_{false}, stop_{false};
  std::atomic<std::uint64_t> heap_calls_{0};
  std::atomic<IoStatus> status_{IoStatus::kDown};
  std::thread thread_;
};

double norm(const std::array<double, 3>& v) {
  return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

class OpenHapticsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    fake_hd::reset();
    servo_heap_before_ = fake_hd::servo_guard().counts().total();
  }
  template <class F>
  static void device(F f) {
    auto l = fake_hd::lock();
    f(fake_hd::state());
  }
  static fake_hd::State snapshot() {
    auto l = fake_hd::lock();
    return fake_hd::state();
  }
  static void ticks(std::uint64_t n) { ASSERT_TRUE(fake_hd::wait_ticks(n)); }
  /// Waits (up to 5 s) until `pred(state)` holds.
  template <class P>
  static bool until(P pred) {
    for (int k = 0; k < 5000; ++k) {
      {
        auto l = fake_hd::lock();
        if (pred(fake_hd::state())) return true;
      }
      if (!fake_hd::wait_ticks(1)) return false;
    }
    return false;
  }
  /// Fast slew and a lenient freshness bound, so the tests that do not test them are
  /// quick and immune to a loaded machine's scheduling.
  static Params quick() {
    Params p;
    p.set("slew_n_per_ms", "0.1");
    p.set("stale_ticks", "200");
    return p;
  }
  std::string drain(DriverLog& log) {
    std::string all;
    LogLine l;
    while (log.pop(l)) all += std::string(l.text()) + "\n";
    return all;
  }
  std::uint64_t servo_heap_calls() const {
    return fake_hd::servo_guard().counts().total() - servo_heap_before_;
  }
  std::shared_ptr<DriverLog> log_ = std::make_shared<DriverLog>();
  std::uint64_t servo_heap_before_ = 0;
};

TEST_F(OpenHapticsTest, RunsOnTheLibrarysOwnServoThreadAt1kHzAndShutsDownCleanly) {
  {
    OpenHapticsTouch touch(OpenHapticsConfig{}, log_);
    const auto s = snapshot();
    EXPECT_TRUE(s.scheduler_running);
    EXPECT_TRUE(s.force_enabled);
    EXPECT_TRUE(s.clamping_enabled);
    EXPECT_EQ(s.scheduler_rate, 1000u);
    // Nobody ticks: the fake's servo thread runs the callback by itself, once a tick (its
    // rate by the wall clock is OpenHapticsWallClock's, run alone).
    const std::uint64_t f0 = touch.stats().frames;
    const std::uint64_t t0 = snapshot().ticks;
    ticks(100);
    const std::uint64_t frames = touch.stats().frames - f0;
    const std::uint64_t ticked = snapshot().ticks - t0;
    // One frame a tick; reading the two counters apart lets one tick fall either side.
    EXPECT_GE(frames, 99u);
    EXPECT_LE(frames, ticked + 1) << "more callbacks than servo ticks";
  }
  const auto s = snapshot();
  ASSERT_GE(s.calls.size(), 4u);
  EXPECT_EQ(s.calls.front(), "hdInitDevice:default");
  EXPECT_EQ(s.calls.back(), "hdDisableDevice");
  EXPECT_FALSE(s.scheduler_running);
}

// The servo thread's rate by the wall clock, alone on the machine (a *WallClock suite is
// RUN_SERIAL): 200 ms of callbacks at the 1 kHz the driver asks for, 0.5–1.2 a millisecond
// (the lower margin for TSan's slow-down and a late wake, the upper for a short sleep).
class OpenHapticsWallClock : public OpenHapticsTest {};

TEST_F(OpenHapticsWallClock, TheServoThreadCallsTheDriverAt1kHz) {
  OpenHapticsTouch touch(OpenHapticsConfig{}, log_);
  ASSERT_EQ(snapshot().scheduler_rate, 1000u);
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t f0 = touch.stats().frames;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const double rate = static_cast<double>(touch.stats().frames - f0) / ms;
  EXPECT_GT(rate, 0.5) << "callbacks per ms";
  EXPECT_LT(rate, 1.2) << "callbacks per ms";
}

TEST_F(OpenHapticsTest, InitFailureNamesTheHdErrorAndItsString) {
  device([](auto& s) { s.init_error = HD_COMM_ERROR; });
  try {
    OpenHapticsTouch touch(OpenHapticsConfig{}, log_);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(
        std::string(e.what()).find("hdInitDevice failed: HD error 0x302 (Communication error"),
        std::string::npos)
        << e.what();
  }
}

TEST_F(OpenHapticsTest, AnglesBothButtonsAndForceConventions) {
  Params p = quick();
  p.set("angle_sign", std::vector<std::string>{"1", "-1", "1", "1", "1", "1"});
  p.set("angle_offset_deg", std::vector<std::string>{"0", "0", "10", "0", "0", "0"});
  p.set("force_sign", std::vector<std::string>{"1", "1", "-1"});
  device([](auto& s) {
    s.joint_angles = {0.1, 0.2, 0.3};
    s.gimbal_angles = {0.4, 0.5, 0.6};
    s.buttons = HD_DEVICE_BUTTON_1 | HD_DEVICE_BUTTON_2;
  });
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
  ticks(3);
  HapticReading r;
  ASSERT_EQ(touch.read(r), IoStatus::kOk);
  EXPECT_NEAR(r.angles_rad[1], -0.2, 1e-15);
  EXPECT_NEAR(r.angles_rad[2], 0.3 + 10 * kDeg, 1e-15);
  EXPECT_NEAR(r.angles_rad[5], 0.6, 1e-15);
  EXPECT_EQ(r.buttons, 3u);
  device([](auto& s) { s.buttons = HD_DEVICE_BUTTON_2; });  // read every tick
  ticks(2);
  (void)touch.read(r);
  EXPECT_EQ(r.buttons, 2u);
  RtThread rt(touch);
  rt.set(1.0, -2.0, 0.5);
  EXPECT_TRUE(until([](const auto& s) {
    return s.force == std::array<double, 3>{1.0, -2.0, -0.5};
  }));
  rt.set(std::nan(""), 1.0, 0.0);  // a non-finite axis is never sent to the device
  EXPECT_TRUE(until([](const auto& s) { return s.force == std::array<double, 3>{0.0, 1.0, 0.0}; }));
}

TEST_F(OpenHapticsTest, JointTorqueOutputInMilliNewtonMetresWithTheJointsSigns) {
  Params p = quick();
  p.set("output", "joint_torque");
  p.set("angle_sign", std::vector<std::string>{"1", "-1", "1", "1", "1", "1"});
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
  EXPECT_TRUE(touch.wants_joint_torque());
  RtThread rt(touch);
  rt.torque(true);
  rt.set(0.1, 0.02, -0.05);  // N·m in rtms's convention
  EXPECT_TRUE(until([](const auto& s) {
    return std::abs(s.joint_torque[0] - 100.0) < 1e-9 &&
           std::abs(s.joint_torque[1] + 20.0) < 1e-9 && std::abs(s.joint_torque[2] + 50.0) < 1e-9;
  })) << snapshot().joint_torque[0]
      << " " << snapshot().joint_torque[1] << " " << snapshot().joint_torque[2];
  EXPECT_EQ(snapshot().force, (std::array<double, 3>{0.0, 0.0, 0.0}));
  rt.set(1.0, 0.0, 0.0);  // 1000 mN·m: clamped to torque_limit_mnm
  EXPECT_TRUE(until([](const auto& s) { return std::abs(s.joint_torque[0] - 300.0) < 1e-9; }));
  rt.torque(false);  // a force to a joint-torque device renders nothing
  EXPECT_TRUE(until([](const auto& s) { return norm(s.joint_torque) == 0.0; }));
}

TEST_F(OpenHapticsTest, UncalibratedStartIsNotReadyUntilTheStylusIsInTheInkwell) {
  device([](auto& s) { s.calibration = HD_CALIBRATION_NEEDS_MANUAL_INPUT; });
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(quick()), log_);
  EXPECT_EQ(touch.limits().calibration_style, HD_CALIBRATION_INKWELL);
  RtThread rt(touch);
  rt.set(1.0, 0.0, 0.0);
  ticks(50);
  EXPECT_EQ(rt.last_status(), IoStatus::kNotReady);
  EXPECT_NE(touch.not_ready_reason().find("put the stylus in the inkwell"), std::string::npos);
  EXPECT_EQ(snapshot().force, (std::array<double, 3>{0.0, 0.0, 0.0}));  // nothing rendered
  EXPECT_EQ(snapshot().calibrations, 0u);
  device([](auto& s) { s.inkwell = true; });
  EXPECT_TRUE(until([](const auto& s) { return s.calibration == HD_CALIBRATION_OK; }));
  ticks(5);
  const IoStatus st = rt.last_status();  // kStale: no servo tick since its last read
  EXPECT_TRUE(st == IoStatus::kOk || st == IoStatus::kStale) << to_string(st);
  EXPECT_TRUE(touch.not_ready_reason().empty());
  EXPECT_EQ(snapshot().calibrations, 1u);
  EXPECT_TRUE(until([](const auto& s) { return s.force[0] == 1.0; }));
  const std::string log = drain(*log_);
  EXPECT_NE(log.find("needs calibration: put the stylus in the inkwell"), std::string::npos) << log;
  EXPECT_NE(log.find("calibrated"), std::string::npos) << log;
}

TEST_F(OpenHapticsTest, AStalledRtThreadGetsZeroForceWithinTheBoundThenASlewedRise) {
  Params p;
  p.set("stale_ticks", "20");
  p.set("slew_n_per_ms", "0.05");
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
  RtThread rt(touch);
  rt.set(1.0, 0.0, 0.0);
  ASSERT_TRUE(until([](const auto& s) { return s.force[0] == 1.0; }));
  rt.stall(true);
  // One command may still be on its way when the stall begins: 20 ticks + that one + the
  // tick that notices.
  ticks(20 + 3);
  EXPECT_EQ(snapshot().force[0], 0.0);
  EXPECT_GE(touch.stats().stale_episodes, 1u);
  EXPECT_GE(touch.stats().stale_ticks, 1u);
  device([](auto& s) { s.force_rise_max = 0.0; });
  rt.stall(false);
  ASSERT_TRUE(until([](const auto& s) { return s.force[0] == 1.0; }));
  // Back through the slew: never more than one step (0.05 N) from one tick to the next.
  const double rise = snapshot().force_rise_max;
  EXPECT_GT(rise, 0.0);
  EXPECT_LE(rise, 0.05 + 1e-12);
}

TEST_F(OpenHapticsTest, WarmMotorsReduceTheForceThenRestoreIt) {
  Params p = quick();
  p.set("warm_clear_ms", "100");
  p.set("comm_fault_frames", "100000");
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
  RtThread rt(touch);
  rt.set(2.0, 0.0, 0.0);
  ASSERT_TRUE(until([](const auto& s) { return s.force[0] == 2.0; }));
  device([](auto& s) { s.warm = true; });
  // Down to the device's nominal continuous force (0.88 N by default), at once: the
  // frame after the first report.
  ticks(3);
  EXPECT_NEAR(snapshot().force[0], 0.88, 1e-9);
  EXPECT_TRUE(touch.warm());
  ticks(300);
  EXPECT_NEAR(snapshot().force[0], 0.88, 1e-9);   // held while the device reports it
  EXPECT_NE(rt.last_status(), IoStatus::kFault);  // recoverable
  device([](auto& s) { s.warm = false; });
  EXPECT_TRUE(until([](const auto& s) { return s.force[0] == 2.0; }));
  EXPECT_FALSE(touch.warm());
  EXPECT_GT(touch.stats().warm_errors, 0u);
  const std::string log = drain(*log_);
  EXPECT_NE(log.find("HD error 0x0200 \"Motors are warm\""), std::string::npos) << log;
  // Reported every frame by the device, logged at most once a second — also with
  // another error in every frame between.
  EXPECT_LE(std::count(log.begin(), log.end(), '\n'), 3) << log;
  device([](auto& s) {
    s.warm = true;
    s.comm_errors = 300;
  });
  ticks(300);
  device([](auto& s) {
    s.warm = false;
    s.comm_errors = 0;
  });
  const std::string both = drain(*log_);
  EXPECT_LE(std::count(both.begin(), both.end(), '\n'), 3) << both;
  EXPECT_NE(both.find("0x0302"), std::string::npos) << both;
}

TEST_F(OpenHapticsTest, AMaxForceCutOutIsReenabledOnlyAfterTheHoldOffWithASmallCommand) {
  Params p = quick();
  p.set("cutout_holdoff_ms", "200");
  p.set("reenable_below_n", "0.1");
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
  RtThread rt(touch);
  rt.set(0.5, 0.0, 0.0);
  ASSERT_TRUE(until([](const auto& s) { return s.force[0] == 0.5; }));
  const std::uint64_t enables = snapshot().force_enables;
  device([](auto& s) { s.frame_error = HD_EXCEEDED_MAX_FORCE; });
  ASSERT_TRUE(until([](const auto& s) { return !s.force_enabled; }));
  ticks(2);
  EXPECT_EQ(snapshot().force_enables, enables);  // not in the frame of the cut-out
  EXPECT_TRUE(touch.cut_out());
  EXPECT_TRUE(until([](const auto& s) { return s.force[0] == 0.0; }));  // faded
  ticks(300);  // past the hold-off, but 0.5 N is still asked for
  EXPECT_FALSE(snapshot().force_enabled);
  EXPECT_EQ(touch.stats().reenables, 0u);
  rt.set(0.05, 0.0, 0.0);
  ASSERT_TRUE(until([](const auto& s) { return s.force_enabled; }));
  const auto s = snapshot();
  EXPECT_GE(s.enable_tick - s.cutout_tick, 200u);
  EXPECT_EQ(touch.stats().reenables, 1u);
  EXPECT_EQ(touch.stats().max_force_errors, 1u);
  EXPECT_TRUE(until([](const auto& st) { return st.output_force[0] == 0.05; }));
  // A velocity cut-out while the command is already small: back after the hold-off,
  // not before.
  const std::uint64_t enables2 = snapshot().force_enables;
  device([](auto& st) { st.frame_error = HD_EXCEEDED_MAX_VELOCITY; });
  ASSERT_TRUE(until([&](const auto& st) { return st.force_enables > enables2; }));
  const auto s2 = snapshot();
  EXPECT_GE(s2.enable_tick - s2.cutout_tick, 200u);
  EXPECT_LT(s2.enable_tick - s2.cutout_tick, 400u);
  const std::string log = drain(*log_);
  EXPECT_NE(log.find("HD error 0x0201 \"Exceeded max force\""), std::string::npos) << log;
  EXPECT_NE(log.find("HD error 0x0203 \"Exceeded max velocity\""), std::string::npos) << log;
}

TEST_F(OpenHapticsTest, KCommErrorsInARowFaultAndKMinusOneDoNot) {
  Params p = quick();
  p.set("comm_fault_frames", "5");
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
  ticks(3);
  device([](auto& s) { s.comm_errors = 4; });
  ASSERT_TRUE(until([](const auto& s) { return s.comm_errors == 0; }));
  ticks(3);
  HapticReading r;
  EXPECT_NE(touch.read(r), IoStatus::kFault);
  EXPECT_EQ(touch.stats().transient_errors, 4u);
  device([](auto& s) { s.comm_errors = 5; });
  ASSERT_TRUE(until([](const auto& s) { return s.comm_errors == 0; }));
  ticks(3);
  EXPECT_EQ(touch.read(r), IoStatus::kFault);
  const std::string log = drain(*log_);
  EXPECT_NE(log.find("HD error 0x0302 \"Communication error\""), std::string::npos) << log;
  EXPECT_NE(log.find("in a row: device fault"), std::string::npos) << log;
}

TEST_F(OpenHapticsTest, EveryErrorOnTheStackIsDrainedEachFrameAndAFaultLatches) {
  OpenHapticsTouch touch(OpenHapticsConfig::from_params(quick()), log_);
  ticks(3);
  device([](auto& s) {
    s.comm_errors = 1;
    s.frame_error = HD_EXCEEDED_MAX_VELOCITY;  // both in the same frame
  });
  ASSERT_TRUE(until([](const auto& s) { return s.comm_errors == 0 && s.frame_error == 0; }));
  ticks(2);
  EXPECT_EQ(touch.stats().transient_errors, 1u);
  EXPECT_EQ(touch.stats().max_velocity_errors, 1u);
  // Nothing was left on HD's stack for a later frame.
  EXPECT_EQ(snapshot().errors_left_max, 0u);
  device([](auto& s) { s.frame_error = HD_DEVICE_FAULT; });
  ticks(3);
  HapticReading r;
  EXPECT_EQ(touch.read(r), IoStatus::kFault);
  EXPECT_EQ(touch.stats().other_errors, 1u);
}

TEST_F(OpenHapticsTest, NominalLimitsAreReadLoggedAndTheClampApplied) {
  device([](auto& s) { s.nominal_max_force_n = 2.0; });
  {
    OpenHapticsTouch touch(OpenHapticsConfig::from_params(quick()), log_);
    EXPECT_EQ(touch.limits().max_force_n, 2.0);
    EXPECT_EQ(touch.limits().max_continuous_force_n, 0.88);
    EXPECT_EQ(touch.limits().max_stiffness_n_mm, 1.26);
    EXPECT_EQ(touch.limits().force_limit_n, 2.0);
    EXPECT_TRUE(snapshot().clamping_enabled);
    RtThread rt(touch);
    rt.set(0.0, 3.0, 4.0);  // 5 N: scaled to 2 N, direction kept
    EXPECT_TRUE(until([](const auto& s) {
      return std::abs(s.force[1] - 1.2) < 1e-9 && std::abs(s.force[2] - 1.6) < 1e-9;
    })) << snapshot().force[1];
    ticks(20);
    EXPECT_LE(norm(snapshot().force), 2.0 + 1e-12);
    const std::string log = drain(*log_);
    EXPECT_NE(log.find("nominal max force 2.000 N, continuous 0.880 N, stiffness 1.260 N/mm"),
              std::string::npos)
        << log;
  }
  Params p = quick();
  p.set("force_limit_n", "1.0");
  {
    OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
    RtThread rt(touch);
    rt.set(5.0, 0.0, 0.0);
    EXPECT_TRUE(until([](const auto& s) { return s.force[0] == 1.0; }));
    ticks(20);
    EXPECT_EQ(snapshot().force[0], 1.0);
  }
  p.set("force_limit_n", "2.5");
  try {
    OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
    ADD_FAILURE() << "a limit above the device's accepted";
  } catch (const ParamError& e) {
    EXPECT_NE(std::string(e.what()).find("above the device's HD_NOMINAL_MAX_FORCE 2.0"),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(snapshot().initialised);
}

TEST_F(OpenHapticsTest, NoHeapCallInTheServoCallbackNorOnTheRtThread) {
  device([](auto& s) { s.calibration = HD_CALIBRATION_NEEDS_MANUAL_INPUT; });
  std::uint64_t rt_heap = 0;
  {
    Params p = quick();
    p.set("cutout_holdoff_ms", "20");
    p.set("warm_clear_ms", "20");
    p.set("comm_fault_frames", "3");
    OpenHapticsTouch touch(OpenHapticsConfig::from_params(p), log_);
    {
      RtThread rt(touch);
      rt.set(0.05, 0.0, 0.0);
      ticks(20);
      // Every path of the callback: calibration, warm motors, a cut-out and its
      // re-enable, transient errors, a stall, a fault — and the log lines they write.
      device([](auto& s) { s.inkwell = true; });
      ticks(20);
      device([](auto& s) { s.warm = true; });
      ticks(50);
      device([](auto& s) {
        s.warm = false;
        s.frame_error = HD_EXCEEDED_MAX_FORCE_IMPULSE;
      });
      EXPECT_TRUE(until([](const auto& s) { return s.force_enables >= 2; }));
      device([](auto& s) { s.comm_errors = 2; });
      ticks(10);
      rt.stall(true);
      ticks(250);
      rt.stall(false);
      device([](auto& s) { s.comm_errors = 3; });
      ticks(10);
      EXPECT_EQ(rt.last_status(), IoStatus::kFault);
      rt_heap = rt.heap_calls();
    }
    EXPECT_GT(touch.stats().reenables, 0u);
    EXPECT_GT(touch.stats().warm_errors, 0u);
    EXPECT_GT(touch.stats().stale_ticks, 0u);
  }  // the scheduler stops: the servo thread's guard is disarmed
  EXPECT_EQ(rt_heap, 0u);
  EXPECT_EQ(servo_heap_calls(), 0u);
  EXPECT_GE(drain(*log_).size(), 1u);
}

TEST_F(OpenHapticsTest, CycleCallsAllocateNothing) {
  OpenHapticsTouch touch(OpenHapticsConfig{}, log_);
  ScriptedTouchConfig full;  // a schedule at capacity: the longest scan read() can make
  for (std::size_t i = 0; i < ScriptedTouchConfig::kMaxButtonSteps; ++i)
    full.buttons[i] = {0.1 * static_cast<double>(i + 1), static_cast<std::uint32_t>(i % 4)};
  full.button_steps = ScriptedTouchConfig::kMaxButtonSteps;
  ScriptedTouch scripted(full);
  const MasterTrack track({0.0, 1.0}, {JointVec::Zero(), JointVec::Ones()}, {1u, 2u});
  ticks(1);
  HapticReading r;
  rt::AllocGuard guard;
  guard.arm();
  double sink = 0.0;
  for (int k = 0; k < 5'000; ++k) {
    (void)touch.read(r);
    (void)touch.apply_force(Vec3(0.1, 0.0, 0.0));
    (void)scripted.read(r);
    (void)scripted.apply_force(Vec3::Zero());
    sink += track.sample(k * 1e-4)[0] + track.buttons_at(k * 1e-4);
  }
  guard.disarm();
  EXPECT_GT(sink, 0.0);
  EXPECT_EQ(guard.counts().total(), 0u);
}

}  // namespace
}  // namespace rtms::drivers
