// The CiA 406 encoders' start-up against what real encoders have: the operating
// parameters 0x6000 (code sequence, scaling) and the native resolution 0x6501/0x6502,
// the cyclic timer 0x6200, and node guarding for an encoder without a heartbeat producer
// — on the in-process bus, the virtual bus, in a candump log and through SocketCAN's
// frame.

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/can/candump.hpp"
#include "rtms/drivers/canopen/cia406.hpp"
#include "rtms/drivers/canopen/eds.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/drivers/params.hpp"
#include "rtms/registry/registry.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/sim/virtual_bus.hpp"

namespace rtms::drivers::testing {
namespace {

using canopen::NmtState;
using canopen::NodeGuard;
namespace od406 = canopen::od406;

constexpr std::uint16_t kHeartbeatObject = 0x1017;

RigOptions encoders_only() {
  RigOptions o;
  o.servo = false;
  return o;
}

/// Every encoder refuses 0x1017 with `code`: it has no heartbeat producer.
void without_heartbeat(CanRig& rig, std::uint32_t code = canopen::sdo::kAbortNoObject) {
  for (std::size_t i = 0; i < canopen::kEncoders; ++i)
    rig.encoder_device(i).abort_sdo_on(kHeartbeatObject, 0, code);
}

std::vector<std::string> drain(DriverLog& log) {
  std::vector<std::string> lines;
  LogLine line;
  while (log.pop(line)) lines.emplace_back(line.text());
  return lines;
}

bool wrote(const canopen::SimCanopenNode& d, std::uint16_t index, std::uint8_t sub,
           std::uint32_t value) {
  const std::uint32_t key = (std::uint32_t{index} << 8) | sub;
  return std::any_of(d.sdo_writes().begin(), d.sdo_writes().end(),
                     [&](const auto& w) { return w.first == key && w.second == value; });
}

bool wrote_any(const canopen::SimCanopenNode& d, std::uint16_t index) {
  return std::any_of(d.sdo_writes().begin(), d.sdo_writes().end(),
                     [&](const auto& w) { return (w.first >> 8) == index; });
}

/// The start-up failure line of the first encoder that failed ("" if none).
std::string failure_line(const std::vector<std::string>& lines) {
  for (const std::string& l : lines)
    if (l.find("start-up failed") != std::string::npos) return l;
  return "";
}

// --- Node guarding, the master's side -----------------------------------------------------

can::CanFrame answer(std::uint8_t node, NmtState s, bool toggle) {
  return can::standard_frame(canopen::cob::kHeartbeat + node,
                             {static_cast<std::uint8_t>(static_cast<std::uint8_t>(s) |
                                                        (toggle ? canopen::kGuardToggle : 0))});
}

TEST(NodeGuard, TheRequestIsARemoteFrameOn0x700PlusNodeAskingForOneByte) {
  const can::CanFrame f = canopen::guarding_request(11);
  EXPECT_EQ(f.id, 0x70BU);
  EXPECT_TRUE(f.rtr());
  EXPECT_EQ(f.len, 1);
  EXPECT_TRUE(f.payload().empty()) << "a remote frame carries no data";
  EXPECT_TRUE(can::valid(f));
}

TEST(NodeGuard, RequestsEveryGuardTimeAndExpiresPastTheLifeTime) {
  NodeGuard g;
  EXPECT_EQ(g.check(0), NodeGuard::Verdict::kNotStarted);
  EXPECT_FALSE(g.request_due(0));
  const std::int64_t ms = rt::kNsPerMs;
  g.start(1000 * ms, 100 * ms, 3);
  EXPECT_EQ(g.life_time_ns(), 300 * ms);
  EXPECT_TRUE(g.request_due(1000 * ms)) << "the first at once";
  g.on_request_sent(1000 * ms);
  EXPECT_FALSE(g.request_due(1099 * ms));
  EXPECT_TRUE(g.request_due(1100 * ms));
  EXPECT_TRUE(g.on_answer(answer(11, NmtState::kOperational, false), 1001 * ms));
  EXPECT_EQ(g.check(1301 * ms), NodeGuard::Verdict::kAlive);
  EXPECT_EQ(g.check(1302 * ms), NodeGuard::Verdict::kExpired) << "300 ms after the last answer";
  EXPECT_EQ(g.requests(), 1U);
  EXPECT_EQ(g.answers(), 1U);
}

TEST(NodeGuard, AnAnswerWhoseToggleRepeatsIsNotValidAndTheNextAlternatesFromIt) {
  NodeGuard g;
  g.start(0, 100, 3);
  EXPECT_FALSE(g.on_answer(answer(11, NmtState::kOperational, true), 1))
      << "the first answer after a reset has toggle 0";
  EXPECT_EQ(g.toggle_errors(), 1U);
  EXPECT_TRUE(g.on_answer(answer(11, NmtState::kOperational, false), 2)) << "in step again";
  EXPECT_FALSE(g.on_answer(answer(11, NmtState::kOperational, false), 3)) << "repeated";
  EXPECT_EQ(g.check(302), NodeGuard::Verdict::kAlive);
  EXPECT_EQ(g.check(303), NodeGuard::Verdict::kExpired) << "only valid answers keep it alive";
  g.on_reset();
  EXPECT_EQ(g.on_answer(answer(11, NmtState::kPreOperational, false), 4),
            NmtState::kPreOperational);
}

// --- The simulated node's answer ------------------------------------------------------------

TEST(SimNodeGuarding, AnswersWithItsStateAndAToggleFromZeroAfterEachReset) {
  rt::VirtualClock clock(0);
  can::InProcessBus bus(clock);
  auto& master = bus.add_endpoint("master");
  auto& ep = bus.add_endpoint("encoder");
  canopen::SimCia406Encoder enc(ep, clock, 11, [] { return 0U; });
  const auto ask = [&] {
    EXPECT_EQ(master.send(canopen::guarding_request(11)), can::SendResult::kOk);
    clock.advance_ns(rt::kNsPerMs);
    enc.step();
    clock.advance_ns(rt::kNsPerMs);
    can::TimedFrame f;
    std::vector<std::uint8_t> got;
    while (master.receive(f))
      if (f.frame.id == 0x70B && !f.frame.rtr() && f.frame.len == 1) got.push_back(f.frame.data[0]);
    return got;
  };
  EXPECT_EQ(ask(), std::vector<std::uint8_t>{0x7F}) << "pre-operational, toggle 0";
  EXPECT_EQ(ask(), std::vector<std::uint8_t>{0xFF}) << "toggle 1";
  enc.force_nmt_state(NmtState::kOperational);
  EXPECT_EQ(ask(), std::vector<std::uint8_t>{0x05});
  EXPECT_EQ(master.send(canopen::nmt_frame(canopen::NmtCommand::kResetCommunication, 11)),
            can::SendResult::kOk);
  clock.advance_ns(rt::kNsPerMs);
  enc.step();
  (void)ask();  // the boot-up (0x00) is in this one, and the first answer: toggle 0 again
  EXPECT_EQ(ask(), std::vector<std::uint8_t>{0xFF}) << "the reset restarted the toggle";
  enc.set_guarding_muted(true);
  EXPECT_TRUE(ask().empty());
  EXPECT_EQ(enc.guarding_requests(), 6U);
  EXPECT_EQ(enc.guarding_answers(), 5U);
}

// --- Node guarding in the encoder driver -----------------------------------------------------

class Cia406Guarding : public ::testing::TestWithParam<std::uint32_t> {};

// An encoder whose 0x1017 is absent (either abort a device gives for it) is guarded:
// 0x100C and 0x100D written, a request every guard time, the readings good.
TEST_P(Cia406Guarding, AnEncoderWithoutAHeartbeatProducerIsGuarded) {
  CanRig rig(encoders_only());
  without_heartbeat(rig, GetParam());
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  ASSERT_TRUE(rig.start_up());
  const std::uint64_t asked = rig.encoder_device(0).guarding_requests();
  rig.run(1000);
  EXPECT_EQ(rig.read_status(), IoStatus::kOk);
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    SCOPED_TRACE("encoder " + std::to_string(i + 1));
    const auto& d = rig.encoder_device(i);
    const auto& s = rig.encoder().encoder(i);
    EXPECT_TRUE(s.guarded);
    EXPECT_TRUE(wrote(d, 0x100C, 0, 100));
    EXPECT_TRUE(wrote(d, 0x100D, 0, 3));
    EXPECT_EQ(s.losses, 0U);
    EXPECT_EQ(s.guard_toggle_errors, 0U);
    EXPECT_EQ(s.guard_answers, d.guarding_answers()) << "every answer valid";
  }
  EXPECT_EQ(rig.encoder_device(0).guarding_requests() - asked, 10U) << "one per 100 ms";
  const std::vector<std::string> lines = drain(*log);
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines[0].find("no heartbeat producer: node guarding every 100 ms (life time 300 ms)"),
            std::string::npos)
      << lines[0];
}
INSTANTIATE_TEST_SUITE_P(AbsentAs, Cia406Guarding,
                         ::testing::Values(canopen::sdo::kAbortNoObject,
                                           canopen::sdo::kAbortNoSubindex));

