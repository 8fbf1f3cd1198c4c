// The CiA 406 encoder driver against six fake encoders on the in-process bus.

#include "rtms/drivers/canopen/cia406.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/rt/alloc_guard.hpp"

namespace rtms::drivers::testing {
namespace {

constexpr double kPi = std::numbers::pi;

RigOptions encoders_only(bool map_alarms = false) {
  RigOptions o;
  o.servo = false;
  o.encoder_config.map_alarms = map_alarms;
  return o;
}

TEST(Cia406Scale, WrapsOffsetsAndTurnsCountsIntoRadians) {
  canopen::EncoderScale s;
  s.counts_per_rev = 4096;
  EXPECT_NEAR(s.q_rad(1024), kPi / 2, 1e-15);
  EXPECT_NEAR(s.q_rad(0xFFFF'FC00U), -kPi / 2, 1e-15) << "just below 2^32 is just below zero";
  s.offset_counts = 100;
  EXPECT_NEAR(s.q_rad(100), 0.0, 1e-15);
  EXPECT_NEAR(s.q_rad(50), -50 * 2 * kPi / 4096, 1e-15) << "below the offset wraps to negative";
  s.range_counts = 4096 * 16;  // a 4-turn-each-way multi-turn range
  EXPECT_NEAR(s.q_rad(4096 * 16 - 1024 + 100), -kPi / 2, 1e-15);
  s.direction = -1;
  s.gear_ratio = 2;
  EXPECT_NEAR(s.q_rad(100 + 4096), -kPi, 1e-15);
  for (const double q : {-3.0, -0.5, 0.0, 0.25, 3.0})
    EXPECT_NEAR(s.q_rad(s.raw(q)), q, 2 * kPi / 8192);
}

TEST(Cia406Encoder, StartupMapsPositionAlarmsAndWarningsOnEverySync) {
  CanRig rig(encoders_only(/*map_alarms=*/true));
  ASSERT_TRUE(rig.start_up());
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    const canopen::SimCia406Encoder& e = rig.encoder_device(i);
    EXPECT_EQ(e.nmt_state(), canopen::NmtState::kOperational);
    EXPECT_EQ(e.get(0x1A00, 0), 3U);
    EXPECT_EQ(e.get(0x1A00, 1), 0x60040020U);
    EXPECT_EQ(e.get(0x1A00, 2), 0x65030010U);
    EXPECT_EQ(e.get(0x1A00, 3), 0x65050010U);
    EXPECT_EQ(e.get(0x1800, 2), 1U);
    EXPECT_EQ(e.get(0x1017, 0), 100U);
  }
}

TEST(Cia406Encoder, PositionOnlyMappingWhenAlarmsAreNotMapped) {
  RigOptions o = encoders_only();
  o.encoder_config.map_alarms = false;
  CanRig rig(o);
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.encoder_device(0).get(0x1A00, 0), 1U);
  rig.run(3);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
}

TEST(Cia406Encoder, ReadsThePositionsLatchedAtTheLastSync) {
  CanRig rig(encoders_only());
  ASSERT_TRUE(rig.start_up());
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    const std::uint32_t raw = 65536U * static_cast<std::uint32_t>(i + 1);  // (i+1)/4 turn
    rig.encoder_device(i).set_source([raw] { return raw; });
  }
  rig.run(3);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    const double sign = i % 2 == 0 ? 1.0 : -1.0;
    EXPECT_NEAR(rig.reading().q_rad[static_cast<Eigen::Index>(i)],
                sign * static_cast<double>(i + 1) * kPi / 2, 1e-12);
  }
  // read() at cycle k returns what the encoders latched at the SYNC of cycle k−1.
  EXPECT_EQ(static_cast<std::int64_t>(rig.reading().t_ns), rig.next_cycle_ns() - 2 * rt::kNsPerMs);
  EXPECT_FALSE(rig.reading().qdot_valid);
}

