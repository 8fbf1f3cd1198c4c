// The CiA 402 servo driver against six fake drives on the in-process bus: start-up,
// the enable walk, scaling, and every fault rule of issue 6. All time is virtual: a
// timeout is a number of cycles, never a wall-clock wait.

#include "rtms/drivers/canopen/cia402.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/can/candump.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/rt/alloc_guard.hpp"

namespace rtms::drivers::testing {
namespace {

using canopen::AxisFault;
using canopen::AxisPhase;
using canopen::DriveState;
namespace cw = canopen::cw;

// 3.2 N·m at the joint = 0.064 N·m at the motor (gear 50) = 100 ‰ of 0.64 N·m.
constexpr double kTorque100PermilleNm = 3.2;

JointVec all(double v) { return JointVec::Constant(v); }

int edges_of_bit7(const std::vector<std::uint16_t>& history) {
  int edges = 0;
  for (std::size_t i = 1; i < history.size(); ++i)
    if ((history[i] & cw::kFaultReset) != 0 && (history[i - 1] & cw::kFaultReset) == 0) ++edges;
  return edges;
}

bool any_bit7(const std::vector<std::uint16_t>& history) {
  return std::any_of(history.begin(), history.end(),
                     [](std::uint16_t c) { return (c & cw::kFaultReset) != 0; });
}

bool has(const std::string& line, const std::string& part) {
  return line.find(part) != std::string::npos;
}

// --- Start-up and enable -----------------------------------------------------------------

TEST(Cia402Startup, ConfiguresPdoMappingModeHeartbeatsAndDeadlines) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    const canopen::SimCia402Drive& d = rig.drive(i);
    const std::uint32_t n = d.node();
    SCOPED_TRACE("axis " + std::to_string(i + 1));
    EXPECT_EQ(d.resets_received(), 1) << "reset communication first";
    EXPECT_EQ(d.nmt_state(), canopen::NmtState::kOperational);
    EXPECT_EQ(d.get(0x1400, 1), 0x200 + n);
    EXPECT_EQ(d.get(0x1400, 2), 1U) << "RPDO acts on the next SYNC";
    EXPECT_EQ(d.get(0x1400, 5), 10U) << "RPDO deadline monitoring, ms";
    EXPECT_EQ(d.get(0x1600, 0), 2U);
    EXPECT_EQ(d.get(0x1600, 1), 0x60400010U);
    EXPECT_EQ(d.get(0x1600, 2), 0x60710010U);
    EXPECT_EQ(d.get(0x1800, 1), 0x180 + n);
    EXPECT_EQ(d.get(0x1800, 2), 1U) << "TPDO on every SYNC";
    EXPECT_EQ(d.get(0x1A00, 0), 3U);
    EXPECT_EQ(d.get(0x1A00, 1), 0x60410010U);
    EXPECT_EQ(d.get(0x1A00, 2), 0x60640020U);
    EXPECT_EQ(d.get(0x1A00, 3), 0x60770010U);
    EXPECT_EQ(d.get(0x6060, 0), 10U) << "cyclic synchronous torque";
    EXPECT_EQ(d.get(0x6061, 0), 10U);
    EXPECT_EQ(d.get(0x6071, 0), 0U);
    EXPECT_EQ(d.get(0x6072, 0), 1000U);
    EXPECT_EQ(d.get(0x1017, 0), 100U);
    EXPECT_EQ(d.get(0x1016, 1), (127U << 16) | 30U) << "the drive watches the master";
    EXPECT_EQ(d.get(0x6007, 0), 3U) << "a dead master: quick stop";
    EXPECT_EQ(d.get(0x1029, 1), 0U) << "a communication error: pre-operational";
    EXPECT_EQ(d.get(0x605B, 0), 1U) << "shutdown: ramp, then disable";
    EXPECT_EQ(d.get(0x605C, 0), 1U) << "disable operation: ramp, then disable";
    EXPECT_NE(d.get(0x1401, 1) & 0x8000'0000U, 0U) << "RPDO2 off";
    EXPECT_NE(d.get(0x1801, 1) & 0x8000'0000U, 0U) << "TPDO2 off";
    EXPECT_EQ(d.get(0x1006, 0), 1000U);
    EXPECT_EQ(rig.servo().axis(i).phase, AxisPhase::kReady);
  }
  const ServoStatus s = rig.servo().status();
  EXPECT_FALSE(s.enabled || s.enabling || s.fault);
}

TEST(Cia402Startup, EnableWalksShutdownSwitchOnEnableOperation) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  rig.servo().enable();
  rig.cycle();
  EXPECT_TRUE(rig.servo().status().enabling);
  EXPECT_FALSE(rig.servo().status().enabled);
  ASSERT_TRUE(rig.run_until([&] { return rig.servo().status().enabled; }, 20));
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_EQ(rig.drive(i).controlword_history(),
              (std::vector<std::uint16_t>{cw::kDisableVoltage, cw::kShutdown, cw::kSwitchOn,
                                          cw::kEnableOperation}));
    EXPECT_EQ(rig.drive(i).drive_state(), DriveState::kOperationEnabled);
  }
  rig.servo().disable();
  EXPECT_FALSE(rig.servo().status().enabled);
  rig.run(3);
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    EXPECT_EQ(rig.drive(i).drive_state(), DriveState::kSwitchOnDisabled) << "power stage off";
}

TEST(Cia402Startup, ModeConfirmationMayTakeSeveralReads) {
  CanRig rig;
  rig.drive(2).set_mode_delay_reads(5);
  ASSERT_TRUE(rig.enable());
}

TEST(Cia402Startup, ModeTenNeverConfirmedFailsTheStartup) {
  CanRig rig;
  rig.drive(1).set_refuse_mode(true);
  rig.run(300);
  const auto& a = rig.servo().axis(1);
  EXPECT_EQ(a.fault, AxisFault::kStartupFailed);
  EXPECT_EQ(a.startup_error, canopen::StartupError::kVerifyFailed);
  EXPECT_EQ(a.startup_failed_index, 0x6061);
  const ServoStatus s = rig.servo().status();
  EXPECT_TRUE(s.fault);
  EXPECT_EQ(s.fault_axes, 1U << 1);
  EXPECT_EQ(s.fault_code, canopen::emcy::kMasterStartupFailed);
  rig.servo().enable();
  rig.run(20);
  EXPECT_FALSE(rig.servo().status().enabled) << "a faulted servo does not enable";
}

TEST(Cia402Startup, AnSdoAbortNamesTheObjectAndCode) {
  CanRig rig;
  rig.drive(4).abort_sdo_on(0x605E, 0, canopen::sdo::kAbortNoObject);
  rig.run(150);
  const auto& a = rig.servo().axis(4);
  EXPECT_EQ(a.fault, AxisFault::kStartupFailed);
  EXPECT_EQ(a.startup_error, canopen::StartupError::kSdoAborted);
  EXPECT_EQ(a.startup_abort_code, canopen::sdo::kAbortNoObject);
  EXPECT_EQ(a.startup_failed_index, 0x605E);
  EXPECT_EQ(a.startup_failed_sub, 0);
  EXPECT_TRUE(rig.servo().axis(3).phase == AxisPhase::kReady) << "the other drives start";
}