TEST(Cia406GuardingRules, AnEncoderWithAHeartbeatIsNotGuarded) {
  CanRig rig(encoders_only());
  ASSERT_TRUE(rig.start_up());
  rig.run(500);
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    EXPECT_FALSE(rig.encoder().encoder(i).guarded);
    EXPECT_EQ(rig.encoder_device(i).guarding_requests(), 0U);
    EXPECT_FALSE(wrote_any(rig.encoder_device(i), 0x100C));
    EXPECT_EQ(rig.encoder_device(i).get(kHeartbeatObject, 0), 100U);
  }
}

TEST(Cia406GuardingRules, NoAnswerWithinTheLifeTimeIsALossAndTheStartupRunsAgain) {
  CanRig rig(encoders_only());
  without_heartbeat(rig);
  ASSERT_TRUE(rig.start_up());
  rig.run(50);
  rig.encoder_device(2).set_guarding_muted(true);
  const std::int64_t muted_at = rig.next_cycle_ns();
  ASSERT_TRUE(rig.run_until([&] { return rig.encoder().encoder(2).losses == 1; }, 600));
  const std::int64_t lost_after_ms = (rig.next_cycle_ns() - muted_at) / rt::kNsPerMs;
  // The last valid answer came up to one guard time before the mute: lost 200…300 ms on.
  EXPECT_GE(lost_after_ms, 200);
  EXPECT_LE(lost_after_ms, 302);
  EXPECT_EQ(rig.read_status(), IoStatus::kDown);
  EXPECT_EQ(rig.encoder().encoder(1).losses, 0U);
  rig.run(2);
  EXPECT_EQ(rig.encoder_device(2).resets_received(), 2) << "reset communication again";
  rig.encoder_device(2).set_guarding_muted(false);
  ASSERT_TRUE(rig.run_until([&] { return rig.read_status() == IoStatus::kOk; }, 2500));
  EXPECT_TRUE(rig.encoder().encoder(2).guarded);
  EXPECT_GE(rig.encoder().encoder(2).startups, 2U);
}

