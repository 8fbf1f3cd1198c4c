// The virtual rig (transport: sim of the cia402 and cia406 drivers): the real drivers,
// opened through the registry as the executive opens them, over the bit-timed bus
// against the simulated drives and encoders on the MuJoCo arm, cycled on a virtual clock
// the way the rt loop cycles them. The executive-level run (state, allocations, the
// summary) is tests/executive's; this one checks the bus and the devices.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <memory>
#include <numbers>
#include <string>
#include <tuple>
#include <vector>

#include "rtms/drivers/can/bit_timing.hpp"
#include "rtms/drivers/can/monitor.hpp"
#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/bus_budget.hpp"
#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/params.hpp"
#include "rtms/drivers/servo_stop.hpp"
#include "rtms/registry/registry.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/sim/sim_arm.hpp"
#include "rtms/sim/virtual_bus.hpp"

#ifndef RTMS_SOURCE_DIR
#error "RTMS_SOURCE_DIR must name the source tree (for config/hp3j.xml)"
#endif

namespace rtms::drivers::testing {
namespace {

constexpr std::int64_t kStartNs = 1'000'000'000;

std::vector<std::string> six(const char* v) { return {v, v, v, v, v, v}; }

struct Layout {
  std::string servo_if = "can0";
  std::string encoder_if = "can1";
  /// Each drive's interface (the servo's per-axis `interface`); empty: servo_if for all.
  std::vector<std::string> servo_ifs;
  /// The joint feedback from the drives' own 0x6064 (the cia402 encoder), no encoders.
  bool drive_positions = false;
  double period_s = 0.0025;
  long bitrate = 1'000'000;
  std::string sync_placement;   ///< empty: the drivers' default
  std::string brake_engage_ms;  ///< every joint's; empty: the simulated arm's default
  /// The driver's (the config's belief) brake_engage_ms and quick_stop_decel_rad_s2, every
  /// axis's; empty: the driver's defaults.
  std::string driver_brake_engage_ms;
  std::string quick_stop_decel_rad_s2;
  /// The simulated drives' speed loop (sim_speed_gain_nms, sim_speed_integral_ms); empty:
  /// their factory P loop.
  std::vector<std::string> sim_speed_gain_nms;
  std::vector<std::string> sim_speed_integral_ms;
};

// The rig template's drive and encoder parameters (config/hp3j-canopen.yaml), as
// config/rig-sim.yaml runs them.
Params servo_params(const Layout& l) {
  Params p("drivers.servo.params");
  if (l.servo_ifs.empty())
    p.set("interface", l.servo_if);
  else
    p.set("interface", l.servo_ifs);
  p.set("transport", "sim");
  if (l.drive_positions) {  // the servo makes the arm: no encoder opens before it
    p.set("sim_model", std::string(RTMS_SOURCE_DIR) + "/config/hp3j.xml");
    p.set("sim_initial_q_deg", {"0", "30", "20", "0", "-50", "0"});
    if (!l.brake_engage_ms.empty()) p.set("sim_brake_engage_ms", six(l.brake_engage_ms.c_str()));
  }
  p.set("bitrate", std::to_string(l.bitrate));
  p.set("rated_torque_nm", {"1.27", "1.27", "0.64", "0.16", "0.16", "0.16"});
  p.set("gear_ratio", {"100", "100", "80", "60", "60", "30"});
  p.set("counts_per_rev", six("131072"));
  if (!l.sync_placement.empty()) p.set("sync_placement", l.sync_placement);
  if (!l.driver_brake_engage_ms.empty())
    p.set("brake_engage_ms", six(l.driver_brake_engage_ms.c_str()));
  if (!l.quick_stop_decel_rad_s2.empty())
    p.set("quick_stop_decel_rad_s2", six(l.quick_stop_decel_rad_s2.c_str()));
  if (!l.sim_speed_gain_nms.empty()) p.set("sim_speed_gain_nms", l.sim_speed_gain_nms);
  if (!l.sim_speed_integral_ms.empty()) p.set("sim_speed_integral_ms", l.sim_speed_integral_ms);
  return p;
}

Params encoder_params(const Layout& l) {
  Params p("drivers.encoder.params");
  p.set("interface", l.encoder_if);
  p.set("transport", "sim");
  p.set("bitrate", std::to_string(l.bitrate));
  p.set("sim_model", std::string(RTMS_SOURCE_DIR) + "/config/hp3j.xml");
  p.set("sim_initial_q_deg", {"0", "30", "20", "0", "-50", "0"});
  if (!l.brake_engage_ms.empty()) p.set("sim_brake_engage_ms", six(l.brake_engage_ms.c_str()));
  if (!l.sync_placement.empty()) p.set("sync_placement", l.sync_placement);
  return p;
}

// Gravity-holding PD on the encoders' reading: enough to keep the arm where it is.
JointVec hold(const JointReading& r, const JointVec& target) {
  const JointVec kp = (JointVec() << 400, 800, 400, 60, 40, 20).finished();
  JointVec u;
  for (int i = 0; i < 6; ++i) u[i] = kp[i] * (target[i] - r.q_rad[i]);
  return u;
}

class VirtualRig {
 public:
  explicit VirtualRig(const Layout& l, bool record = false) : layout_(l), clock_(kStartNs) {
    ctx_.period_s = l.period_s;
    ctx_.record_can = record;
    ctx_.use_clock(clock_);
    encoder_ = l.drive_positions ? open_encoder("cia402", Params("drivers.encoder.params"), ctx_)
                                 : open_encoder("cia406", encoder_params(l), ctx_);
    servo_ = open_servo("cia402", servo_params(l), ctx_);
    period_ns_ = std::llround(l.period_s * 1e9);
  }
  /// One cycle; `late_ns` wakes it that late (the next one is on time again). The
  /// master's calls take no time unless `read_at_ns` / `command_at_ns` (after the wake)
  /// say when the encoder read and the servo command happen.
  void cycle(rt::AllocGuard* guard = nullptr, std::int64_t late_ns = 0, std::int64_t read_at_ns = 0,
             std::int64_t command_at_ns = 0) {
    wake_ns_ = kStartNs + cycles_ * period_ns_ + late_ns;
    clock_.advance_to_ns(wake_ns_);
    if (guard) guard->arm();
    encoder_->cycle_start();
    servo_->cycle_start();
    clock_.advance_to_ns(wake_ns_ + read_at_ns);
    const IoStatus s = encoder_->read(reading_);
    read_status_ = s;
    if (have_target_) target_ += target_rad_s_ * (static_cast<double>(period_ns_) * 1e-9);
    const JointVec u = have_target_ ? hold(reading_, target_) : JointVec::Zero();
    clock_.advance_to_ns(wake_ns_ + std::max(read_at_ns, command_at_ns));
    servo_->command(u);
    if (guard) guard->disarm();
    if (s == IoStatus::kOk && !have_target_) {
      target_ = reading_.q_rad;
      have_target_ = true;
    }
    ++cycles_;
  }
  bool run_until(const std::function<bool()>& done, int max_cycles) {
    for (int k = 0; k < max_cycles && !done(); ++k) cycle();
    return done();
  }
  bool enable() {
    if (!run_until([&] { return cia402().started(); }, 2000)) return false;
    servo_->enable();
    return run_until([&] { return servo_->status().enabled; }, 200);
  }
  canopen::Cia402Servo& cia402() { return *dynamic_cast<canopen::Cia402Servo*>(servo_.get()); }
  /// What the encoder's last read said.
  IoStatus read_status() const { return read_status_; }
  /// The simulated arm's own time: one step of the period per cycle.
  double arm_time_s() const { return ctx_.find<SimArm>("sim-arm")->time_s(); }
  /// The hold's target moves at this rate from the next cycle on (zero: it stays).
  void move_target(const JointVec& rad_s) { target_rad_s_ = rad_s; }
  Servo& servo() { return *servo_; }
  const JointReading& reading() const { return reading_; }
  std::vector<can::BusReport> reports() const {
    std::vector<can::BusReport> out;
    if (auto m = ctx_.find<can::BusMonitors>(can::kBusMonitorsKey))
      for (const auto& b : m->list) out.push_back(b->report());
    return out;
  }
  std::shared_ptr<can::VirtualBus> bus(const std::string& interface) {
    return ctx_.find<can::VirtualBus>("virtual-bus:" + interface);
  }
  // The budget's load of each interface for this layout: nominal (unstuffed) and the
  // worst case (every frame stuffed as much as it can be).
  std::pair<double, double> budget(const std::string& interface) {
    std::vector<can::BusUse> uses;
    DriverContext scratch;
    scratch.period_s = layout_.period_s;
    // The servo first, as config::check_drivers checks them (the cia402 encoder needs it).
    for (auto [kind, name, params] :
         {std::tuple{DriverKind::kServo, "cia402", servo_params(layout_)},
          layout_.drive_positions
              ? std::tuple{DriverKind::kEncoder, "cia402", Params("drivers.encoder.params")}
              : std::tuple{DriverKind::kEncoder, "cia406", encoder_params(layout_)}}) {
      const DriverCheck c = check_driver(kind, name, params, scratch);
      uses.insert(uses.end(), c.can.begin(), c.can.end());
    }
    for (const auto& l : can::bus_budget(uses, layout_.period_s))
      if (l.bus.interface == interface) return {l.load_nominal(), l.load_worst()};
    return {-1, -1};
  }
  long cycles() const { return cycles_; }
  std::int64_t wake_ns() const { return wake_ns_; }
  std::int64_t period_ns() const { return period_ns_; }
  /// Every frame the rig's wire carried since the last call (record on), at its end of
  /// frame.
  std::vector<can::RecordedFrame> recorded(const std::string& interface) {
    std::vector<can::RecordedFrame> out;
    can::RecordedFrame r;
    while (bus(interface)->pop_recorded(r)) out.push_back(r);
    return out;
  }