TEST(Cia402Startup, ADriveThatNeverBootsFaultsAfterTheBootTimeout) {
  RigOptions o;
  o.servo_config.boot_timeout_ns = 50 * rt::kNsPerMs;
  o.servo_config.boot_retries = 0;  // the reset sent again: commissioning_test.cpp
  CanRig rig(o);
  rig.drive(5).set_silent(true);
  rig.run(50);
  EXPECT_EQ(rig.servo().axis(5).fault, AxisFault::kNone) << "50 ms is within the timeout";
  rig.run(2);
  EXPECT_EQ(rig.servo().axis(5).fault, AxisFault::kStartupFailed);
  EXPECT_EQ(rig.servo().axis(5).startup_error, canopen::StartupError::kNoBootUp);
  EXPECT_TRUE(rig.servo().axis(5).lost);
}

// --- Scaling ------------------------------------------------------------------------------

TEST(Cia402Scaling, CountsToRadiansAndNewtonMetresToPermille) {
  canopen::AxisScale s;
  s.counts_per_rev = 131072;
  s.gear_ratio = 50;
  s.rated_torque_nm = 0.64;
  s.direction = -1;
  s.offset_counts = 1000;
  EXPECT_NEAR(s.q_rad(1000 + 131072 * 50), -2 * 3.14159265358979323846, 1e-12);
  EXPECT_EQ(s.counts(s.q_rad(123456)), 123456);
  EXPECT_NEAR(s.permille(3.2), -100.0, 1e-12);
  EXPECT_NEAR(s.joint_torque_nm(-100), 3.2, 1e-12);
  EXPECT_EQ(s.permille(std::numeric_limits<double>::quiet_NaN()), 0.0);
}

TEST(Cia402Scaling, CommandedTorqueReachesTheDrivesAndPositionsComeBack) {
  CanRig rig;
  ASSERT_TRUE(rig.enable());
  rig.run(200, all(kTorque100PermilleNm));
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    const int sign = i % 2 == 0 ? 1 : -1;
    EXPECT_EQ(rig.drive(i).applied_permille(), sign * 100) << "axis " << i + 1;
    const auto& a = rig.servo().axis(i);
    EXPECT_EQ(a.target_permille, sign * 100);
    EXPECT_EQ(a.torque_actual_permille, sign * 100);
    EXPECT_NEAR(a.torque_actual_nm, kTorque100PermilleNm, 1e-12);
    // The drive's plant moved; the TPDO answers the previous SYNC, so compare the
    // driver's angle with the angle the counts encode.
    const double per_count = 2 * 3.14159265358979323846 / (131072.0 * 50);
    EXPECT_GT(a.q_rad, 0.01) << "pushed forward in joint coordinates on every axis";
    EXPECT_NEAR(a.q_rad, sign * a.position_counts * per_count, 1e-12);
  }
  JointReading fb;
  EXPECT_EQ(rig.servo().positions(fb), IoStatus::kOk);
  EXPECT_NEAR(fb.q_rad[3], rig.servo().axis(3).q_rad, 0.0);
  EXPECT_EQ(static_cast<std::int64_t>(fb.t_ns), rig.canopen().last_sync_ns() - rt::kNsPerMs)
      << "sampled at the SYNC before last";
}

TEST(Cia402Scaling, TorqueIsClampedAndNonFiniteIsZero) {
  CanRig rig;
  ASSERT_TRUE(rig.enable());
  JointVec t = all(1e6);
  t[1] = std::numeric_limits<double>::infinity();
  t[2] = std::numeric_limits<double>::quiet_NaN();
  rig.run(3, t);
  EXPECT_EQ(rig.servo().axis(0).target_permille, 1000);
  EXPECT_EQ(rig.servo().axis(1).target_permille, 0);
  EXPECT_EQ(rig.servo().axis(2).target_permille, 0);
  EXPECT_EQ(rig.servo().axis(3).target_permille, -1000);
}

TEST(Cia402Scaling, NoTorqueUntilEveryAxisIsEnabled) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  rig.drive(3).set_ignore_controlword(true);
  rig.servo().enable();
  for (int k = 0; k < 30; ++k) {
    rig.cycle(all(kTorque100PermilleNm));
    for (std::size_t i = 0; i < canopen::kAxes; ++i)
      ASSERT_EQ(rig.drive(i).applied_permille(), 0) << "cycle " << k << " axis " << i + 1;
  }
}

// --- TPDO monitoring ---------------------------------------------------------------------

struct Cia402Running : ::testing::Test {
  CanRig rig;
  void SetUp() override {
    ASSERT_TRUE(rig.enable());
    rig.run(20, all(kTorque100PermilleNm));
  }
  const canopen::AxisStatus& axis(std::size_t i) { return rig.servo().axis(i); }
};

TEST_F(Cia402Running, ATpdoMissingOneCycleHoldsTheLastValue) {
  rig.drive(2).drop_tpdos(1);
  rig.cycle(all(kTorque100PermilleNm));  // the SYNC whose answer is dropped goes out here
  const std::int32_t held = axis(2).position_counts;
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(rig.command_status(), IoStatus::kStale);
  EXPECT_FALSE(axis(2).fresh);
  EXPECT_EQ(axis(2).missed_cycles, 1U);
  EXPECT_EQ(axis(2).position_counts, held) << "held";
  EXPECT_TRUE(rig.servo().status().enabled) << "one missing TPDO does not stop the arm";
  EXPECT_NE(rig.drive(2).applied_permille(), 0);
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(rig.command_status(), IoStatus::kOk);
  EXPECT_TRUE(axis(2).fresh);
  EXPECT_NE(axis(2).position_counts, held) << "recovered: a new value";
}

TEST_F(Cia402Running, ATpdoMissingTwoCyclesHoldsThenRecovers) {
  rig.drive(0).drop_tpdos(2);
  rig.run(3, all(kTorque100PermilleNm));
  EXPECT_EQ(axis(0).missed_cycles, 2U);
  EXPECT_EQ(rig.command_status(), IoStatus::kStale);
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(axis(0).missed_cycles, 0U);
  EXPECT_EQ(rig.command_status(), IoStatus::kOk);
  EXPECT_FALSE(rig.servo().status().fault);
}