TEST(Cia406GuardingRules, AToggleThatStopsAlternatingIsALoss) {
  CanRig rig(encoders_only());
  without_heartbeat(rig);
  ASSERT_TRUE(rig.start_up());
  rig.run(50);
  rig.encoder_device(4).set_guard_toggle_stuck(true);
  rig.run(500);
  EXPECT_GE(rig.encoder().encoder(4).losses, 1U);
  EXPECT_GT(rig.encoder().encoder(4).guard_toggle_errors, 0U);
  EXPECT_EQ(rig.encoder().encoder(3).losses, 0U);
}

TEST(Cia406GuardingRules, AnAnswerOfAnotherStateIsALoss) {
  CanRig rig(encoders_only());
  without_heartbeat(rig);
  ASSERT_TRUE(rig.start_up());
  rig.run(50);
  rig.encoder_device(1).force_nmt_state(NmtState::kPreOperational);
  rig.run(120);
  EXPECT_EQ(rig.encoder().encoder(1).losses, 1U);
}

TEST(Cia406GuardingRules, AnotherRefusalOf0x1017FailsTheStartupThere) {
  CanRig rig(encoders_only());
  without_heartbeat(rig, canopen::sdo::kAbortValueRange);
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  EXPECT_FALSE(rig.start_up(100));
  EXPECT_FALSE(rig.encoder().encoder(0).guarded);
  EXPECT_FALSE(wrote_any(rig.encoder_device(0), 0x100C));
  const std::string l = failure_line(drain(*log));
  EXPECT_NE(l.find("0x1017:00"), std::string::npos) << l;
  EXPECT_NE(l.find("0x06090030"), std::string::npos) << l;
}