 private:
  Layout layout_;
  rt::VirtualClock clock_;
  DriverContext ctx_;
  std::unique_ptr<Encoder> encoder_;
  std::unique_ptr<Servo> servo_;
  JointReading reading_{};
  IoStatus read_status_ = IoStatus::kDown;
  JointVec target_ = JointVec::Zero();
  JointVec target_rad_s_ = JointVec::Zero();
  bool have_target_ = false;
  std::int64_t period_ns_ = 0;
  std::int64_t wake_ns_ = 0;
  long cycles_ = 0;
};

const can::BusReport* find(const std::vector<can::BusReport>& r, const std::string& interface) {
  for (const auto& b : r)
    if (b.interface == interface) return &b;
  return nullptr;
}

TEST(VirtualRig, TheTemplateLayoutStartsEnablesAndHoldsTheArmForTenSeconds) {
  VirtualRig rig(Layout{});
  ASSERT_TRUE(rig.enable());
  ASSERT_TRUE(rt::AllocGuard::hooks_active());
  rt::AllocGuard guard;
  const long cycles = 4000;  // 10 s at 2.5 ms
  for (long k = 0; k < cycles; ++k) rig.cycle(k >= 100 ? &guard : nullptr);
  EXPECT_TRUE(rig.servo().status().enabled);
  EXPECT_FALSE(rig.servo().status().fault);
  EXPECT_EQ(guard.counts().allocations(), 0u) << "the drivers and the rig allocate in a cycle";
  // The arm holds where it started, under gravity, through the CAN loop.
  const double q2_deg = rig.reading().q_rad[1] * 180.0 / std::numbers::pi;
  EXPECT_NEAR(q2_deg, 30.0, 3.0);  // P only: gravity leaves a small error
  const auto reports = rig.reports();
  ASSERT_EQ(reports.size(), 2u);
  for (const char* interface : {"can0", "can1"}) {
    const can::BusReport* r = find(reports, interface);
    ASSERT_NE(r, nullptr) << interface;
    EXPECT_TRUE(r->timed);
    EXPECT_EQ(r->bitrate_bps, 1'000'000u);
    EXPECT_GT(r->cycles, static_cast<std::uint64_t>(cycles - 10)) << interface;
    EXPECT_EQ(r->tpdo_missing, 0u) << interface;
    EXPECT_EQ(r->rpdo_deadline_faults, 0u) << interface;
    EXPECT_EQ(r->tx_queue_full, 0u) << interface;
    const auto [nominal, worst] = rig.budget(interface);
    std::printf(
        "%s: budget nominal %.4f worst %.4f, measured mean %.4f max %.4f, TPDO after "
        "SYNC p50 %.0f p99 %.0f us\n",
        interface, nominal, worst, r->load_mean, r->load_max, r->tpdo_after_sync_p50_us,
        r->tpdo_after_sync_p99_us);
    // Measured on the wire, the real frames carry stuff bits the nominal count leaves
    // out (CANopen's data is zero-heavy: ≈ 9 %), and a cycle with heartbeats in it is
    // busier than the average the budget spreads them over; no cycle can exceed the
    // worst case.
    EXPECT_GE(r->load_mean, nominal) << interface;
    EXPECT_LE(r->load_mean, nominal * 1.12) << interface;
    EXPECT_LE(r->load_max, worst) << interface;
    EXPECT_GT(r->tpdo_after_sync_count, 0u);
    EXPECT_LT(r->tpdo_after_sync_p99_us, 2500.0);
  }
}

// --- The 1 kHz layout: the drives on three buses, their own positions the feedback ------

// The rig template's layout (config/hp3j-canopen.yaml): two drives a bus, 1 ms.
Layout kilohertz_layout() {
  Layout l;
  l.period_s = 0.001;
  l.servo_ifs = {"can0", "can0", "can1", "can1", "can2", "can2"};
  l.drive_positions = true;
  return l;
}

// The RPDO and TPDO1 node ids a recording carries.
std::pair<std::vector<int>, std::vector<int>> pdo_nodes(const std::vector<can::RecordedFrame>& fs,
                                                        std::size_t& syncs) {
  std::vector<int> rpdo, tpdo;
  syncs = 0;
  for (const auto& r : fs) {
    const std::uint32_t fn = r.frame.id & 0x780, node = r.frame.id & 0x7F;
    std::vector<int>* v = fn == canopen::cob::kRpdo1   ? &rpdo
                          : fn == canopen::cob::kTpdo1 ? &tpdo
                                                       : nullptr;
    if (r.frame.id == canopen::cob::kSync) ++syncs;
    if (v != nullptr && std::find(v->begin(), v->end(), static_cast<int>(node)) == v->end())
      v->push_back(static_cast<int>(node));
  }
  std::sort(rpdo.begin(), rpdo.end());
  std::sort(tpdo.begin(), tpdo.end());
  return {rpdo, tpdo};
}

TEST(VirtualRig, TheKilohertzLayoutHoldsTheArmOnThreeBusesOfTwoDrivesEach) {
  VirtualRig rig(kilohertz_layout(), true);
  ASSERT_TRUE(rig.enable());
  EXPECT_EQ(rig.cia402().bus_count(), 3u);
  for (const char* interface : {"can0", "can1", "can2"}) (void)rig.recorded(interface);
  // Each bus carries its own two drives' PDOs and a SYNC of its own every cycle.
  for (int k = 0; k < 200; ++k) rig.cycle();
  const std::vector<std::pair<const char*, std::vector<int>>> nodes = {
      {"can0", {1, 2}}, {"can1", {3, 4}}, {"can2", {5, 6}}};
  for (const auto& [interface, expected] : nodes) {
    std::size_t syncs = 0;
    const auto [rpdo, tpdo] = pdo_nodes(rig.recorded(interface), syncs);
    EXPECT_EQ(rpdo, expected) << interface;
    EXPECT_EQ(tpdo, expected) << interface;
    EXPECT_NEAR(static_cast<double>(syncs), 200.0, 1.0) << interface;
  }
  ASSERT_TRUE(rt::AllocGuard::hooks_active());
  rt::AllocGuard guard;
  const double t0_s = rig.arm_time_s();
  const long cycles = 10000;  // 10 s at 1 ms
  for (long k = 0; k < cycles; ++k) rig.cycle(&guard);
  // The arm stepped once per cycle, with every drive's torque: it holds.
  EXPECT_NEAR(rig.arm_time_s() - t0_s, static_cast<double>(cycles) * 0.001, 2.5e-3);
  EXPECT_TRUE(rig.servo().status().enabled);
  EXPECT_FALSE(rig.servo().status().fault);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
  EXPECT_EQ(guard.counts().allocations(), 0u) << "the drivers and the rig allocate in a cycle";
  EXPECT_NEAR(rig.reading().q_rad[1] * 180.0 / std::numbers::pi, 30.0, 3.0);
  EXPECT_NEAR(rig.reading().q_rad[4] * 180.0 / std::numbers::pi, -50.0, 3.0);
  const auto reports = rig.reports();
  ASSERT_EQ(reports.size(), 3u);
  for (const char* interface : {"can0", "can1", "can2"}) {
    const can::BusReport* r = find(reports, interface);
    ASSERT_NE(r, nullptr) << interface;
    EXPECT_GT(r->cycles, static_cast<std::uint64_t>(cycles)) << interface;
    EXPECT_EQ(r->tpdo_missing, 0u) << interface;
    EXPECT_EQ(r->rpdo_deadline_faults, 0u) << interface;
    EXPECT_EQ(r->tx_queue_full, 0u) << interface;
    const auto [nominal, worst] = rig.budget(interface);
    std::printf("%s: budget nominal %.4f worst %.4f, measured mean %.4f max %.4f\n", interface,
                nominal, worst, r->load_mean, r->load_max);
    EXPECT_LE(worst, can::kDefaultMaxBusLoad) << interface;
    EXPECT_GE(r->load_mean, nominal) << interface;
    EXPECT_LE(r->load_mean, nominal * 1.12) << interface;
    // With two drives a bus the heartbeats, which the budget spreads over the cycles
    // (the master's every 10 ms, each drive's every 100 ms, each 55 bits or more), are a
    // larger share of a cycle that carries them: such a cycle measures over the worst
    // case (52.8 %, 58.4 % with a drive's first heartbeat after its start beside the
    // others', against 52.3 %), within the limit.
    EXPECT_LE(r->load_max, can::kDefaultMaxBusLoad) << interface;
  }
}

TEST(VirtualRig, ABusOffOfThreeFaultsItsTwoDrivesTheirPositionsGoDownAndTheArmStillSteps) {
  VirtualRig rig(kilohertz_layout());
  ASSERT_TRUE(rig.enable());
  for (int k = 0; k < 100; ++k) rig.cycle();
  can::VirtualBus& can1 = *rig.bus("can1");
  can1.schedule_bus_off(can1.clock().now_ns() + 100 * rt::kNsPerUs, 0);  // stays off
  const double t0_s = rig.arm_time_s();
  for (int k = 0; k < 50; ++k) rig.cycle();
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    const bool on_can1 = i == 2 || i == 3;
    EXPECT_EQ(rig.cia402().axis(i).fault == canopen::AxisFault::kBusOff, on_can1)
        << "axis " << i + 1;
    EXPECT_EQ(rig.cia402().axis(i).lost, on_can1) << "axis " << i + 1;
  }
  const ServoStatus st = rig.servo().status();
  EXPECT_TRUE(st.fault);
  EXPECT_EQ(st.fault_axes, 0b001100u);
  EXPECT_EQ(rig.read_status(), IoStatus::kDown) << "axes 3 and 4 have no position";
  // The two other buses' SYNCs still step the arm, once a cycle.
  EXPECT_NEAR(rig.arm_time_s() - t0_s, 0.050, 2.5e-3);
}

TEST(VirtualRig, TheDrivesPositionsAreStaleForAMissingTpdoAndFaultAfterThree) {
  VirtualRig rig(kilohertz_layout());
  ASSERT_TRUE(rig.enable());
  for (int k = 0; k < 100; ++k) rig.cycle();
  ASSERT_EQ(rig.read_status(), IoStatus::kOk);
  canopen::SimCanopenNode& drive3 = rig.bus("can1")->device(0);
  // One TPDO lost: one read stale, then fresh again.
  drive3.drop_tpdos(1);
  std::vector<IoStatus> seen;
  for (int k = 0; k < 5; ++k) {
    rig.cycle();
    seen.push_back(rig.read_status());
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), IoStatus::kStale), 1);
  EXPECT_EQ(seen.back(), IoStatus::kOk);
  EXPECT_FALSE(rig.servo().status().fault);
  // Three in a row: stale, stale, then the reading faults (tpdo_fault_cycles 3).
  drive3.drop_tpdos(3);
  seen.clear();
  for (int k = 0; k < 6; ++k) {
    rig.cycle();
    seen.push_back(rig.read_status());
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), IoStatus::kStale), 2);
  EXPECT_EQ(std::count(seen.begin(), seen.end(), IoStatus::kFault), 1);
  EXPECT_EQ(rig.cia402().axis(2).fault, canopen::AxisFault::kTpdoMissing);
}