TEST_F(Cia402Running, ATpdoMissingThreeCyclesFaultsTheAxisAndStaysLatched) {
  rig.drive(5).drop_tpdos(3);
  rig.run(3, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().fault);
  rig.cycle(all(kTorque100PermilleNm));
  const ServoStatus s = rig.servo().status();
  EXPECT_TRUE(s.fault);
  EXPECT_EQ(s.fault_axes, 1U << 5);
  EXPECT_EQ(s.fault_code, canopen::emcy::kRpdoTimeout);
  EXPECT_EQ(axis(5).fault, AxisFault::kTpdoMissing);
  EXPECT_EQ(rig.command_status(), IoStatus::kFault);
  rig.run(20, all(kTorque100PermilleNm));
  EXPECT_TRUE(rig.servo().status().fault) << "TPDOs are back, the fault stays";
  // Every axis stops by its quick stop and, with 0x605A = 6, stays there holding zero
  // speed (at standstill: bit 10) until the master disables it.
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_EQ(rig.drive(i).drive_state(), DriveState::kQuickStopActive) << "axis " << i + 1;
    EXPECT_TRUE(rig.drive(i).quick_stop_at_standstill()) << "axis " << i + 1;
  }
  EXPECT_TRUE(rig.servo().status().quick_stopped);
  rig.servo().disable();
  rig.run(3, all(kTorque100PermilleNm));
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_EQ(rig.drive(i).applied_permille(), 0) << "every axis off, axis " << i + 1;
    EXPECT_EQ(rig.drive(i).drive_state(), DriveState::kSwitchOnDisabled) << "axis " << i + 1;
  }
  rig.servo().reset_fault();
  ASSERT_TRUE(rig.run_until([&] { return !rig.servo().status().fault; }, 10));
  ASSERT_TRUE(rig.enable());
}

TEST_F(Cia402Running, ALateTpdoHoldsOneCycleAndCountsAsLate) {
  const std::uint32_t id = 0x180 + rig.drive(1).node();
  rig.bus().delay_next({id, 0x7FF}, 1, 1500 * rt::kNsPerUs);
  rig.run(2, all(kTorque100PermilleNm));
  EXPECT_EQ(axis(1).missed_cycles, 1U);
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(axis(1).missed_cycles, 0U);
  EXPECT_EQ(axis(1).late_tpdos, 1U) << "two answers in one cycle: the newer wins";
  EXPECT_FALSE(rig.servo().status().fault);
}

// --- Drive faults and reset --------------------------------------------------------------

TEST_F(Cia402Running, AnEmcyDuringMotionLatchesZeroTorqueOnEveryAxis) {
  rig.drive(3).inject_fault(0x2310);  // over-current
  rig.cycle(all(kTorque100PermilleNm));
  const ServoStatus s = rig.servo().status();
  EXPECT_TRUE(s.fault);
  EXPECT_FALSE(s.enabled);
  EXPECT_EQ(s.fault_axes, 1U << 3);
  EXPECT_EQ(s.fault_code, 0x2310U);
  EXPECT_EQ(axis(3).fault, AxisFault::kEmcy);
  EXPECT_EQ(rig.command_status(), IoStatus::kFault);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_EQ(axis(i).target_permille, 0) << "torque 0 at once, axis " << i + 1;
    EXPECT_EQ(rig.drive(i).applied_permille(), 0) << "axis " << i + 1;
  }
  EXPECT_EQ(axis(0).controlword, cw::kQuickStop);
  rig.run(2, all(kTorque100PermilleNm));
  EXPECT_EQ(axis(3).controlword, cw::kDisableVoltage)
      << "once its statusword shows the fault: bit 7 low, waiting for a reset";
  rig.run(3, all(kTorque100PermilleNm));
  EXPECT_EQ(rig.drive(0).drive_state(), DriveState::kQuickStopActive) << "0x605A = 6 holds";
  EXPECT_EQ(rig.drive(3).drive_state(), DriveState::kFault);
  rig.servo().disable();
  rig.run(2, all(kTorque100PermilleNm));
  EXPECT_EQ(axis(0).controlword, cw::kDisableVoltage) << "disable() ends the quick stop";
  EXPECT_EQ(rig.drive(0).drive_state(), DriveState::kSwitchOnDisabled);
}

// --- The drives' own quick stop ------------------------------------------------------