TEST(Cia406GuardingRules, WithoutGuardingAnEncoderWithoutHeartbeatIsRefusedWithTheFix) {
  RigOptions o = encoders_only();
  o.encoder_config.guard_time_ms = 0;
  CanRig rig(o);
  without_heartbeat(rig);
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  EXPECT_FALSE(rig.start_up(100));
  const std::string l = failure_line(drain(*log));
  EXPECT_NE(l.find("0x1017:00"), std::string::npos) << l;
  EXPECT_NE(l.find("fix: guard_time_ms > 0 (node guarding)"), std::string::npos) << l;
}

std::shared_ptr<const canopen::EdsDevice> eds(bool with_heartbeat) {
  std::string text =
      "[1000]\nParameterName=Device type\nDataType=0x0007\nAccessType=ro\n"
      "DefaultValue=0x00020196\n";
  if (with_heartbeat)
    text +=
        "\n[1017]\nParameterName=Producer heartbeat time\nDataType=0x0006\nAccessType=rw\n"
        "DefaultValue=0\n";
  return std::make_shared<const canopen::EdsDevice>(canopen::parse_eds(text, "enc.eds"));
}

bool plans(const canopen::NodeStartup& st, std::uint16_t index) {
  for (std::size_t k = 0; k < st.step_count(); ++k)
    if (st.step_at(k).index == index) return true;
  return false;
}

// Given the EDS, the plan has the one the dictionary offers; without, both (the device
// decides). An EDS without 0x1017 and guarding off is a config error with the fix.
TEST(Cia406GuardingRules, TheEdsDecidesBetweenHeartbeatAndGuarding) {
  RigOptions o = encoders_only();
  o.encoder_config.eds[0] = eds(false);
  o.encoder_config.eds[1] = eds(true);
  CanRig rig(o);
  EXPECT_FALSE(plans(rig.encoder().startup(0), kHeartbeatObject));
  EXPECT_TRUE(plans(rig.encoder().startup(0), 0x100C));
  EXPECT_TRUE(plans(rig.encoder().startup(1), kHeartbeatObject));
  EXPECT_FALSE(plans(rig.encoder().startup(1), 0x100C));
  EXPECT_TRUE(plans(rig.encoder().startup(2), kHeartbeatObject));
  EXPECT_TRUE(plans(rig.encoder().startup(2), 0x100C));
  rig.encoder_device(0).abort_sdo_on(kHeartbeatObject, 0, canopen::sdo::kAbortNoObject);
  ASSERT_TRUE(rig.start_up());
  EXPECT_TRUE(rig.encoder().encoder(0).guarded);
  EXPECT_FALSE(rig.encoder().encoder(1).guarded);

  o.encoder_config.guard_time_ms = 0;
  try {
    CanRig refused(o);
    FAIL() << "an EDS without a heartbeat producer and no guarding was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("encoder 1: its EDS has no heartbeat producer 0x1017"),
              std::string::npos)
        << e.what();
  }
}