// Today's stop on the virtual rig: the arm held at the template's pose, then the servo
// disabled (controlword 0, target 0 in one cycle). The most axes 2 and 3 move, in degrees,
// until the brakes hold.
std::array<double, 2> sag_of_todays_stop_deg(const std::string& brake_engage_ms) {
  Layout l;
  l.brake_engage_ms = brake_engage_ms;
  VirtualRig rig(l);
  EXPECT_TRUE(rig.enable());
  for (int k = 0; k < 400; ++k) rig.cycle();  // 1 s: settled under the hold
  const JointVec before = rig.reading().q_rad;
  rig.servo().disable();
  std::array<double, 2> sag{};
  for (int k = 0; k < 100; ++k) {  // 250 ms: the brakes hold long before
    rig.cycle();
    for (std::size_t a = 0; a < 2; ++a) {
      const auto j = static_cast<Eigen::Index>(a + 1);
      sag[a] =
          std::max(sag[a], std::abs(rig.reading().q_rad[j] - before[j]) * 180.0 / std::numbers::pi);
    }
  }
  EXPECT_FALSE(rig.servo().status().enabled);
  return sag;
}

TEST(VirtualRig, TodaysStopDisablesAndGravitySagsAxes2And3ForTheBrakesEngageTime) {
  const auto sag = sag_of_todays_stop_deg("50");
  std::printf("today's stop, brakes of 50 ms: axis 2 sags %.3f deg, axis 3 %.3f deg\n", sag[0],
              sag[1]);
  RecordProperty("axis2_sag_deg", ::testing::PrintToString(sag[0]));
  RecordProperty("axis3_sag_deg", ::testing::PrintToString(sag[1]));
  EXPECT_GT(sag[0], 0.5) << "axis 2 drops while its brake engages";
  EXPECT_GT(sag[1], 0.2) << "axis 3 too";
  const auto ideal = sag_of_todays_stop_deg("0");
  std::printf("today's stop, ideal brakes: axis 2 %.4f deg, axis 3 %.4f deg\n", ideal[0], ideal[1]);
  // What is left is the arm's motion in the cycles between the encoders' reading and the
  // SYNC at which the drives act on the disable.
  EXPECT_LT(ideal[0], 0.15 * sag[0]) << "a brake that holds at once: (almost) no sag";
  EXPECT_LT(ideal[1], 0.3 * sag[1]);
}