// Spins every motor up, gives drive 2 a quick-stop deceleration of `decel_rad_s2` (0: the
// drive's factory value), faults drive 4 so that the master quick-stops the others, and
// counts drive 2's SYNCs until it is switched on disabled.
struct QuickStop {
  double v0_rad_s = 0.0;
  double v_half_rad_s = 0.0;  ///< its speed half way through the expected ramp
  int syncs = 0;
  double v_end_rad_s = 0.0;
};
QuickStop quick_stop_of_drive_2(double decel_rad_s2, bool ramps_in_torque_mode = true) {
  CanRig rig;
  EXPECT_TRUE(rig.enable());
  rig.run(300, all(kTorque100PermilleNm));
  canopen::SimCia402Drive& d = rig.drive(1);
  d.set_ramps_in_torque_mode(ramps_in_torque_mode);
  // The ramp, then disabled (0x605A = 2), rather than the master's default 6.
  d.set(canopen::od402::kQuickStopOption, 0, 2);
  // 0: the drive's factory value, its maximum (the master wrote its config's at start-up).
  d.set(canopen::SimCia402Drive::kQuickStopDeceleration, 0,
        decel_rad_s2 > 0.0 ? static_cast<std::uint32_t>(decel_rad_s2 * d.plant().counts_per_rev /
                                                        (2.0 * std::numbers::pi))
                           : 0x7FFF'FFFFU);
  QuickStop q;
  // In magnitudes: the rig's drive 2 turns its motor against the joint (direction −1).
  q.v0_rad_s = std::abs(d.measured_speed_rad_s());
  const int half = decel_rad_s2 > 0.0 ? static_cast<int>(q.v0_rad_s / decel_rad_s2 * 500.0) : 0;
  rig.drive(3).inject_fault(0x2310);
  // 0x605A = 6: the ramp ends in quick stop active with bit 10 (target reached).
  while (q.syncs < 2000 && d.drive_state() != DriveState::kSwitchOnDisabled &&
         !(d.drive_state() == DriveState::kQuickStopActive &&
           (d.get(canopen::od402::kStatusword, 0) & canopen::sw::kTargetReached) != 0)) {
    rig.cycle(JointVec::Zero());
    ++q.syncs;
    if (q.syncs == half) q.v_half_rad_s = std::abs(d.measured_speed_rad_s());
  }
  q.v_end_rad_s = std::abs(d.measured_speed_rad_s());
  return q;
}

TEST(Cia402QuickStop, TheDriveRampsTheSpeedDownBy0x6085ThenDisables) {
  constexpr double kDecelRadS2 = 200.0;
  const QuickStop q = quick_stop_of_drive_2(kDecelRadS2);
  ASSERT_GT(q.v0_rad_s, 20.0) << "the motor runs before the stop";
  const double expected_syncs = q.v0_rad_s / kDecelRadS2 * 1000.0;  // one SYNC per ms
  std::printf("quick stop from %.1f rad/s at %.0f rad/s²: %d ms (v/decel %.1f ms)\n", q.v0_rad_s,
              kDecelRadS2, q.syncs, expected_syncs);
  EXPECT_NEAR(q.syncs, expected_syncs, 0.05 * expected_syncs + 3.0);
  EXPECT_NEAR(q.v_half_rad_s, q.v0_rad_s / 2, 0.1 * q.v0_rad_s) << "a ramp, not a step";
  EXPECT_LT(q.v_end_rad_s, 0.05 * q.v0_rad_s) << "at standstill when it disables";
}

TEST(Cia402QuickStop, AtTheFactoryDecelerationTheRampEndsAtOnce) {
  const QuickStop q = quick_stop_of_drive_2(0.0);
  EXPECT_LE(q.syncs, 3);
}

TEST(Cia402QuickStop, ATorqueModeDriveWithoutRampsTakesTheTorqueOffAndCoasts) {
  const QuickStop q = quick_stop_of_drive_2(200.0, /*ramps_in_torque_mode=*/false);
  EXPECT_LE(q.syncs, 3) << "no ramp: switched on disabled at once";
  EXPECT_GT(q.v_end_rad_s, 0.9 * q.v0_rad_s) << "coasting, not braked";
}

TEST_F(Cia402Running, AFaultStatuswordWithoutEmcyLatchesToo) {
  rig.drive(2).inject_fault(0x5441, /*emcy=*/false);
  rig.run(2, all(kTorque100PermilleNm));
  EXPECT_EQ(axis(2).fault, AxisFault::kDriveFault);
  EXPECT_EQ(rig.servo().status().fault_code, canopen::emcy::kGeneric);
}

TEST_F(Cia402Running, AFaultIsNeverResetAutomatically) {
  rig.drive(4).set_auto_clear_fault(5);
  rig.drive(4).inject_fault(0x3210);
  rig.run(200, all(kTorque100PermilleNm));
  EXPECT_EQ(rig.drive(4).drive_state(), DriveState::kSwitchOnDisabled) << "the drive cleared";
  EXPECT_TRUE(rig.servo().status().fault) << "the driver did not";
  rig.servo().enable();
  rig.run(20, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().enabled) << "enable() does not clear a fault";
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    EXPECT_FALSE(any_bit7(rig.drive(i).controlword_history())) << "no reset sent unasked";
}

TEST_F(Cia402Running, AResetSendsARisingEdgeOfBit7AndClears) {
  rig.drive(1).inject_fault(0x4310);
  rig.run(5, all(kTorque100PermilleNm));
  rig.servo().reset_fault();
  rig.cycle();
  EXPECT_EQ(axis(1).phase, AxisPhase::kResetting);
  EXPECT_EQ(axis(1).controlword, cw::kDisableVoltage) << "step 1: bit 7 low";
  rig.cycle();
  EXPECT_EQ(axis(1).controlword, cw::kFaultReset) << "step 2: the rising edge";
  ASSERT_TRUE(rig.run_until([&] { return !rig.servo().status().fault; }, 5));
  EXPECT_EQ(rig.drive(1).drive_state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(edges_of_bit7(rig.drive(1).controlword_history()), 1);
  EXPECT_EQ(rig.servo().status().fault_code, 0U);
  rig.cycle();
  EXPECT_EQ(axis(1).controlword, cw::kDisableVoltage) << "bit 7 low again";
  rig.servo().enable();
  ASSERT_TRUE(rig.run_until([&] { return rig.servo().status().enabled; }, 10));
  rig.run(3, all(kTorque100PermilleNm));
  EXPECT_EQ(rig.drive(1).applied_permille(), -100);
}

TEST_F(Cia402Running, ADriveThatStaysInFaultKeepsTheAxisLatched) {
  rig.drive(0).set_stay_in_fault(true);
  rig.drive(0).inject_fault(0x7121);
  rig.run(3);
  rig.servo().reset_fault();
  rig.run(99);
  EXPECT_EQ(axis(0).phase, AxisPhase::kResetting) << "within the 100 ms step timeout";
  rig.run(5);
  EXPECT_TRUE(axis(0).reset_failed);
  EXPECT_EQ(axis(0).fault, AxisFault::kEmcy);
  EXPECT_EQ(rig.servo().status().fault_code, 0x7121U);
  EXPECT_EQ(axis(0).controlword, cw::kDisableVoltage) << "bit 7 back low, ready for a retry";
  rig.drive(0).set_stay_in_fault(false);
  rig.servo().reset_fault();
  ASSERT_TRUE(rig.run_until([&] { return !rig.servo().status().fault; }, 10));
  EXPECT_EQ(edges_of_bit7(rig.drive(0).controlword_history()), 2) << "a second edge";
}

TEST(Cia402Faults, ADriveIgnoringTheControlwordTimesOutTheEnable) {
  RigOptions o;
  o.servo_config.enable_step_timeout_ns = 100 * rt::kNsPerMs;
  CanRig rig(o);
  ASSERT_TRUE(rig.start_up());
  rig.drive(3).set_ignore_controlword(true);
  rig.servo().enable();
  rig.run(100);
  EXPECT_FALSE(rig.servo().status().fault) << "100 ms per step";
  rig.run(5);
  EXPECT_EQ(rig.servo().axis(3).fault, AxisFault::kEnableTimeout);
  EXPECT_EQ(rig.servo().status().fault_code, canopen::emcy::kMasterEnableTimeout);
}

TEST_F(Cia402Running, ADriveLeavingOperationByItselfFaults) {
  rig.drive(2).drop_out_of_operation();
  rig.run(2, all(kTorque100PermilleNm));
  EXPECT_EQ(axis(2).fault, AxisFault::kLeftOperation);
}

// --- EMCY: warnings and errors -------------------------------------------------------------

TEST_F(Cia402Running, WarningEmcysDuringMotionKeepTheArmRunningCountedAndLoggedOncePerCode) {
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  // Register 0x08 (temperature, no generic bit), then 0 (none): a warning both ways. The
  // drive repeats each every cycle, as some do; each code for longer than the log gap.
  const std::vector<std::pair<std::uint16_t, std::uint8_t>> warnings{
      {0x4210, 0x08}, {0x3220, 0x00}, {0x4210, 0x08}};
  std::uint64_t sent = 0;
  for (const auto& [code, reg] : warnings)
    for (int k = 0; k < 150; ++k) {
      rig.drive(2).send_warning_emcy(code, reg);
      ++sent;
      rig.cycle(all(kTorque100PermilleNm));
      ASSERT_FALSE(rig.servo().status().fault) << "code " << code << " cycle " << k;
      ASSERT_TRUE(rig.servo().status().enabled);
      ASSERT_EQ(rig.command_status(), IoStatus::kOk);
    }
  EXPECT_EQ(axis(2).fault, AxisFault::kNone);
  EXPECT_EQ(axis(2).phase, AxisPhase::kEnabled);
  EXPECT_EQ(rig.drive(2).applied_permille(), 100) << "the torque still reaches the drive";
  EXPECT_EQ(axis(2).emcy_warnings, sent);
  EXPECT_EQ(axis(2).emcys, sent);
  EXPECT_EQ(axis(2).last_warning_code, 0x4210);
  EXPECT_EQ(axis(2).last_warning_register, 0x08);
  EXPECT_EQ(axis(3).emcy_warnings, 0U);
  const auto lines = drain(*log);
  ASSERT_EQ(lines.size(), 3U) << "one line per change of code, not per EMCY";
  EXPECT_EQ(lines[0],
            "cia402 axis 3 (node 3): EMCY warning 0x4210 (temperature: excess temperature "
            "device), error register 0x08 (temperature): counted, not latched");
  EXPECT_TRUE(has(lines[1],
                  "EMCY warning 0x3220 (voltage: DC link under-voltage), error "
                  "register 0x00: counted"))
      << lines[1];
  EXPECT_TRUE(has(lines[2], "0x4210")) << lines[2];
  EXPECT_EQ(log->dropped(), 0U);
}

TEST_F(Cia402Running, WarningsAlternatingEveryCycleAreLoggedAtMostOncePerGap) {
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  for (int k = 0; k < 1000; ++k) {
    rig.drive(4).send_warning_emcy(k % 2 == 0 ? 0x4210 : 0x3220);
    rig.cycle(all(kTorque100PermilleNm));
  }
  EXPECT_TRUE(rig.servo().status().enabled);
  EXPECT_EQ(axis(4).emcy_warnings, 1000U);
  const auto lines = drain(*log);
  // 1000 changes of code in 1 s: one line per 100 ms.
  EXPECT_GE(lines.size(), 9U);
  EXPECT_LE(lines.size(), 10U);
}

TEST(Cia402Emcy, AConfiguredWarningCodeWithTheGenericBitIsAWarningAndOthersLatch) {
  RigOptions o;
  o.servo_config.emcy_warnings = {0x43F0, 0x8100};
  CanRig rig(o);
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  ASSERT_TRUE(rig.enable());
  (void)drain(*log);  // the start-up's lines
  const auto& a = rig.servo().axis(1);
  // FAULHABER's temperature warning: error register 0x03 (generic, current).
  rig.drive(1).send_warning_emcy(0x43F0, 0x03);
  rig.run(5, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().fault) << "listed: a warning though bit 0 is set";
  EXPECT_EQ(a.emcy_warnings, 1U);
  EXPECT_EQ(a.last_warning_code, 0x43F0);
  // The error reset is neither a warning nor an error.
  rig.drive(1).send_warning_emcy(0x0000, 0x00);
  rig.run(5, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().fault);
  EXPECT_EQ(a.emcy_warnings, 1U) << "0x0000 is not counted as a warning";
  EXPECT_EQ(a.emcys, 2U);
  EXPECT_EQ(a.last_emcy_code, 0x0000);
  EXPECT_TRUE(rig.servo().status().enabled);
  EXPECT_EQ(rig.drive(1).applied_permille(), -100);
  // An unlisted code with the generic bit latches, as before: the EMCY alone (the drive
  // does not change its state) stops the arm in this cycle.
  rig.drive(1).send_error_emcy(0x2310, 0x03);
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(a.fault, AxisFault::kEmcy);
  EXPECT_EQ(rig.servo().status().fault_code, 0x2310U);
  EXPECT_EQ(a.emcy_warnings, 1U);
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    EXPECT_EQ(rig.servo().axis(i).target_permille, 0);
  const auto lines = drain(*log);
  ASSERT_EQ(lines.size(), 3U);
  EXPECT_TRUE(has(lines[0],
                  "axis 2 (node 2): EMCY warning 0x43F0 (temperature), error register "
                  "0x03 (generic, current): counted, not latched"))
      << lines[0];
  EXPECT_TRUE(has(lines[1], "EMCY reset 0x0000")) << lines[1];
  EXPECT_TRUE(has(lines[2],
                  "EMCY error 0x2310 (current), error register 0x03 (generic, "
                  "current): the axis faults"))
      << lines[2];
}

TEST(Cia402Emcy, WithoutTheListTheSameCodeAndRegisterLatch) {
  CanRig rig;
  ASSERT_TRUE(rig.enable());
  rig.drive(1).send_warning_emcy(0x43F0, 0x03);
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(rig.servo().axis(1).fault, AxisFault::kEmcy);
  EXPECT_EQ(rig.servo().axis(1).emcy_warnings, 0U);
}

// --- Statusword bit 12: the drive follows the command value -------------------------------

TEST(Cia402Following, TheSimulatedDriveSetsBit12WhileItFollows) {
  CanRig rig;
  ASSERT_TRUE(rig.enable());
  rig.run(3, all(kTorque100PermilleNm));
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_NE(rig.servo().axis(i).statusword & canopen::sw::kFollowsCommand, 0) << i;
    EXPECT_EQ(rig.servo().axis(i).not_following_cycles, 0U);
  }
}

TEST(Cia402Following, ADriveIgnoringTheCommandValueFaultsAfterFollowFaultCycles) {
  CanRig rig;
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  ASSERT_TRUE(rig.start_up());
  (void)drain(*log);
  rig.drive(4).set_ignore_command_value(true);
  ASSERT_TRUE(rig.enable());
  const std::uint32_t n = rig.servo().config().follow_fault_cycles;
  ASSERT_EQ(n, 5U);
  const auto& a = rig.servo().axis(4);
  for (std::uint32_t k = 1; k < n; ++k) {
    rig.cycle(all(kTorque100PermilleNm));
    ASSERT_FALSE(rig.servo().status().fault) << "not before " << n << " cycles: " << k;
    EXPECT_EQ(a.not_following_cycles, k);
    EXPECT_EQ(a.drive_state, DriveState::kOperationEnabled) << "it says it is enabled";
  }
  EXPECT_EQ(rig.drive(4).applied_permille(), 0) << "and takes no torque";
  EXPECT_EQ(rig.drive(3).applied_permille(), -100);
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(a.fault, AxisFault::kNotFollowing);
  EXPECT_EQ(rig.servo().status().fault_code, canopen::emcy::kMasterNotFollowing);
  EXPECT_EQ(rig.command_status(), IoStatus::kFault);
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    EXPECT_EQ(rig.servo().axis(i).target_permille, 0) << "every axis stops";
  const auto lines = drain(*log);
  ASSERT_EQ(lines.size(), 1U);
  EXPECT_EQ(lines[0],
            "cia402 axis 5 (node 5): operation enabled but statusword 0x0237 has bit 12 clear "
            "(the target torque is ignored) for 5 cycles: the axis faults (0xFF13)");
  // The fault resets like any other; a drive that follows again enables.
  rig.drive(4).set_ignore_command_value(false);
  rig.servo().reset_fault();
  ASSERT_TRUE(rig.run_until([&] { return !rig.servo().status().fault; }, 10));
  ASSERT_TRUE(rig.enable());
  rig.run(20, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().fault);
  EXPECT_EQ(rig.drive(4).applied_permille(), 100);
}

TEST(Cia402Following, TheCycleCountIsConfigurableAndZeroSwitchesTheCheckOff) {
  for (const std::uint32_t n : {8U, 0U}) {
    SCOPED_TRACE(n);
    RigOptions o;
    o.servo_config.follow_fault_cycles = n;
    CanRig rig(o);
    ASSERT_TRUE(rig.start_up());
    rig.drive(0).set_ignore_command_value(true);
    ASSERT_TRUE(rig.enable());
    rig.run(7, all(kTorque100PermilleNm));
    EXPECT_FALSE(rig.servo().status().fault);
    rig.cycle(all(kTorque100PermilleNm));
    EXPECT_EQ(rig.servo().status().fault, n == 8);
    rig.run(100, all(kTorque100PermilleNm));
    EXPECT_EQ(rig.servo().status().fault, n == 8);
  }
}

TEST(Cia402Following, OnlyCyclesInARowCount) {
  CanRig rig;
  ASSERT_TRUE(rig.enable());
  // Four cycles ignoring the torque, one following, twenty times: never five in a row.
  for (int k = 0; k < 100; ++k) {
    rig.drive(3).set_ignore_command_value(k % 5 != 4);
    rig.cycle(all(kTorque100PermilleNm));
    ASSERT_FALSE(rig.servo().status().fault) << "cycle " << k;
  }
  EXPECT_TRUE(rig.servo().status().enabled);
}

TEST(Cia402Following, ADriveThatStartsFollowingTwoCyclesAfterEnableDoesNotFault) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  for (std::size_t i = 0; i < canopen::kAxes; ++i) rig.drive(i).set_follow_delay_syncs(2);
  rig.servo().enable();
  std::uint32_t most = 0;
  for (int k = 0; k < 100; ++k) {
    rig.cycle(all(kTorque100PermilleNm));
    for (std::size_t i = 0; i < canopen::kAxes; ++i)
      most = std::max(most, rig.servo().axis(i).not_following_cycles);
  }
  EXPECT_GE(most, 1U) << "the driver saw the drives not yet following";
  EXPECT_LT(most, 5U);
  EXPECT_FALSE(rig.servo().status().fault);
  EXPECT_TRUE(rig.servo().status().enabled);
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    EXPECT_EQ(rig.drive(i).applied_permille(), i % 2 == 0 ? 100 : -100);
}