TEST(Cia406GuardingRules, ALifeTimeFactorBelowTwoIsRefused) {
  canopen::Cia406Config c;
  c.life_time_factor = 1;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c.guard_time_ms = 0;
  EXPECT_NO_THROW(c.validate()) << "no guarding: the factor is not used";
}

TEST(Cia406GuardingRules, GuardingAllocatesNothingThroughALossAndARestart) {
  CanRig rig(encoders_only());
  without_heartbeat(rig);
  rt::AllocGuard guard;
  for (int k = 0; k < 1500; ++k) {
    rig.cycle(JointVec::Zero(), &guard);
    if (k == 300) rig.encoder_device(3).set_guarding_muted(true);
    if (k == 800) rig.encoder_device(3).set_guarding_muted(false);
    if (k == 1000) rig.encoder_device(5).set_guard_toggle_stuck(true);
  }
  EXPECT_EQ(guard.counts().allocations(), 0U);
  EXPECT_EQ(rig.encoder().encoder(3).losses, 1U);
  EXPECT_TRUE(rig.encoder().encoder(3).running);
  EXPECT_GE(rig.encoder().encoder(5).losses, 1U);
}

// The requests are remote frames: the candump log writes them as "70B#R1" and reads them
// back as the frames they were.
TEST(Cia406GuardingRules, TheRequestsRecordAndReadBackInACandumpLog) {
  CanRig rig(encoders_only());
  without_heartbeat(rig);
  std::ostringstream out;
  rig.record_to(out);
  ASSERT_TRUE(rig.start_up());
  rig.run(300);
  EXPECT_NE(out.str().find(" 70B#R1\n"), std::string::npos);
  std::istringstream in(out.str());
  const std::vector<can::LogRecord> records = can::read_candump(in, "guarding.log");
  const auto requests = std::count_if(records.begin(), records.end(), [](const auto& r) {
    return r.frame == canopen::guarding_request(11);
  });
  EXPECT_EQ(static_cast<std::uint64_t>(requests), rig.encoder().encoder(0).guard_requests);
  EXPECT_GT(requests, 2);
}

// The virtual rig's bus carries the remote frames to the devices and their answers back.
TEST(Cia406GuardingRules, TheVirtualBusCarriesTheRequestsAndTheAnswers) {
  rt::VirtualClock loop(kRigStartNs);
  auto vbus = std::make_shared<can::VirtualBus>(loop, can::VirtualBusConfig{});
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    auto& d = vbus->add_device<canopen::SimCia406Encoder>(
        "encoder" + std::to_string(i + 1), static_cast<std::uint8_t>(11 + i), [] { return 4096U; });
    d.abort_sdo_on(kHeartbeatObject, 0, canopen::sdo::kAbortNoObject);
  }
  auto bus = std::make_shared<canopen::CanopenBus>(can::VirtualBus::master_transport(vbus), loop,
                                                   canopen::BusConfig{});
  canopen::Cia406Encoder enc(bus, rig_encoder_config());
  JointReading r;
  IoStatus st = IoStatus::kDown;
  for (int k = 0; k < 2000; ++k) {
    loop.advance_ns(rt::kNsPerMs);
    enc.cycle_start();
    st = enc.read(r);
  }
  EXPECT_EQ(st, IoStatus::kOk);
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    EXPECT_TRUE(enc.encoder(i).guarded);
    EXPECT_GT(enc.encoder(i).guard_answers, 10U);
    EXPECT_EQ(enc.encoder(i).losses, 0U);
  }
}

// --- Operating parameters 0x6000 and the native resolution ---------------------------------

TEST(Cia406Operating, ReadAndLoggedEveryStartupAndLeftAsItIsByDefault) {
  CanRig rig(encoders_only());
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  rig.encoder_device(0).set(od406::kOperatingParameters, 0, 0x0005);  // ccw, scaling on
  ASSERT_TRUE(rig.start_up());
  EXPECT_FALSE(wrote_any(rig.encoder_device(0), od406::kOperatingParameters));
  ASSERT_TRUE(rig.encoder().encoder(0).operating_parameters);
  EXPECT_EQ(*rig.encoder().encoder(0).operating_parameters, 0x0005);
  EXPECT_TRUE(rig.encoder().encoder(0).scaling_on);
  const std::vector<std::string> lines = drain(*log);
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines[0].find("operating parameters 0x6000:00 = 0x0005 (code sequence ccw, scaling "
                          "on), 262144 counts/rev (0x6001), range 4294967296"),
            std::string::npos)
      << lines[0];
}

