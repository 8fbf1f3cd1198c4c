// What the drives do by themselves when rtms dies, and which PDOs are on, on the virtual
// rig (transport: sim): the real drivers opened through the registry against the
// simulated drives and encoders on the MuJoCo arm. The master "dies" by no longer being
// called: no SYNC, no RPDO, no heartbeat from it, while the rig's devices run on (the
// buses advanced on their own clock). The printed figures are the closing note's.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/can/monitor.hpp"
#include "rtms/drivers/canopen/bus_budget.hpp"
#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/canopen/sdo.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/drivers/params.hpp"
#include "rtms/registry/registry.hpp"
#include "rtms/sim/sim_cia402.hpp"
#include "rtms/sim/sim_cia406.hpp"
#include "rtms/sim/virtual_bus.hpp"

#ifndef RTMS_SOURCE_DIR
#error "RTMS_SOURCE_DIR must name the source tree (for config/hp3j.xml)"
#endif

namespace rtms::drivers::testing {
namespace {

using canopen::DriveState;

constexpr std::int64_t kStartNs = 1'000'000'000;
constexpr std::int64_t kPeriodNs = 2'500'000;  // the rig template's 400 Hz

/// The rig template's drivers (config/rig-sim.yaml's layout), with `extra` params on both.
std::pair<Params, Params> rig_params(
    const std::vector<std::pair<std::string, std::string>>& extra) {
  Params servo("drivers.servo.params");
  servo.set("interface", "can0");
  servo.set("transport", "sim");
  servo.set("rated_torque_nm", {"1.27", "1.27", "0.64", "0.16", "0.16", "0.16"});
  servo.set("gear_ratio", {"100", "100", "80", "60", "60", "30"});
  Params encoder("drivers.encoder.params");
  encoder.set("interface", "can1");
  encoder.set("transport", "sim");
  encoder.set("sim_model", std::string(RTMS_SOURCE_DIR) + "/config/hp3j.xml");
  encoder.set("sim_initial_q_deg", {"0", "30", "20", "0", "-50", "0"});
  for (const auto& [key, value] : extra) {
    servo.set(key, value);
    encoder.set(key, value);
  }
  return {servo, encoder};
}

/// The virtual rig with a master that can die. Its cycle holds the arm where it started.
class Rig {
 public:
  explicit Rig(const std::vector<std::pair<std::string, std::string>>& extra = {})
      : params_(rig_params(extra)), clock_(kStartNs) {
    ctx_.period_s = rt::ns_to_s(kPeriodNs);
    ctx_.record_can = true;
    ctx_.use_clock(clock_);
    encoder_ = open_encoder("cia406", params_.second, ctx_);
    servo_ = open_servo("cia402", params_.first, ctx_);
  }
  std::shared_ptr<can::VirtualBus> bus(const char* interface) {
    return ctx_.find<can::VirtualBus>(std::string("virtual-bus:") + interface);
  }
  canopen::SimCia402Drive& drive(std::size_t i) {
    return dynamic_cast<canopen::SimCia402Drive&>(bus("can0")->device(i));
  }
  canopen::SimCia406Encoder& encoder(std::size_t i) {
    return dynamic_cast<canopen::SimCia406Encoder&>(bus("can1")->device(i));
  }
  canopen::Cia402Servo& cia402() { return dynamic_cast<canopen::Cia402Servo&>(*servo_); }