// --- Bus errors ---------------------------------------------------------------------------

TEST_F(Cia402Running, ErrorPassiveAndWarningKeepTheArmRunning) {
  rig.bus().set_error_warning();
  rig.run(3, all(kTorque100PermilleNm));
  rig.bus().set_error_passive();
  rig.run(10, all(kTorque100PermilleNm));
  EXPECT_EQ(rig.canopen().health().state, can::BusState::kErrorPassive);
  EXPECT_EQ(rig.canopen().health().passive_events, 1U);
  EXPECT_TRUE(rig.servo().status().enabled);
  EXPECT_EQ(rig.command_status(), IoStatus::kOk);
  EXPECT_EQ(rig.drive(4).applied_permille(), 100);
}

TEST_F(Cia402Running, BusOffStopsEveryAxisWithoutBlockingAndAResetRestartsTheDrives) {
  rig.bus().set_bus_off();
  const std::uint64_t before = rig.master_endpoint().send_attempts();
  for (int k = 0; k < 30; ++k) {
    rig.cycle(all(kTorque100PermilleNm));
    EXPECT_EQ(rig.command_status(), IoStatus::kDown);
  }
  // Six RPDOs, one SYNC, a master heartbeat every 10 ms, and the encoders' alarm reads
  // (one every 50/6 ms, the next slot when refused): nothing is retried.
  EXPECT_LE(rig.master_endpoint().send_attempts() - before, 30U * 7U + 3U + 4U);
  const ServoStatus s = rig.servo().status();
  EXPECT_EQ(s.fault_axes, 0x3FU);
  EXPECT_EQ(s.fault_code, canopen::emcy::kBusOffRecovered);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_EQ(axis(i).fault, AxisFault::kBusOff);
    EXPECT_TRUE(axis(i).lost);
    // Cut off from the master, each drive's RPDO deadline stopped it by 0x6007 (quick
    // stop, by 0x605A = 6 staying in quick stop active) and took the commanded torque away.
    EXPECT_EQ(rig.drive(i).drive_state(), DriveState::kQuickStopActive) << "axis " << i + 1;
    EXPECT_LT(std::abs(rig.drive(i).applied_permille()), 50) << "the ramp's, not the 100 ‰";
  }
  rig.servo().reset_fault();
  rig.cycle();
  EXPECT_TRUE(axis(0).reset_failed) << "nothing restarts while the bus is off";
  rig.bus().restart();
  rig.run(5);
  EXPECT_TRUE(rig.servo().status().fault) << "a restarted bus does not clear the fault";
  rig.servo().reset_fault();
  ASSERT_TRUE(rig.run_until([&] { return !rig.servo().status().fault; }, 300));
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    EXPECT_EQ(rig.drive(i).resets_received(), 2) << "the start-up ran again";
  // One reset covers both: the start-up, then the bit-7 edge for the drives' own fault
  // (their RPDO deadline hit while the bus was off).
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_EQ(rig.drive(i).drive_state(), DriveState::kSwitchOnDisabled);
    EXPECT_EQ(edges_of_bit7(rig.drive(i).controlword_history()), 1);
  }
  ASSERT_TRUE(rig.enable());
}