// --- A stop that holds the arm (drivers::ServoStop on the virtual rig) ------------------

constexpr double kDeg = 180.0 / std::numbers::pi;
constexpr double kAxis2DegS = -10.0;  // with gravity

// What a stop did to the arm: axis 2 (the most loaded) moving at 10 °/s, held by the
// gravity-holding P loop, then stopped `how`: "today" disables at once (controlword 0
// and torque 0 in one cycle), "normal" is ServoStop's held stop (the P loop holding the
// target where the stop found it), "fault" ServoStop's fault stop (the drives' own quick
// stop). sag_deg: the most axes 2 and 3 moved from where they were when the brakes were
// commanded (today: when it disabled) until 250 ms after the servo was disabled.
struct StopOnTheRig {
  double speed_deg_s = 0.0;  ///< axis 2's when the stop came
  std::array<double, 2> sag_deg{};
  std::array<double, 2> travel_deg{};  ///< from the stop's start to the end
  drivers::ServoStopReport report{};
  bool disabled = false;
  double drives_load_max = 0.0;    ///< the drives' bus (can0), its busiest cycle of the run
  double drives_load_worst = 0.0;  ///< and the budget's worst case for it
};
StopOnTheRig stop_on_the_rig(const std::string& how, Layout l = {}) {
  if (l.brake_engage_ms.empty()) l.brake_engage_ms = "50";
  VirtualRig rig(l);
  EXPECT_TRUE(rig.enable());
  for (int k = 0; k < 400; ++k) rig.cycle();  // 1 s: settled under the hold
  JointVec v = JointVec::Zero();
  v[1] = kAxis2DegS / kDeg;
  rig.move_target(v);
  for (int k = 0; k < 180; ++k) rig.cycle();  // 0.5 s at 10 °/s
  StopOnTheRig r;
  const JointVec q_before = rig.reading().q_rad;
  for (int k = 0; k < 20; ++k) rig.cycle();
  r.speed_deg_s = (rig.reading().q_rad[1] - q_before[1]) * kDeg /
                  (20.0 * static_cast<double>(rig.period_ns()) * 1e-9);
  const JointVec q_stop = rig.reading().q_rad;
  rig.move_target(JointVec::Zero());  // the hold keeps the target where the stop found it
  drivers::ServoStop stop;
  JointVec ref = q_stop;
  bool measuring = how == "today";
  if (how == "today")
    rig.servo().disable();
  else
    stop.begin(rig.servo(), how == "fault" ? drivers::StopKind::kFault : drivers::StopKind::kNormal,
               true, rig.wake_ns(), q_stop);
  int after_done = 0;
  for (int k = 0; k < 4000 && after_done < 100; ++k) {  // 100 cycles: 250 ms
    rig.cycle();
    const JointVec& q = rig.reading().q_rad;
    if (how != "today") {
      const bool before_brakes = stop.phase() == drivers::StopPhase::kSettling ||
                                 stop.phase() == drivers::StopPhase::kQuickStopping;
      stop.step(rig.servo(), rig.servo().status(), rig.wake_ns(), q);
      const bool now_brakes = stop.phase() != drivers::StopPhase::kSettling &&
                              stop.phase() != drivers::StopPhase::kQuickStopping;
      if (before_brakes && now_brakes) {
        ref = q;
        measuring = true;
      }
    }
    if (how == "today" || stop.phase() == drivers::StopPhase::kDone) ++after_done;
    for (std::size_t a = 0; a < 2; ++a) {
      const auto j = static_cast<Eigen::Index>(a + 1);
      if (measuring) r.sag_deg[a] = std::max(r.sag_deg[a], std::abs(q[j] - ref[j]) * kDeg);
      r.travel_deg[a] = std::max(r.travel_deg[a], std::abs(q[j] - q_stop[j]) * kDeg);
    }
  }
  r.report = stop.report();
  r.disabled = !rig.servo().status().enabled;
  for (const can::BusReport& b : rig.reports())
    if (b.interface == "can0") r.drives_load_max = b.load_max;
  r.drives_load_worst = rig.budget("can0").second;
  return r;
}