  void cycle() {
    clock_.advance_to_ns(kStartNs + cycles_ * kPeriodNs);
    encoder_->cycle_start();
    servo_->cycle_start();
    const IoStatus s = encoder_->read(reading_);
    if (s == IoStatus::kOk && !holding_) {
      target_ = reading_.q_rad;
      holding_ = true;
    }
    JointVec u = JointVec::Zero();
    const JointVec kp = (JointVec() << 400, 800, 400, 60, 40, 20).finished();
    if (holding_)
      for (int i = 0; i < 6; ++i) u[i] = kp[i] * (target_[i] - reading_.q_rad[i]);
    servo_->command(u);
    ++cycles_;
    drain();
  }
  bool enable() {
    for (int k = 0; k < 2000 && !cia402().started(); ++k) cycle();
    servo_->enable();
    for (int k = 0; k < 200 && !servo_->status().enabled; ++k) cycle();
    return servo_->status().enabled;
  }
  void run(int cycles) {
    for (int k = 0; k < cycles; ++k) cycle();
  }
  /// The master is dead from now on: the rig alone runs for `ns`.
  void die_for(std::int64_t ns) {
    const std::int64_t end = clock_.now_ns() + ns;
    for (std::int64_t t = clock_.now_ns(); t < end; t += rt::kNsPerMs) {
      clock_.advance_to_ns(t);
      bus("can0")->advance();
      bus("can1")->advance();
      drain();
    }
  }
  /// The end of the master's last frame on the drives' bus.
  [[nodiscard]] std::int64_t last_master_frame_ns() const { return last_master_ns_; }
  std::vector<std::string> log_lines() {
    std::vector<std::string> out;
    LogLine line;
    if (auto log = ctx_.find<DriverLog>(kDriverLogKey))
      while (log->pop(line)) out.emplace_back(line.text());
    return out;
  }
  const can::BusReport report(const char* interface) const {
    if (auto m = ctx_.find<can::BusMonitors>(can::kBusMonitorsKey))
      for (const auto& b : m->list)
        if (b->report().interface == interface) return b->report();
    return {};
  }
  /// The budget's nominal and worst-case load of `interface` for these params.
  std::pair<double, double> budget(const char* interface) {
    DriverContext scratch;
    scratch.period_s = ctx_.period_s;
    std::vector<can::BusUse> uses;
    for (const auto& c : {check_driver(DriverKind::kEncoder, "cia406", params_.second, scratch),
                          check_driver(DriverKind::kServo, "cia402", params_.first, scratch)})
      uses.insert(uses.end(), c.can.begin(), c.can.end());
    for (const auto& l : can::bus_budget(uses, ctx_.period_s))
      if (l.bus.interface == interface) return {l.load_nominal(), l.load_worst()};
    return {-1, -1};
  }

 private:
  void drain() {
    can::RecordedFrame r;
    while (bus("can0")->pop_recorded(r))
      if (canopen::sent_by_master(r.frame, 127)) last_master_ns_ = r.t_ns;
    while (bus("can1")->pop_recorded(r)) {
    }
  }