TEST_F(Cia402Running, AFullTransmitQueueNeverBlocksAndEveryAxisReachesASafeState) {
  rig.master_endpoint().set_tx_result(can::SendResult::kNoBuffers);
  const std::uint64_t before = rig.master_endpoint().send_attempts();
  for (int k = 0; k < 20; ++k) rig.cycle(all(kTorque100PermilleNm));
  EXPECT_LE(rig.master_endpoint().send_attempts() - before, 20U * 7U + 2U + 3U) << "no retries";
  EXPECT_GE(rig.canopen().health().tx_failures, 20U * 7U);
  const ServoStatus s = rig.servo().status();
  EXPECT_EQ(s.fault_axes, 0x3FU) << "no SYNC, no TPDO: three cycles and every axis faults";
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    EXPECT_EQ(rig.drive(i).drive_state(), DriveState::kQuickStopActive)
        << "the RPDO deadline hit: quick stop (0x6007 = 3), held by 0x605A = 6";
    EXPECT_LT(std::abs(rig.drive(i).applied_permille()), 50) << "the ramp's, not the 100 ‰";
  }
  rig.master_endpoint().set_tx_result(can::SendResult::kOk);
  rig.run(3, all(kTorque100PermilleNm));
  for (std::size_t i = 0; i < canopen::kAxes; ++i) EXPECT_EQ(axis(i).target_permille, 0);
  rig.servo().reset_fault();
  ASSERT_TRUE(rig.run_until([&] { return !rig.servo().status().fault; }, 10));
  ASSERT_TRUE(rig.enable());
}

TEST_F(Cia402Running, ASocketBufferFullForTwoCyclesOnlyHolds) {
  rig.master_endpoint().set_tx_result(can::SendResult::kWouldBlock);
  rig.run(2, all(kTorque100PermilleNm));
  rig.master_endpoint().set_tx_result(can::SendResult::kOk);
  rig.run(3, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().fault);
  EXPECT_TRUE(rig.servo().status().enabled);
  // Six RPDOs and a SYNC each cycle, and the master's heartbeat (every 10 ms) when one
  // falls due in the two cycles.
  EXPECT_GE(rig.master_endpoint().counters().tx_would_block, 14U);
  EXPECT_LE(rig.master_endpoint().counters().tx_would_block, 15U);
}

// --- Lost axes ----------------------------------------------------------------------------