void print_stop(const char* what, const StopOnTheRig& r) {
  const drivers::ServoStopReport& p = r.report;
  std::printf(
      "%s: axis 2 at %.1f deg/s; sag from the brakes' command: axis 2 %.3f deg, axis 3 %.3f "
      "deg; travel from the stop: %.3f / %.3f deg; standstill after %.1f ms, brakes confirmed "
      "after %.1f ms, disabled after %.1f ms\n",
      what, r.speed_deg_s, r.sag_deg[0], r.sag_deg[1], r.travel_deg[0], r.travel_deg[1],
      rt::ns_to_ms(p.standstill_after_ns), rt::ns_to_ms(p.brakes_closed_after_ns),
      rt::ns_to_ms(p.disabled_after_ns));
}

TEST(VirtualRig, ANormalStopHoldsTheMovingArmUntilItsBrakesHoldThenDisables) {
  const StopOnTheRig today = stop_on_the_rig("today");
  print_stop("today's stop (disable at once)", today);
  const StopOnTheRig held = stop_on_the_rig("normal");
  print_stop("normal stop (held)", held);
  RecordProperty("today_axis2_sag_deg", ::testing::PrintToString(today.sag_deg[0]));
  RecordProperty("today_axis3_sag_deg", ::testing::PrintToString(today.sag_deg[1]));
  RecordProperty("normal_axis2_sag_deg", ::testing::PrintToString(held.sag_deg[0]));
  RecordProperty("normal_axis3_sag_deg", ::testing::PrintToString(held.sag_deg[1]));
  RecordProperty("normal_ms_to_standstill",
                 ::testing::PrintToString(rt::ns_to_ms(held.report.standstill_after_ns)));
  EXPECT_GT(std::abs(held.speed_deg_s), 5.0) << "axis 2 moves when the stop comes";
  EXPECT_GT(today.sag_deg[0], 0.5) << "the control: today's stop drops axis 2";
  EXPECT_TRUE(held.disabled);
  EXPECT_TRUE(held.report.held);
  EXPECT_FALSE(held.report.standstill_timed_out);
  EXPECT_FALSE(held.report.brakes_timed_out);
  EXPECT_GE(held.report.disabled_after_ns - held.report.brakes_closed_after_ns, 50 * rt::kNsPerMs)
      << "torque kept for the brakes' engage time";
  EXPECT_LE(held.sag_deg[0], 0.2) << "axis 2";
  EXPECT_LE(held.sag_deg[1], 0.2) << "axis 3";
  // The six brake commands (SDO writes of 0x60FE:1 and their answers) go out one a cycle,
  // two frames beside a cycle's PDOs, within the bus's limit; all at once, their twelve
  // frames took the busiest cycle past the whole bus (≈ 110 %).
  std::printf(
      "normal stop: the drives' bus at most %.1f %% (budget's worst case %.1f %%, "
      "limit %.0f %%)\n",
      100.0 * held.drives_load_max, 100.0 * held.drives_load_worst,
      100.0 * can::kDefaultMaxBusLoad);
  EXPECT_LE(held.drives_load_max, can::kDefaultMaxBusLoad) << "the stop's brake commands";
  for (std::size_t a = 0; a < 2; ++a)
    EXPECT_NEAR(held.report.sag_rad_max[a + 1] * kDeg, held.sag_deg[a], 0.05)
        << "the report's sag, axis " << a + 2;
}