  std::pair<Params, Params> params_;
  rt::VirtualClock clock_;
  DriverContext ctx_;
  std::unique_ptr<Encoder> encoder_;
  std::unique_ptr<Servo> servo_;
  JointReading reading_{};
  JointVec target_ = JointVec::Zero();
  bool holding_ = false;
  long cycles_ = 0;
  std::int64_t last_master_ns_ = 0;
};

bool any_has(const std::vector<std::string>& lines, const std::string& part) {
  return std::any_of(lines.begin(), lines.end(),
                     [&](const std::string& l) { return l.find(part) != std::string::npos; });
}

/// Each drive's reaction to the dead master: ms after the master's last frame.
std::vector<double> reaction_ms(Rig& rig) {
  std::vector<double> out;
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    out.push_back(rt::ns_to_ms(rig.drive(i).comm_error_ns() - rig.last_master_frame_ns()));
  return out;
}

void print(const char* what, const std::vector<double>& ms) {
  std::printf("%s:", what);
  for (const double m : ms) std::printf(" %.2f", m);
  std::printf(" ms\n");
}

TEST(DeadMaster, WithTheRpdoDeadlineEveryDriveBeginsItsQuickStopWithin30Ms) {
  Rig rig;
  ASSERT_TRUE(rig.enable());
  rig.run(400);  // 1 s holding the arm
  rig.die_for(200 * rt::kNsPerMs);
  const std::vector<double> ms = reaction_ms(rig);
  print("dead master, 0x1400:05 = 10 ms: each drive's quick stop after", ms);
  const double worst = *std::max_element(ms.begin(), ms.end());
  ::testing::Test::RecordProperty("quick_stop_after_ms_max_with_deadline", std::to_string(worst));
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    SCOPED_TRACE("axis " + std::to_string(i + 1));
    const canopen::SimCia402Drive& d = rig.drive(i);
    ASSERT_GE(d.comm_errors(), 1);
    EXPECT_EQ(d.comm_error_reaction(), DriveState::kQuickStopActive) << "0x6007 = 3";
    EXPECT_GT(ms[i], 0.0);
    EXPECT_LE(ms[i], 30.0);
    EXPECT_LE(ms[i], 10.0 + 2.5) << "the RPDO deadline, after the last RPDO of a cycle";
    // The quick stop ran on the drive's own clock to its end, and 0x605A = 6 keeps the
    // drive in quick stop active, powered, holding the arm at standstill.
    EXPECT_EQ(d.drive_state(), DriveState::kQuickStopActive);
    EXPECT_TRUE(d.quick_stop_at_standstill());
  }
}

TEST(DeadMaster, WithoutTheRpdoDeadlineTheHeartbeatWatchStopsEveryDriveWithinItsBound) {
  Rig rig;
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    rig.drive(i).abort_sdo_on(0x1400, 5, canopen::sdo::kAbortNoSubindex);
  ASSERT_TRUE(rig.enable()) << "a drive without 0x1400:05 starts";
  const auto lines = rig.log_lines();
  EXPECT_TRUE(any_has(lines,
                      "cia402 axis 2 (node 2): no RPDO deadline (0x1400:05 not on the drive): a "
                      "dead master is caught only by its heartbeat consumer 0x1016, the heartbeat "
                      "consumer 0x1016 watching the master's heartbeat (node 127, every 10 ms) "
                      "after 30 ms, reacting by 0x6007 = 3 (quick stop): it stops by itself "
                      "within 30 ms"))
      << ::testing::PrintToString(lines);
  rig.run(400);
  rig.die_for(200 * rt::kNsPerMs);
  const std::vector<double> ms = reaction_ms(rig);
  print("dead master, no 0x1400:05, heartbeat 10 ms / consumer 30 ms: quick stop after", ms);
  const double bound_ms = rig.cia402().config().dead_master_bound_ms(false);
  ::testing::Test::RecordProperty("quick_stop_after_ms_max_heartbeat",
                                  std::to_string(*std::max_element(ms.begin(), ms.end())));
  EXPECT_EQ(bound_ms, 30.0);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    SCOPED_TRACE("axis " + std::to_string(i + 1));
    const canopen::SimCia402Drive& d = rig.drive(i);
    EXPECT_EQ(d.comm_errors(), 1) << "the heartbeat watch only";
    EXPECT_EQ(d.comm_error_reaction(), DriveState::kQuickStopActive);
    // The consumer runs out its time after the master's last heartbeat, which is at most
    // one 10 ms period before its last frame: 20…30 ms (+ the rig's 1 ms step).
    EXPECT_GE(ms[i], bound_ms - 10.0);
    EXPECT_LE(ms[i], bound_ms + 1.0);
    EXPECT_LE(ms[i], 50.0) << "the bound a dead master must be caught within";
    EXPECT_EQ(d.drive_state(), DriveState::kQuickStopActive) << "0x605A = 6: holding";
    EXPECT_TRUE(d.quick_stop_at_standstill());
    EXPECT_EQ(d.nmt_state(), canopen::NmtState::kPreOperational) << "0x1029:1 = 0";
  }
}