TEST_F(Cia402Running, HeartbeatLossMarksTheAxisLostAndItsResetRerunsTheStartup) {
  rig.drive(3).set_heartbeat_muted(true);
  rig.run(300, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().fault) << "within the 350 ms timeout";
  rig.run(100, all(kTorque100PermilleNm));
  EXPECT_EQ(axis(3).fault, AxisFault::kHeartbeatLost);
  EXPECT_TRUE(axis(3).lost);
  EXPECT_EQ(rig.servo().status().fault_code, canopen::emcy::kHeartbeat);
  rig.servo().reset_fault();
  rig.run(10300);  // the start-up's SDO steps (≈ 150 ms), then the 10 s wait
  EXPECT_TRUE(axis(3).reset_failed) << "still mute: no operational heartbeat within 10 s";
  EXPECT_EQ(axis(3).startup_error, canopen::StartupError::kNotOperational);
  EXPECT_EQ(rig.drive(3).resets_received(), 2);
  rig.drive(3).set_heartbeat_muted(false);
  rig.servo().reset_fault();
  ASSERT_TRUE(rig.run_until([&] { return !rig.servo().status().fault; }, 300));
  ASSERT_TRUE(rig.enable());
}

TEST_F(Cia402Running, ASilentDriveFaultsOnItsTpdoAndIsLostOnItsHeartbeat) {
  rig.drive(0).set_silent(true);
  rig.run(4, all(kTorque100PermilleNm));
  EXPECT_EQ(axis(0).fault, AxisFault::kTpdoMissing);
  EXPECT_FALSE(axis(0).lost);
  rig.run(400);
  EXPECT_TRUE(axis(0).lost) << "then the heartbeat timeout";
}

TEST_F(Cia402Running, AnUnexpectedBootUpMarksTheAxisLostAndItsResetReconfigures) {
  rig.drive(2).reboot();
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(axis(2).fault, AxisFault::kUnexpectedBootUp);
  EXPECT_TRUE(axis(2).lost);
  EXPECT_EQ(rig.drive(2).get(0x1A00, 0), 1U) << "the reboot forgot the mapping";
  rig.servo().reset_fault();
  ASSERT_TRUE(rig.run_until([&] { return !rig.servo().status().fault; }, 300));
  EXPECT_EQ(rig.drive(2).get(0x1A00, 0), 3U) << "configured again";
  EXPECT_EQ(rig.drive(2).get(0x6060, 0), 10U);
  ASSERT_TRUE(rig.enable());
  rig.run(3, all(kTorque100PermilleNm));
  EXPECT_EQ(rig.drive(2).applied_permille(), 100);
}

TEST_F(Cia402Running, ADriveLeavingOperationalMarksTheAxisLost) {
  rig.drive(4).force_nmt_state(canopen::NmtState::kPreOperational);
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_EQ(axis(4).fault, AxisFault::kNmtStateChanged);
  EXPECT_TRUE(axis(4).lost);
}

// --- Overruns and jitter ------------------------------------------------------------------

TEST_F(Cia402Running, AnOverrunShorterThanTheDeadlinesIsHarmless) {
  rig.stall(5 * rt::kNsPerMs);
  rig.run(5, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().fault);
  EXPECT_TRUE(rig.servo().status().enabled);
  EXPECT_EQ(rig.command_status(), IoStatus::kOk);
}

TEST_F(Cia402Running, AnOverrunLongerThanTheRpdoDeadlineFaultsTheDrives) {
  rig.stall(20 * rt::kNsPerMs);
  rig.cycle(all(kTorque100PermilleNm));
  EXPECT_TRUE(rig.servo().status().fault);
  EXPECT_EQ(rig.servo().status().fault_code, canopen::emcy::kRpdoTimeout);
  EXPECT_EQ(axis(0).fault, AxisFault::kEmcy) << "the drive's own EMCY";
}

TEST(Cia402Faults, AnOverrunLongerThanTheHeartbeatTimeoutIsNotAHeartbeatLoss) {
  RigOptions o;
  o.servo_config.rpdo_deadline_ms = 0;
  o.servo_config.drive_master_timeout_ms = 0;
  CanRig rig(o);
  ASSERT_TRUE(rig.enable());
  rig.stall(500 * rt::kNsPerMs);
  rig.run(3, all(kTorque100PermilleNm));
  EXPECT_FALSE(rig.servo().status().fault)
      << "the heartbeats queued during the stall carry their arrival times";
}

TEST(Cia402Faults, TheDrivesStopWhenTheMastersHeartbeatStops) {
  RigOptions o;
  o.servo_config.rpdo_deadline_ms = 0;  // only the heartbeat consumer is left
  CanRig rig(o);
  ASSERT_TRUE(rig.enable());
  // A drive's consumer starts with the first master heartbeat after its reset (CiA
  // 301), which comes within one 10 ms period.
  rig.run(150, all(kTorque100PermilleNm));
  // The master dies: nothing more from it, its last heartbeat at most 10 ms ago.
  const std::int64_t died_ns = rig.next_cycle_ns();
  rig.stall(400 * rt::kNsPerMs);
  const std::int64_t bound_ns = o.servo_config.dead_master_bound_ms(false) * rt::kNsPerMs;
  EXPECT_EQ(bound_ns, 30 * rt::kNsPerMs) << "drive_master_timeout_ms";
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    SCOPED_TRACE("axis " + std::to_string(i + 1));
    const SimCia402Drive& d = rig.drive(i);
    ASSERT_EQ(d.comm_errors(), 1);
    // Its consumer ran out within its time (+ the 1 ms the rig steps the devices).
    EXPECT_LE(d.comm_error_ns() - died_ns, bound_ns + rt::kNsPerMs);
    // As configured, not as the drive ships (0x6007 = 1, fault): a quick stop by 0x6007
    // = 3, which 0x605A = 6 ends in quick stop active at standstill (the one-mass plant
    // needs no torque there), and 0x1029:1 = 0 took the node to pre-operational.
    EXPECT_EQ(d.drive_state(), DriveState::kQuickStopActive);
    EXPECT_TRUE(d.quick_stop_at_standstill());
    EXPECT_EQ(d.nmt_state(), canopen::NmtState::kPreOperational);
  }
  rig.cycle();
  EXPECT_EQ(rig.servo().status().fault_code, canopen::emcy::kHeartbeat);
}

TEST(Cia402Faults, SyncJitterNeitherFaultsNorStales) {
  CanRig rig;
  ASSERT_TRUE(rig.enable());
  std::mt19937 rng(402);
  std::uniform_int_distribution<std::int64_t> period(600, 1400);
  std::uniform_int_distribution<std::int64_t> delay(50, 550);
  int stale = 0;
  for (int k = 0; k < 3000; ++k) {
    rig.set_period_ns(period(rng) * rt::kNsPerUs);
    rig.set_response_delay_ns(delay(rng) * rt::kNsPerUs);
    rig.cycle(all(kTorque100PermilleNm));
    if (rig.command_status() != IoStatus::kOk) ++stale;
  }
  EXPECT_EQ(stale, 0);
  EXPECT_TRUE(rig.servo().status().enabled);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) EXPECT_EQ(rig.servo().axis(i).late_tpdos, 0U);
}