TEST(Cia406Encoder, ProducesTheSyncAloneAndLeavesItToTheServoOtherwise) {
  CanRig alone(encoders_only());
  ASSERT_TRUE(alone.start_up());
  const std::uint64_t s0 = alone.canopen().sync_cycles();
  alone.run(10);
  EXPECT_EQ(alone.canopen().sync_cycles() - s0, 10U);
  CanRig both;
  ASSERT_TRUE(both.start_up());
  const std::uint64_t s1 = both.canopen().sync_cycles();
  both.run(10);
  EXPECT_EQ(both.canopen().sync_cycles() - s1, 10U) << "one SYNC per cycle, the servo's";
  EXPECT_EQ(both.read_status(), IoStatus::kOk);
}

TEST(Cia406Encoder, AMissingTpdoHoldsThenFaultsAndRecovers) {
  CanRig rig(encoders_only());
  ASSERT_TRUE(rig.start_up());
  rig.run(5);
  rig.encoder_device(2).drop_tpdos(4);
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kStale);
  EXPECT_EQ(rig.encoder().encoder(2).missed_cycles, 1U);
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kFault);
  EXPECT_EQ(rig.encoder().encoder(2).health, IoStatus::kFault);
  EXPECT_EQ(rig.encoder().encoder(1).health, IoStatus::kOk);
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk) << "a measurement recovers when data returns";
}

TEST(Cia406Encoder, AnAlarmFaultsTheReadingAndAWarningDoesNot) {
  CanRig rig(encoders_only(/*map_alarms=*/true));
  ASSERT_TRUE(rig.start_up());
  rig.encoder_device(4).set_warnings(0x0004);
  rig.run(3);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
  EXPECT_EQ(rig.encoder().encoder(4).warnings, 0x0004);
  EXPECT_GT(rig.encoder().encoder(4).warning_reports, 0U);
  rig.encoder_device(4).set_alarms(0x0001, /*emcy=*/false);  // position error, TPDO only
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kFault);
  EXPECT_EQ(rig.encoder().encoder(4).alarms, 0x0001);
  EXPECT_FALSE(rig.encoder().encoder(4).emcy_active);
  rig.encoder_device(4).set_alarms(0, false);
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
}

TEST(Cia406Encoder, AnEmcyFaultsUntilItsErrorReset) {
  CanRig rig(encoders_only());
  ASSERT_TRUE(rig.start_up());
  rig.encoder_device(0).send_emcy_code(0x5010);
  rig.run(20);
  EXPECT_EQ(rig.read_status(), IoStatus::kFault);
  EXPECT_EQ(rig.encoder().encoder(0).last_emcy_code, 0x5010);
  EXPECT_EQ(rig.encoder().encoder(0).emcy_warnings, 0U);
  rig.encoder_device(0).send_emcy_code(0);
  rig.run(1);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
}

TEST(Cia406Encoder, AWarningEmcyLeavesTheReadingGoodAndIsLoggedOncePerCode) {
  CanRig rig(encoders_only());
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  ASSERT_TRUE(rig.start_up());
  rig.run(3);
  LogLine line;
  while (log->pop(line)) {
  }
  for (int k = 0; k < 200; ++k) {
    // Register 0, then only the temperature bit: a warning either way, every cycle.
    if (k < 100)
      rig.encoder_device(3).send_warning_emcy(0x5030);
    else
      rig.encoder_device(3).send_warning_emcy(0x4210, 0x08);
    rig.cycle();
    ASSERT_EQ(rig.read_status(), IoStatus::kOk) << "cycle " << k;
  }
  const auto& e = rig.encoder().encoder(3);
  EXPECT_EQ(e.health, IoStatus::kOk);
  EXPECT_FALSE(e.emcy_active);
  EXPECT_EQ(e.emcy_warnings, 200U);
  EXPECT_EQ(e.last_warning_code, 0x4210);
  std::vector<std::string> lines;
  while (log->pop(line)) lines.emplace_back(line.text());
  ASSERT_EQ(lines.size(), 2U);
  EXPECT_EQ(lines[0],
            "cia406 encoder 4 (node 14): EMCY warning 0x5030 (device hardware), error register "
            "0x00: counted, the reading stays good");
  EXPECT_NE(lines[1].find("0x4210"), std::string::npos) << lines[1];
}