// The fault stop holds the arm only as well as the drives' own speed loop does: a PI loop
// tuned for each axis (commissioning's job) holds it; the factory P loop beside it lets
// gravity drag axis 2 down through the ramp and the hold at its end, whatever rtms does.
TEST(VirtualRig, AFaultStopQuickStopsTheDrivesAndHoldsUntilTheBrakesHold) {
  Layout tuned;
  tuned.sim_speed_gain_nms = {"200", "200", "100", "20", "20", "20"};
  tuned.sim_speed_integral_ms = six("20");
  const StopOnTheRig fault = stop_on_the_rig("fault", tuned);
  print_stop("fault stop (the drives' quick stop, 10 rad/s^2)", fault);
  RecordProperty("fault_axis2_sag_deg", ::testing::PrintToString(fault.sag_deg[0]));
  RecordProperty("fault_axis3_sag_deg", ::testing::PrintToString(fault.sag_deg[1]));
  RecordProperty("fault_travel_axis2_deg", ::testing::PrintToString(fault.travel_deg[0]));
  EXPECT_GT(std::abs(fault.speed_deg_s), 5.0);
  EXPECT_TRUE(fault.disabled);
  EXPECT_FALSE(fault.report.standstill_timed_out) << "bit 10 in quick stop active";
  EXPECT_FALSE(fault.report.brakes_timed_out);
  EXPECT_GE(fault.report.disabled_after_ns - fault.report.brakes_closed_after_ns,
            50 * rt::kNsPerMs);
  EXPECT_LE(fault.sag_deg[0], 0.2) << "axis 2";
  EXPECT_LE(fault.sag_deg[1], 0.2) << "axis 3";
  EXPECT_LE(fault.travel_deg[0], 0.5) << "axis 2 from the fault on, the ramp's travel included";

  const StopOnTheRig factory = stop_on_the_rig("fault");
  print_stop("fault stop, the drives' factory P speed loop", factory);
  RecordProperty("fault_factory_travel_axis2_deg", ::testing::PrintToString(factory.travel_deg[0]));
  EXPECT_TRUE(factory.report.standstill_timed_out) << "gravity drags it: never at standstill";
  EXPECT_GT(factory.travel_deg[0], 5.0);
  EXPECT_TRUE(factory.disabled) << "the wait is bounded";
}

TEST(VirtualRig, ABrakeEngageTimeOfZeroClosesTheBrakesAndDisablesAtOnceAndTheArmSags) {
  // The config believes in brakes that hold at once; the model's take 50 ms: the stop
  // waits for standstill and the brakes' confirmation, then drops the arm as today's.
  Layout l;
  l.driver_brake_engage_ms = "0";
  const StopOnTheRig r = stop_on_the_rig("normal", l);
  print_stop("normal stop, the config's brake_engage_ms 0", r);
  EXPECT_TRUE(r.disabled);
  EXPECT_LT(r.report.disabled_after_ns - r.report.brakes_closed_after_ns, 10 * rt::kNsPerMs);
  // Axis 2's brake is commanded second of six (one a cycle) and engages partly before the
  // last one is confirmed; the rest of its 50 ms it falls: well past the held stop's 0.12°.
  EXPECT_GT(r.sag_deg[0], 0.3) << "axis 2 drops for the model's engage time";
}