// --- Where the SYNC goes (sync_placement) -------------------------------------------------

/// The master's sends of one cycle, in order: 'S' a SYNC, 'R' an RPDO.
std::vector<std::string> sends_per_cycle(const std::string& log) {
  std::istringstream in(log);
  std::vector<std::string> cycles;
  std::int64_t t = -1;
  for (const auto& r : can::read_candump(in, "rig")) {
    const bool sync = r.frame.id == canopen::cob::kSync;
    const bool rpdo = (r.frame.id & 0x780) == canopen::cob::kRpdo1;
    if (!sync && !rpdo) continue;
    if (r.t_ns != t) cycles.emplace_back();  // the rig's master calls share one instant
    t = r.t_ns;
    cycles.back() += sync ? 'S' : 'R';
  }
  return cycles;
}

// Both drivers on one bus, as the fake rig runs them: the servo's SYNC is the master's
// first frame of a cycle at the cycle's start, its last after the RPDOs; either way the arm
// enables, takes its torque, and the encoder reads the positions of the previous cycle's
// SYNC with no TPDO late.
TEST(Cia402SyncPlacement, TheSyncLeadsOrEndsTheCycleAndBothDriversOfOneBusKeepUp) {
  for (const auto placement :
       {canopen::SyncPlacement::kAfterRpdo, canopen::SyncPlacement::kCycleStart}) {
    SCOPED_TRACE(std::string(canopen::to_string(placement)));
    RigOptions o;
    o.bus_config.sync_placement = placement;
    CanRig rig(o);
    ASSERT_TRUE(rig.enable());
    rig.run(20, all(kTorque100PermilleNm));
    const std::uint64_t late = rig.canopen().health().tpdo_late;
    std::ostringstream log;
    rig.record_to(log);
    for (int k = 0; k < 100; ++k) {
      rig.cycle(all(kTorque100PermilleNm));
      ASSERT_EQ(rig.read_status(), IoStatus::kOk) << "cycle " << k;
      ASSERT_EQ(rig.command_status(), IoStatus::kOk) << "cycle " << k;
      EXPECT_EQ(static_cast<std::int64_t>(rig.reading().t_ns),
                rig.next_cycle_ns() - 2 * kRigPeriodNs)
          << "cycle " << k << ": the positions of the previous cycle's SYNC";
    }
    const auto cycles = sends_per_cycle(log.str());
    ASSERT_EQ(cycles.size(), 100u);
    for (const auto& c : cycles)
      EXPECT_EQ(c, placement == canopen::SyncPlacement::kCycleStart ? "SRRRRRR" : "RRRRRRS");
    EXPECT_EQ(rig.canopen().health().tpdo_late - late, 0u);
    for (std::size_t i = 0; i < canopen::kAxes; ++i) {
      EXPECT_EQ(rig.drive(i).applied_permille(), i % 2 == 0 ? 100 : -100) << "axis " << i + 1;
      EXPECT_EQ(rig.servo().axis(i).late_tpdos, 0u) << "axis " << i + 1;
    }
  }
}

// --- Real-time properties -----------------------------------------------------------------

TEST(Cia402Servo, CycleCallsAllocateNothingThroughEveryPhase) {
  for (const auto placement :
       {canopen::SyncPlacement::kAfterRpdo, canopen::SyncPlacement::kCycleStart}) {
    SCOPED_TRACE(std::string(canopen::to_string(placement)));
    RigOptions o;
    o.bus_config.sync_placement = placement;
    CanRig rig(o);
    rt::AllocGuard guard;
    const auto guarded_cycle = [&](const JointVec& t) { rig.cycle(t, &guard); };
    for (int k = 0; k < 200; ++k) guarded_cycle(JointVec::Zero());  // start-up
    ASSERT_TRUE(rig.started());
    rig.servo().enable();
    for (int k = 0; k < 50; ++k) guarded_cycle(all(kTorque100PermilleNm));
    ASSERT_TRUE(rig.servo().status().enabled);
    rig.drive(2).inject_fault(0x2310);
    for (int k = 0; k < 5; ++k) guarded_cycle(all(kTorque100PermilleNm));
    rig.servo().reset_fault();
    for (int k = 0; k < 10; ++k) guarded_cycle(JointVec::Zero());
    ASSERT_FALSE(rig.servo().status().fault);
    rig.bus().set_bus_off();
    for (int k = 0; k < 10; ++k) guarded_cycle(JointVec::Zero());
    EXPECT_TRUE(rt::AllocGuard::hooks_active());
    EXPECT_EQ(guard.counts().allocations(), 0U);
    EXPECT_GT(rig.cycles(), 250);
  }
}

TEST(Cia402Servo, WarningEmcysErrorsAndTheirLogLinesAllocateNothing) {
  CanRig rig;
  auto log = std::make_shared<DriverLog>();
  rig.servo().set_log(log);
  rig.encoder().set_log(log);
  rt::AllocGuard guard;
  const auto guarded_cycle = [&](const JointVec& t) { rig.cycle(t, &guard); };
  for (int k = 0; k < 200; ++k) guarded_cycle(JointVec::Zero());
  ASSERT_TRUE(rig.started());
  rig.servo().enable();
  for (int k = 0; k < 50; ++k) guarded_cycle(all(kTorque100PermilleNm));
  ASSERT_TRUE(rig.servo().status().enabled);
  (void)drain(*log);
  // Warnings of changing codes from a drive and an encoder, every cycle.
  for (std::size_t k = 0; k < 300; ++k) {
    rig.drive(k % 6).send_warning_emcy(k < 150 ? 0x4210 : 0x3220, 0x08);
    rig.encoder_device(k % 6).send_warning_emcy(k < 150 ? 0x4210 : 0x5030);
    guarded_cycle(all(kTorque100PermilleNm));
  }
  ASSERT_TRUE(rig.servo().status().enabled);
  // An error EMCY, its reset, a drive that stops following.
  rig.drive(2).send_error_emcy(0x2310, 0x03);
  rig.encoder_device(2).send_emcy_code(0x5010);
  for (int k = 0; k < 5; ++k) guarded_cycle(all(kTorque100PermilleNm));
  ASSERT_TRUE(rig.servo().status().fault);
  rig.encoder_device(2).send_emcy_code(0);
  rig.servo().reset_fault();
  for (int k = 0; k < 10; ++k) guarded_cycle(JointVec::Zero());
  ASSERT_FALSE(rig.servo().status().fault);
  rig.drive(1).set_ignore_command_value(true);
  rig.servo().enable();
  for (int k = 0; k < 20; ++k) guarded_cycle(all(kTorque100PermilleNm));
  ASSERT_EQ(rig.servo().axis(1).fault, AxisFault::kNotFollowing);
  EXPECT_TRUE(rt::AllocGuard::hooks_active());
  EXPECT_EQ(guard.counts().allocations(), 0U);
  const auto lines = drain(*log);
  EXPECT_GE(lines.size(), 6U * 2 * 2 + 2 + 1) << "every device's warnings, the errors, bit 12";
  EXPECT_EQ(log->dropped(), 0U);
}

}  // namespace
}  // namespace rtms::drivers::testing