TEST(Cia406Encoder, AConfiguredWarningCodeWithTheGenericBitStaysAWarning) {
  RigOptions o = encoders_only();
  o.encoder_config.emcy_warnings = {0x5030};
  CanRig rig(o);
  ASSERT_TRUE(rig.start_up());
  rig.encoder_device(1).send_warning_emcy(0x5030, 0x01);
  rig.run(3);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
  EXPECT_EQ(rig.encoder().encoder(1).emcy_warnings, 1U);
  rig.encoder_device(1).send_warning_emcy(0x5031, 0x01);  // not listed: an error
  rig.run(3);
  EXPECT_EQ(rig.read_status(), IoStatus::kFault);
  EXPECT_TRUE(rig.encoder().encoder(1).emcy_active);
}

TEST(Cia406Encoder, AWarningNeitherRaisesNorClearsAnError) {
  CanRig rig(encoders_only());
  ASSERT_TRUE(rig.start_up());
  rig.encoder_device(0).send_emcy_code(0x5010);
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kFault);
  rig.encoder_device(0).send_warning_emcy(0x4210, 0x08);
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kFault) << "the error is still active";
  // A reset that still shows the generic bit: another error remains (CiA 301).
  rig.encoder_device(0).send_emcy_frame(0x0000, 0x01);
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kFault);
  rig.encoder_device(0).send_emcy_code(0);
  rig.run(1);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
}

TEST(Cia406Encoder, HeartbeatLossIsDownAndTheStartupRunsAgain) {
  CanRig rig(encoders_only());
  ASSERT_TRUE(rig.start_up());
  rig.encoder_device(5).set_heartbeat_muted(true);
  rig.run(400);
  EXPECT_EQ(rig.encoder().encoder(5).losses, 1U);
  EXPECT_EQ(rig.read_status(), IoStatus::kDown);
  EXPECT_EQ(rig.encoder_device(5).resets_received(), 2) << "reset communication again";
  rig.encoder_device(5).set_heartbeat_muted(false);
  ASSERT_TRUE(rig.run_until([&] { return rig.read_status() == IoStatus::kOk; }, 2500));
  EXPECT_GE(rig.encoder().encoder(5).startups, 2U);
}

TEST(Cia406Encoder, AnUnexpectedBootUpReconfiguresTheEncoder) {
  CanRig rig(encoders_only(/*map_alarms=*/true));
  ASSERT_TRUE(rig.start_up());
  rig.encoder_device(1).reboot();
  rig.run(1);
  EXPECT_EQ(rig.read_status(), IoStatus::kDown);
  EXPECT_EQ(rig.encoder().encoder(1).losses, 1U);
  ASSERT_TRUE(rig.run_until([&] { return rig.read_status() == IoStatus::kOk; }, 200));
  EXPECT_EQ(rig.encoder_device(1).get(0x1A00, 0), 3U);
}

TEST(Cia406Encoder, BusOffIsDown) {
  CanRig rig(encoders_only());
  ASSERT_TRUE(rig.start_up());
  rig.bus().set_bus_off();
  rig.run(2);
  EXPECT_EQ(rig.read_status(), IoStatus::kDown);
  rig.bus().restart();
  ASSERT_TRUE(rig.run_until([&] { return rig.read_status() == IoStatus::kOk; }, 10));
}

TEST(Cia406Encoder, ReadAllocatesNothing) {
  CanRig rig(encoders_only());
  rt::AllocGuard guard;
  for (int k = 0; k < 400; ++k) {
    rig.cycle(JointVec::Zero(), &guard);
    if (k == 200) rig.encoder_device(3).reboot();
  }
  EXPECT_EQ(guard.counts().allocations(), 0U);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
}

TEST(Cia406Encoder, ConfigErrorsNameTheField) {
  canopen::Cia406Config c;
  c.node_ids[3] = c.node_ids[1];
  EXPECT_THROW(c.validate(), std::invalid_argument);
  canopen::Cia406Config d;
  d.scale[0].direction = 0.5;
  try {
    d.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("encoder 1: direction"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rtms::drivers::testing