// The positive control: a drive that ships 0x6007 = 0 and does not let rtms write it
// (no such object) keeps its last torque on the arm when the master dies.
TEST(DeadMaster, ADriveLeftAtAbortConnectionOptionZeroKeepsItsTorque) {
  Rig rig;
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    rig.drive(i).define(canopen::od402::kAbortConnectionOption, 0, 0, 2);
    rig.drive(i).abort_sdo_on(canopen::od402::kAbortConnectionOption, 0,
                              canopen::sdo::kAbortNoObject);
  }
  ASSERT_TRUE(rig.enable());
  EXPECT_TRUE(any_has(rig.log_lines(),
                      "reacting by 0x6007 = the drive's own (0x6007 not on "
                      "the drive)"));
  rig.run(400);
  std::vector<std::int16_t> before;
  // The torque the master last sent (the drive applies it at the SYNC after it).
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    before.push_back(rig.cia402().axis(i).target_permille);
  rig.die_for(200 * rt::kNsPerMs);
  std::printf("0x6007 = 0, 200 ms after the master died: torque (per mille) before -> after:");
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    SCOPED_TRACE("axis " + std::to_string(i + 1));
    const canopen::SimCia402Drive& d = rig.drive(i);
    std::printf(" %d->%d", before[i], d.applied_permille());
    EXPECT_GE(d.comm_errors(), 1) << "it saw the master go";
    EXPECT_EQ(d.drive_state(), DriveState::kOperationEnabled) << "no action";
    EXPECT_EQ(d.applied_permille(), before[i]) << "the last torque stays on";
  }
  std::printf("\n");
  EXPECT_NE(before[1], 0) << "axis 2 holds the arm against gravity";
}

// --- The start-up's rules ------------------------------------------------------------------

TEST(DeadMasterStartup, ADriveWithoutAGuardObjectLogsItAndStarts) {
  CanRig rig;
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.drive(1).abort_sdo_on(canopen::od402::kShutdownOption, 0, canopen::sdo::kAbortNoObject);
  rig.drive(1).abort_sdo_on(0x1029, 1, canopen::sdo::kAbortNoSubindex);
  ASSERT_TRUE(rig.start_up());
  std::vector<std::string> lines;
  LogLine line;
  while (log->pop(line)) lines.emplace_back(line.text());
  EXPECT_TRUE(any_has(lines,
                      "cia402 axis 2 (node 2): 0x605B:00 (shutdown option code) not on "
                      "the drive: its own setting applies"))
      << ::testing::PrintToString(lines);
  EXPECT_TRUE(any_has(lines,
                      "cia402 axis 2 (node 2): 0x1029:01 (error behaviour on a "
                      "communication error) not on the drive: its own setting applies"));
  EXPECT_FALSE(any_has(lines, "axis 1 (node 1): 0x605B")) << "the others have it";
  EXPECT_EQ(rig.drive(1).get(canopen::od402::kAbortConnectionOption, 0), 3U);
  EXPECT_EQ(rig.drive(0).get(canopen::od402::kShutdownOption, 0), 1U);
}

TEST(DeadMasterStartup, TheDrivesWatchMustOutlastTwoMasterHeartbeats) {
  canopen::Cia402Config c = rig_servo_config();
  c.drive_master_timeout_ms = 30;
  EXPECT_NO_THROW(c.validate(15 * rt::kNsPerMs));
  try {
    c.validate(16 * rt::kNsPerMs);
    ADD_FAILURE() << "a watch of less than two heartbeats was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "cia402: drive_master_timeout_ms 30 must be at least twice master_heartbeat_ms (16)");
  }
  EXPECT_THROW(c.validate(0), std::invalid_argument) << "a watch on a heartbeat never sent";
  c.drive_master_timeout_ms = 0;
  EXPECT_NO_THROW(c.validate(0));
  // Through the registry: the bus's master_heartbeat_ms against the drives' watch.
  auto [servo, encoder] = rig_params({{"master_heartbeat_ms", "20"}});
  DriverContext ctx;
  ctx.period_s = 0.0025;
  EXPECT_THROW((void)check_driver(DriverKind::kServo, "cia402", servo, ctx), ParamError);
}