TEST(VirtualRig, ALateCycleMakesTpdosLateNotMissingAndNoCycleLooksBusier) {
  VirtualRig rig(Layout{});
  ASSERT_TRUE(rig.enable());
  // Every 40th cycle wakes 2 ms late (of 2.5): its SYNC goes out late, the next cycle
  // is on time and reads, and sends its own SYNC, before that SYNC's TPDOs have come.
  for (int k = 0; k < 2000; ++k) rig.cycle(nullptr, k % 40 == 20 ? 2'000'000 : 0);
  EXPECT_TRUE(rig.servo().status().enabled);
  // The drives' TPDOs come ≈ 0.6-1.35 ms after their SYNC, which goes out at the end of a
  // cycle: some of them miss the next read. The encoders' SYNC goes out at its start.
  const auto reports = rig.reports();
  const can::BusReport* drives = find(reports, "can0");
  ASSERT_NE(drives, nullptr);
  EXPECT_GE(drives->tpdo_late, 50u) << "one per late cycle and drive, at least";
  for (const can::BusReport& r : reports) {
    const auto [nominal, worst] = rig.budget(r.interface);
    EXPECT_EQ(r.tpdo_missing, 0u) << r.interface << ": late TPDOs came, a cycle later";
    EXPECT_GE(r.load_mean, nominal) << r.interface;
    EXPECT_LE(r.load_max, worst) << r.interface;
    // A heartbeat cycle is ≈ 2.5 points busier than the mean, one with two heartbeats (every
    // node beats at 100 ms, the late cycle comes every 100 ms, and where their phases
    // meet follows the start-ups' lengths) ≈ 5, and on the encoders' bus one alarm read by
    // SDO (two 8-byte frames) up to 12.8 more; one that also counted another cycle's
    // TPDOs would be 23 (six 4-byte TPDOs) or 25 points busier.
    const double sdo_read =
        r.interface == "can1" ? 2 * can::frame_bits_worst_case(false, 8) / (0.0025 * 1e6) : 0.0;
    EXPECT_LE(r.load_max, r.load_mean + 0.08 + sdo_read)
        << r.interface << ": a cycle counted another's TPDOs";
  }
}

TEST(VirtualRig, OneBusAtOneMillisecondMissesTpdosOverflowsTheQueueAndFaults) {
  Layout l;
  l.encoder_if = "can0";
  l.period_s = 0.001;
  VirtualRig rig(l);
  // The start-up still completes (SDO traffic fits); the cyclic traffic does not.
  rig.run_until([&] { return rig.cia402().started(); }, 4000);
  rig.servo().enable();
  for (int k = 0; k < 3000; ++k) rig.cycle();
  const auto reports = rig.reports();
  ASSERT_EQ(reports.size(), 1u);
  const can::BusReport& r = reports[0];
  EXPECT_GT(r.tpdo_missing, 100u);
  EXPECT_GT(r.load_max, 0.95) << "the bus is saturated";
  EXPECT_GT(r.tx_queue_full, 0u) << "the master's transmit queue overflows";
  EXPECT_TRUE(rig.servo().status().fault || !rig.servo().status().enabled);
}

TEST(VirtualRig, FramesAreSpacedByTheirTimeOnTheWire) {
  VirtualRig rig(Layout{});
  ASSERT_TRUE(rig.enable());
  auto bus = rig.bus("can0");
  ASSERT_NE(bus, nullptr);
  // The drives' six TPDOs after one SYNC end one frame time apart at least.
  const std::uint64_t before = bus->bus().frames_on_bus();
  rig.cycle();
  rig.cycle();
  EXPECT_GE(bus->bus().frames_on_bus() - before, 13u);  // 6 RPDO + SYNC + 6 TPDO
  EXPECT_GT(bus->bus().busy_ns(), 0);
}

// --- Where the SYNC goes in the cycle (sync_placement) --------------------------------

bool is_sync(const can::CanFrame& f) { return f.id == canopen::cob::kSync; }
bool is_rpdo(const can::CanFrame& f) { return (f.id & 0x780) == canopen::cob::kRpdo1; }

class SyncPlacement : public ::testing::TestWithParam<const char*> {};