TEST(Cia406Operating, CodeSequenceAndScalingAreWrittenKeepingTheOtherBitsAndReadBack) {
  RigOptions o = encoders_only();
  o.encoder_config.code_sequence = canopen::CodeSequence::kCcw;
  o.encoder_config.scaling = canopen::Scaling::kOn;
  CanRig rig(o);
  rig.encoder_device(0).set(od406::kOperatingParameters, 0, 0x0008);  // a vendor bit, scaling off
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.encoder_device(0).get(od406::kOperatingParameters, 0), 0x000DU);
  EXPECT_EQ(*rig.encoder().encoder(0).operating_parameters, 0x000D);
  o.encoder_config.code_sequence = canopen::CodeSequence::kCw;
  o.encoder_config.scaling = canopen::Scaling::kDevice;
  CanRig cw(o);
  cw.encoder_device(0).set(od406::kOperatingParameters, 0, 0x0005);
  ASSERT_TRUE(cw.start_up());
  EXPECT_EQ(cw.encoder_device(0).get(od406::kOperatingParameters, 0), 0x0004U);
}

// The simulated encoder counts as its 0x6000 says, built from an EDS or not: code_sequence
// ccw written, the same shaft position reads as its negative (2^32 − counts, the full range).
TEST(Cia406Operating, TheSimulatedEncoderCountsTheOtherWayRoundWithTheCodeSequenceSet) {
  RigOptions o = encoders_only();
  o.encoder_config.code_sequence = canopen::CodeSequence::kCcw;
  CanRig rig(o);
  ASSERT_TRUE(rig.start_up());
  rig.encoder_device(0).set_source([] { return 65536U; });  // a quarter turn
  rig.run(3);
  EXPECT_EQ(rig.encoder_device(0).get(od406::kPositionValue, 0), 0xFFFF'0000U);
  EXPECT_NEAR(rig.reading().q_rad[0], -std::numbers::pi / 2, 1e-12);
}

// A read-only 0x6000 (the encoder refuses the write) passes when it has the bits, and is
// refused with the fix when it has not.
TEST(Cia406Operating, AReadOnlyOperatingParametersPassesOnlyWithTheConfiguredBits) {
  RigOptions o = encoders_only();
  o.encoder_config.scaling = canopen::Scaling::kOn;
  CanRig right(o);
  right.encoder_device(0).define(od406::kOperatingParameters, 0, 0x0004, 2, false);
  ASSERT_TRUE(right.start_up());
  o.encoder_config.scaling = canopen::Scaling::kOff;
  CanRig wrong(o);
  wrong.encoder_device(0).define(od406::kOperatingParameters, 0, 0x0004, 2, false);
  auto log = std::make_shared<DriverLog>();
  wrong.encoder().set_log(log);
  EXPECT_FALSE(wrong.start_up(300));
  const std::string l = failure_line(drain(*log));
  EXPECT_NE(l.find("0x6000:00"), std::string::npos) << l;
  EXPECT_NE(l.find("fix: the encoder keeps 0x6000 = 0x0004: set code_sequence and scaling to "
                   "what it has"),
            std::string::npos)
      << l;
}

TEST(Cia406Operating, AnEncoderWithout0x6000IsTakenToScaleUnlessTheConfigSetsIt) {
  RigOptions o = encoders_only();
  CanRig rig(o);
  rig.encoder_device(0).abort_sdo_on(od406::kOperatingParameters, 0, canopen::sdo::kAbortNoObject);
  ASSERT_TRUE(rig.start_up());
  EXPECT_FALSE(rig.encoder().encoder(0).operating_parameters);
  EXPECT_TRUE(rig.encoder().encoder(0).scaling_on);
  o.encoder_config.code_sequence = canopen::CodeSequence::kCw;
  CanRig set(o);
  set.encoder_device(0).abort_sdo_on(od406::kOperatingParameters, 0, canopen::sdo::kAbortNoObject);
  auto log = std::make_shared<DriverLog>();
  set.encoder().set_log(log);
  EXPECT_FALSE(set.start_up(100));
  const std::string l = failure_line(drain(*log));
  EXPECT_NE(l.find("fix: code_sequence: device and scaling: device"), std::string::npos) << l;
}

// With scaling off the encoder counts its native resolution: counts_per_rev is checked
// against 0x6501, and 0x6001 (still 262144 here) is not used.
TEST(Cia406Operating, WithScalingOffCountsPerRevIsCheckedAgainst0x6501) {
  RigOptions o = encoders_only();
  o.encoder_config.scaling = canopen::Scaling::kOff;
  CanRig rig(o);
  rig.encoder_device(0).define(od406::kSingleturnResolution, 0, 8192, 4, false);
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  EXPECT_FALSE(rig.start_up(100));
  EXPECT_EQ(rig.encoder().encoder(0).startup_error, canopen::StartupError::kWrongScaling);
  EXPECT_TRUE(rig.encoder().encoder(1).running) << "0x6501 = 262144 = counts_per_rev";
  EXPECT_FALSE(rig.encoder().encoder(1).scaling_on);
  const std::string l = failure_line(drain(*log));
  EXPECT_NE(l.find("0x6501:00"), std::string::npos) << l;
  EXPECT_NE(l.find("fix: with scaling off (0x6000 bit 2 clear) the encoder counts its native "
                   "resolution 0x6501, not 0x6001: counts_per_rev: 8192, or scaling: on"),
            std::string::npos)
      << l;
}

TEST(Cia406Operating, WithScalingOffTheDevicesCountsAndRangeAre0x6501And0x6502) {
  RigOptions o = encoders_only();
  o.encoder_config.counts_per_rev_from_device.fill(true);
  o.encoder_config.range_from_device.fill(true);
  CanRig rig(o);
  auto& d = rig.encoder_device(0);
  d.set(od406::kOperatingParameters, 0, 0x0000);  // as ASM ships: scaling off
  d.define(od406::kSingleturnResolution, 0, 8192, 4, false);
  d.define(od406::kRevolutions, 0, 4096, 2, false);
  ASSERT_TRUE(rig.start_up());
  EXPECT_EQ(rig.encoder().config().scale[0].counts_per_rev, 8192.0) << "not 0x6001's 262144";
  EXPECT_EQ(rig.encoder().config().scale[0].range_counts, 8192U * 4096U);
  EXPECT_EQ(rig.encoder().config().scale[1].counts_per_rev, 262144.0) << "scaling on: 0x6001";
}

TEST(Cia406Operating, WithScalingOffARangeThatDiffersNames0x6502AndTheRange) {
  RigOptions o = encoders_only();
  o.encoder_config.scaling = canopen::Scaling::kOff;
  for (auto& s : o.encoder_config.scale) s.range_counts = 262144U * 4096U;
  CanRig rig(o);
  for (std::size_t i = 1; i < canopen::kEncoders; ++i)
    rig.encoder_device(i).define(od406::kRevolutions, 0, 4096, 2, false);
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  EXPECT_FALSE(rig.start_up(100));
  EXPECT_TRUE(rig.encoder().encoder(1).running);
  const std::string l = failure_line(drain(*log));
  EXPECT_NE(l.find("0x6502:00"), std::string::npos) << l;
  EXPECT_NE(l.find("expected 0x00001000, found 0x00004000"), std::string::npos)
      << "in revolutions, 0x6502's own terms: " << l;
  EXPECT_NE(l.find("range_counts: 4294967296"), std::string::npos) << l;
}

// --- The cyclic timer -------------------------------------------------------------------------

// ASM ships 100 ms; it is set to 0 and read back whatever unused_pdos_off says.
TEST(Cia406CyclicTimer, SetToZeroAndReadBackWhateverUnusedPdosOff) {
  RigOptions o = encoders_only();
  o.encoder_config.unused_pdos_off = false;
  CanRig rig(o);
  for (std::size_t i = 0; i < canopen::kEncoders; ++i)
    rig.encoder_device(i).set(od406::kCyclicTimer, 0, 100);
  ASSERT_TRUE(rig.start_up());
  rig.run(1000);
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    EXPECT_TRUE(wrote(rig.encoder_device(i), od406::kCyclicTimer, 0, 0));
    EXPECT_EQ(rig.encoder_device(i).get(od406::kCyclicTimer, 0), 0U);
    EXPECT_EQ(rig.encoder_device(i).timer_tpdos_sent(), 0U);
  }
}