TEST(DeadMasterStartup, AnAbortConnectionOptionThatLeavesTheTorqueOnIsRefused) {
  canopen::Cia402Config c = rig_servo_config();
  for (const std::int16_t bad : {std::int16_t{0}, std::int16_t{4}}) {
    c.abort_connection_option = bad;
    EXPECT_THROW(c.validate(), std::invalid_argument) << bad;
  }
  c.abort_connection_option = -1;  // a vendor's own code
  EXPECT_NO_THROW(c.validate());
  c.comm_error_behaviour = 3;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c.comm_error_behaviour = 0;
  c.shutdown_option = 2;
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

// --- Only the PDOs rtms uses ----------------------------------------------------------------

struct LoadFigures {
  double measured = 0, nominal = 0, worst = 0;
};

/// 4 s holding the arm, then each bus's measured load beside its budget (printed, and
/// recorded as `<label>_<interface>_load_over_budget`).
std::array<LoadFigures, 2> run_and_measure(Rig& rig, const char* label) {
  EXPECT_TRUE(rig.enable());
  rig.run(1600);
  std::array<LoadFigures, 2> out{};
  std::printf("%s:", label);
  for (std::size_t b = 0; b < 2; ++b) {
    const char* interface = b == 0 ? "can0" : "can1";
    const auto [nominal, worst] = rig.budget(interface);
    out[b] = {rig.report(interface).load_mean, nominal, worst};
    std::printf(" %s measured %.4f budget nominal %.4f worst %.4f (x%.3f);", interface,
                out[b].measured, nominal, worst, out[b].measured / nominal);
    ::testing::Test::RecordProperty(std::string(label) + "_" + interface + "_load_over_budget",
                                    std::to_string(out[b].measured / nominal));
  }
  std::printf("\n");
  return out;
}

TEST(PdoHygiene, TheDevicesFactoryPdosAreSwitchedOffAndTheLoadIsTheBudgets) {
  Rig rig;
  const auto loads = run_and_measure(rig, "unused_pdos_off");
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    SCOPED_TRACE("device " + std::to_string(i + 1));
    EXPECT_NE(rig.drive(i).get(0x1401, 1) & canopen::cob::kPdoInvalid, 0U) << "RPDO2 off";
    EXPECT_NE(rig.drive(i).get(0x1801, 1) & canopen::cob::kPdoInvalid, 0U) << "TPDO2 off";
    EXPECT_EQ(rig.drive(i).other_tpdos_sent(), 0U);
    EXPECT_NE(rig.encoder(i).get(0x1801, 1) & canopen::cob::kPdoInvalid, 0U) << "TPDO2 off";
    EXPECT_NE(rig.encoder(i).get(0x1400, 1) & canopen::cob::kPdoInvalid, 0U) << "RPDO1 off";
    EXPECT_EQ(rig.encoder(i).get(canopen::od406::kCyclicTimer, 0), 0U);
    EXPECT_EQ(rig.encoder(i).other_tpdos_sent(), 0U);
    EXPECT_EQ(rig.encoder(i).timer_tpdos_sent(), 0U);
  }
  // The measured load carries the stuff bits the nominal count leaves out (≈ 8 % on
  // CANopen's zero-heavy data): the budget's, within that.
  for (const LoadFigures& l : loads) {
    EXPECT_GE(l.measured, l.nominal);
    EXPECT_LE(l.measured, l.nominal * 1.10);
    EXPECT_LE(l.measured, l.worst);
  }
}

TEST(PdoHygiene, WithTheFactoryPdosLeftOnTheLoadExceedsTheBudget) {
  Rig rig(std::vector<std::pair<std::string, std::string>>{{"unused_pdos_off", "false"}});
  const auto loads = run_and_measure(rig, "unused_pdos_on");
  EXPECT_GT(rig.drive(0).other_tpdos_sent(), 0U) << "TPDO2 on every SYNC";
  EXPECT_GT(rig.encoder(0).other_tpdos_sent(), 0U) << "TPDO2 on every SYNC";
  // The cyclic timer's TPDO1s are no other device's: 0x6200 is 0 either way.
  EXPECT_EQ(rig.encoder(0).get(canopen::od406::kCyclicTimer, 0), 0U);
  EXPECT_EQ(rig.encoder(0).timer_tpdos_sent(), 0U) << "0x6200 set to 0 whatever unused_pdos_off";
  for (const LoadFigures& l : loads) EXPECT_GT(l.measured, l.worst) << "past the budget's worst";
}

}  // namespace
}  // namespace rtms::drivers::testing