// The master's calls take time on the virtual clock, as on a rig: the encoder read
// 100 µs after the wake-up, the servo's command (after the compute) 400 µs after it. Each
// placement's SYNC is found on the wire where it says — at the cycle's start, before the
// encoder read, or after the six RPDOs — and the arm enables and holds in both.
TEST_P(SyncPlacement, TheSyncIsOnTheWireWhereThePlacementSaysAndTheArmHolds) {
  const std::string placement = GetParam();
  const bool at_start = placement == "cycle_start";
  Layout l;
  l.sync_placement = placement;
  VirtualRig rig(l, true);
  constexpr std::int64_t kReadAt = 100 * rt::kNsPerUs;
  constexpr std::int64_t kCommandAt = 400 * rt::kNsPerUs;
  const auto timed = [&] { rig.cycle(nullptr, 0, kReadAt, kCommandAt); };
  for (int k = 0; k < 2000 && !rig.cia402().started(); ++k) timed();
  ASSERT_TRUE(rig.cia402().started());
  rig.servo().enable();
  for (int k = 0; k < 200 && !rig.servo().status().enabled; ++k) timed();
  ASSERT_TRUE(rig.servo().status().enabled) << placement;
  for (int k = 0; k < 200; ++k) timed();
  (void)rig.recorded("can0");
  (void)rig.recorded("can1");
  ASSERT_TRUE(rt::AllocGuard::hooks_active());
  rt::AllocGuard guard;
  const auto before = rig.reports();
  const int cycles = 800;  // 2 s
  int checked = 0;
  for (int k = 0; k < cycles; ++k) {
    const std::int64_t wake = rig.wake_ns() + rig.period_ns();
    rig.cycle(&guard, 0, kReadAt, kCommandAt);
    ASSERT_EQ(rig.wake_ns(), wake);
    // The cycle's frames: those that ended before the next wake-up (the drives' TPDOs of a
    // SYNC sent at the start end within it, those of one after the RPDOs by 1.4 ms).
    rig.cycle(&guard, 0, kReadAt, kCommandAt);
    ++k;
    for (const char* interface : {"can0", "can1"}) {
      const auto frames = rig.recorded(interface);
      std::int64_t sync_end = -1;
      int rpdos_before_sync = 0;
      int rpdos = 0;
      for (const auto& r : frames) {
        if (r.t_ns < wake || r.t_ns >= wake + rig.period_ns()) continue;
        if (is_sync(r.frame)) {
          ASSERT_LT(sync_end, 0) << interface << ": two SYNCs in one cycle";
          sync_end = r.t_ns;
        } else if (is_rpdo(r.frame)) {
          ++rpdos;
          if (sync_end < 0) ++rpdos_before_sync;
        }
      }
      ASSERT_GE(sync_end, 0) << interface << ": no SYNC in the cycle woken at " << wake;
      const std::int64_t after_wake = sync_end - wake;
      if (at_start) {
        // Sent at the wake-up on an idle bus: its own frame time (47–55 bits) later,
        // before the encoder read and before every RPDO.
        EXPECT_LT(after_wake, kReadAt) << interface;
        EXPECT_EQ(rpdos_before_sync, 0) << interface;
      } else if (std::string(interface) == "can0") {
        // Sent after the six RPDOs, which went out with the command.
        EXPECT_GT(after_wake, kCommandAt) << interface;
        EXPECT_EQ(rpdos_before_sync, 6) << interface;
      } else {
        // The encoders' own SYNC, at the end of the read.
        EXPECT_GT(after_wake, kReadAt) << interface;
        EXPECT_LT(after_wake, kCommandAt) << interface;
      }
      EXPECT_EQ(rpdos, std::string(interface) == "can0" ? 6 : 0) << interface;
      ++checked;
    }
    // The reading is the positions latched at the encoders' SYNC of the previous cycle.
    const std::int64_t previous = rig.wake_ns() - rig.period_ns();
    EXPECT_EQ(static_cast<std::int64_t>(rig.reading().t_ns), previous + (at_start ? 0 : kReadAt));
  }
  EXPECT_EQ(checked, cycles);  // two interfaces every second cycle
  EXPECT_EQ(guard.counts().allocations(), 0u) << placement;
  EXPECT_TRUE(rig.servo().status().enabled) << placement;
  EXPECT_FALSE(rig.servo().status().fault) << placement;
  const double q2_deg = rig.reading().q_rad[1] * 180.0 / std::numbers::pi;
  EXPECT_NEAR(q2_deg, 30.0, 3.0) << placement;
  const auto after = rig.reports();
  for (const char* interface : {"can0", "can1"}) {
    const can::BusReport* b = find(before, interface);
    const can::BusReport* a = find(after, interface);
    ASSERT_TRUE(a != nullptr && b != nullptr);
    EXPECT_EQ(a->tpdo_missing, 0u) << interface;
    EXPECT_EQ(a->tpdo_late - b->tpdo_late, 0u) << interface << ": every TPDO counted in its cycle";
    EXPECT_EQ(a->rpdo_deadline_faults, 0u) << interface;
    // Each TPDO is measured against the SYNC it answers (the last one before it).
    EXPECT_GT(a->tpdo_after_sync_p50_us, 50.0) << interface;
    EXPECT_LT(a->tpdo_after_sync_max_us, 1500.0) << interface;
  }
}

// At the cycle's start, a drive's TPDO that answers this cycle's SYNC may come before the
// servo's poll when the compute is long (here every other cycle: the command 100 µs or
// 700 µs after the wake-up). It is counted the next cycle, with the rest of its SYNC's
// TPDOs: none is late, none counted twice, whatever the compute took.
TEST_P(SyncPlacement, TpdosCountInTheCycleOfTheirSyncWhateverTheComputeTakes) {
  const std::string placement = GetParam();
  Layout l;
  l.sync_placement = placement;
  VirtualRig rig(l);
  ASSERT_TRUE(rig.enable());
  for (int k = 0; k < 100; ++k) rig.cycle();
  const auto before = rig.reports();
  std::uint64_t tpdos_before = 0;
  for (std::size_t i = 0; i < canopen::kAxes; ++i) tpdos_before += rig.cia402().axis(i).tpdos;
  const int cycles = 1000;
  for (int k = 0; k < cycles; ++k)
    rig.cycle(nullptr, 0, 50 * rt::kNsPerUs, (k % 2 == 0 ? 100 : 700) * rt::kNsPerUs);
  EXPECT_TRUE(rig.servo().status().enabled) << placement;
  const auto after = rig.reports();
  const can::BusReport* b = find(before, "can0");
  const can::BusReport* a = find(after, "can0");
  ASSERT_TRUE(a != nullptr && b != nullptr);
  EXPECT_EQ(a->tpdo_late - b->tpdo_late, 0u) << placement;
  EXPECT_EQ(a->tpdo_missing, 0u) << placement;
  std::uint64_t tpdos = 0, late = 0;
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    tpdos += rig.cia402().axis(i).tpdos;
    late += rig.cia402().axis(i).late_tpdos;
    EXPECT_TRUE(rig.cia402().axis(i).fresh) << "axis " << i + 1;
  }
  // Every SYNC's six, give or take the ones on the wire at either end of the run.
  EXPECT_NEAR(static_cast<double>(tpdos - tpdos_before), cycles * 6.0, 6.0);
  EXPECT_EQ(late, 0u) << "TPDOs superseded in their cycle";
}

INSTANTIATE_TEST_SUITE_P(VirtualRig, SyncPlacement, ::testing::Values("after_rpdo", "cycle_start"),
                         [](const auto& p) { return std::string(p.param); });

TEST(VirtualRig, TheDriversOfOneBusMustAgreeOnTheSyncPlacement) {
  Layout l;
  l.encoder_if = "can0";
  DriverContext ctx;
  ctx.period_s = l.period_s;
  rt::VirtualClock clock(kStartNs);
  ctx.use_clock(clock);
  Params enc = encoder_params(l);
  enc.set("sync_placement", "cycle_start");
  auto encoder = open_encoder("cia406", enc, ctx);
  Params servo = servo_params(l);
  servo.set("sync_placement", "after_rpdo");
  try {
    (void)open_servo("cia402", servo, ctx);
    FAIL() << "two placements on one bus were accepted";
  } catch (const ParamError& e) {
    EXPECT_NE(std::string(e.what()).find("sync_placement"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("can0 is already open with sync_placement cycle_start"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace rtms::drivers::testing