TEST(Cia406CyclicTimer, AnEncoderThatKeepsItOnIsRefusedWithTheFix) {
  CanRig rig(encoders_only());
  rig.encoder_device(0).define(od406::kCyclicTimer, 0, 100, 2, false);
  auto log = std::make_shared<DriverLog>();
  rig.encoder().set_log(log);
  EXPECT_FALSE(rig.start_up(100));
  const std::string l = failure_line(drain(*log));
  EXPECT_NE(l.find("0x6200:00"), std::string::npos) << l;
  EXPECT_NE(l.find("fix: the encoder refuses to switch its cyclic timer off"), std::string::npos)
      << l;
}

// --- The config's keys ---------------------------------------------------------------------

std::unique_ptr<Encoder> open_with(Params& ep, CanRig& rig, DriverContext& ctx) {
  std::shared_ptr<rt::Clock> clock(&rig.clock(), [](rt::Clock*) {});
  ctx.shared<rt::Clock>(canopen::kClockContextKey, [&] { return clock; });
  ctx.shared<canopen::CanopenBus>(canopen::bus_context_key("can0"),
                                  [&] { return rig.canopen_ptr(); });
  return open_encoder("cia406", ep, ctx);
}

TEST(Cia406StartupRegistry, TheKeysSetTheOperatingParametersAndTheGuarding) {
  RigOptions o = encoders_only();
  o.encoders = false;
  CanRig rig(o);
  DriverContext ctx;
  Params ep("drivers.encoder.params");
  ep.set("code_sequence", "ccw");
  ep.set("scaling", "off");
  ep.set("guard_time_ms", "50");
  ep.set("life_time_factor", "4");
  auto encoder = open_with(ep, rig, ctx);
  const auto& c = dynamic_cast<canopen::Cia406Encoder&>(*encoder).config();
  EXPECT_EQ(c.code_sequence, canopen::CodeSequence::kCcw);
  EXPECT_EQ(c.scaling, canopen::Scaling::kOff);
  EXPECT_EQ(c.guard_time_ms, 50);
  EXPECT_EQ(c.life_time_factor, 4);
  EXPECT_TRUE(ep.unused().empty());
  Params plain("drivers.encoder.params");
  plain.set("node_ids", {"21", "22", "23", "24", "25", "26"});
  auto d = open_with(plain, rig, ctx);
  const auto& dc = dynamic_cast<canopen::Cia406Encoder&>(*d).config();
  EXPECT_EQ(dc.code_sequence, canopen::CodeSequence::kDevice) << "left as the encoder has it";
  EXPECT_EQ(dc.scaling, canopen::Scaling::kDevice);
  EXPECT_EQ(dc.guard_time_ms, 100);
  EXPECT_EQ(dc.life_time_factor, 3);
  for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{
           {"code_sequence", "left"}, {"scaling", "yes"}, {"life_time_factor", "1"}}) {
    Params bad("drivers.encoder.params");
    bad.set("node_ids", {"31", "32", "33", "34", "35", "36"});
    bad.set(key, value);
    try {
      (void)open_with(bad, rig, ctx);
      ADD_FAILURE() << key << ": " << value << " was taken";
    } catch (const ParamError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace rtms::drivers::testing
