// The CAN bus budget: bits per cycle of the cyclic CANopen traffic, nominal and worst
// case, per interface, for the issue's single-bus layout and the shipped rig template,
// every figure derived by hand; the checks of the registry that feed it; the advice.
//
// Frame lengths (11-bit ids, bit_timing.hpp): unstuffed 47 + 8·dlc bits, worst case
// stuffed + floor((34 + 8·dlc − 1)/4):
//   dlc 0 (SYNC)            47 / 55
//   dlc 1 (heartbeat)       55 / 65
//   dlc 4 (RPDO)            79 / 95
//   dlc 8 (TPDO)           111 / 135

#include "rtms/drivers/canopen/bus_budget.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "rtms/registry/registry.hpp"

namespace rtms::drivers::can {
namespace {

// What the cia402 and cia406 checks give for their default parameters (the test
// RegistryChecksGiveTheDriversTraffic below holds them to it).
NodeGroup group(const std::string& owner, const std::string& kind, std::uint8_t first_id,
                std::uint8_t rpdo_bytes) {
  NodeGroup g;
  g.owner = owner;
  g.kind = kind;
  for (std::uint8_t i = 0; i < 6; ++i)
    g.node_ids.push_back(static_cast<std::uint8_t>(first_id + i));
  g.rpdo_bytes = rpdo_bytes;
  g.tpdo_bytes = 8;
  g.heartbeat_period_ms = 100;
  return g;
}

NodeGroup drives() { return group("drivers.servo.params", "drive", 1, 4); }

NodeGroup encoders() {
  NodeGroup g = group("drivers.encoder.params", "encoder", 11, 0);
  g.tpdo_bytes_reduced = 4;
  g.reduce_with = "map_alarms: false";
  return g;
}

BusSettings bus(const std::string& interface = "can0") {
  BusSettings b;
  b.interface = interface;
  b.master_heartbeat_ms = 100;
  return b;
}

BusUse use(const BusSettings& b, const NodeGroup& g) { return {b, g.owner, g}; }

// The issue's layout: six drives and six encoders on can0 at 1 Mbit/s, 1 ms.
//   6 RPDO 6·79 = 474, SYNC 47, 12 TPDO 12·111 = 1332: 1853 bits; worst 570 + 55 + 1620
//   = 2245. Heartbeats: 12 nodes and the master every 100 ms = 0.13 frames per cycle,
//   0.13·55 = 7.15, worst 0.13·65 = 8.45. Total 1860.15 nominal, 2253.45 worst: 225 %
//   of the 1000 bits a 1 ms cycle holds at 1 Mbit/s.
TEST(BusBudget, SingleBusLayoutOfTheIssue) {
  const auto loads = bus_budget({use(bus(), drives()), use(bus(), encoders())}, 0.001);
  ASSERT_EQ(loads.size(), 1u);
  const BusLoad& l = loads[0];
  EXPECT_NEAR(l.bits_nominal, 1860.15, 1e-9);
  EXPECT_NEAR(l.bits_worst, 2253.45, 1e-9);
  EXPECT_NEAR(l.load_nominal(), 1.86015, 1e-12);
  EXPECT_NEAR(l.load_worst(), 2.25345, 1e-12);
  EXPECT_FALSE(l.fits());
  EXPECT_EQ(load_line(l),
            "can0: 1860 bits per 1000 us cycle (2253 worst case), 225 % of 1000 kbit/s (limit "
            "70 %)");
  // The table's lines: RPDOs, one SYNC, the TPDOs of each driver, the heartbeats.
  ASSERT_EQ(l.frames.size(), 5u);
  EXPECT_EQ(l.frames[0].what, "RPDO (drive)");
  EXPECT_NEAR(l.frames[0].bits_worst, 570, 1e-9);
  EXPECT_EQ(l.frames[1].what, "SYNC");
  EXPECT_NEAR(l.frames[1].bits_nominal, 47, 1e-9);
  EXPECT_EQ(l.frames[3].what, "TPDO (encoder)");
  EXPECT_NEAR(l.frames[3].bits_worst, 810, 1e-9);
  EXPECT_NEAR(l.frames[4].frames_per_cycle, 0.13, 1e-12);
}

// At 250 kbit/s the same cycle holds 250 bits: 2253.45 / 250 = 901 %.
TEST(BusBudget, LowerBitrateScalesTheLoad) {
  BusSettings slow = bus();
  slow.bitrate_bps = 250'000;
  const auto loads = bus_budget({use(slow, drives()), use(slow, encoders())}, 0.001);
  EXPECT_NEAR(loads[0].load_worst(), 2253.45 / 250.0, 1e-12);
  EXPECT_NE(load_line(loads[0]).find("901 % of 250 kbit/s"), std::string::npos);
}

// The shipped template: drives on can0, encoders on can1, 2500 us (see its comments).
//   can0: 6 RPDO 474 / 570, SYNC 47 / 55, 6 TPDO 666 / 810; heartbeats 6 drives + the
//   master every 100 ms = 0.175 frames per 2.5 ms cycle: 9.625 / 11.375. Total 1196.625
//   nominal, 1446.375 worst, of 2500 bits: 57.9 %.
//   can1: SYNC 47 / 55, 6 TPDO 666 / 810, heartbeats 0.175: 9.625 / 11.375. Total
//   722.625 nominal, 876.375 worst: 35.1 %.
TEST(BusBudget, ShippedTemplateSplitsDrivesAndEncoders) {
  const auto loads = bus_budget({use(bus("can0"), drives()), use(bus("can1"), encoders())}, 0.0025);
  ASSERT_EQ(loads.size(), 2u);
  EXPECT_NEAR(loads[0].bits_nominal, 1196.625, 1e-9);
  EXPECT_NEAR(loads[0].bits_worst, 1446.375, 1e-9);
  EXPECT_NEAR(loads[0].load_worst(), 1446.375 / 2500.0, 1e-12);
  EXPECT_NEAR(loads[1].bits_nominal, 722.625, 1e-9);
  EXPECT_NEAR(loads[1].bits_worst, 876.375, 1e-9);
  EXPECT_TRUE(loads[0].fits());
  EXPECT_TRUE(loads[1].fits());
  EXPECT_EQ(load_line(loads[1]),
            "can1: 723 bits per 2500 us cycle (876 worst case), 35 % of 1000 kbit/s (limit "
            "70 %)");
}

// The advice for the single bus, each lever worked out by hand:
//   encoders away: can0 = 1187 + 7·... worst 570 + 55 + 810 + 0.07·65 = 1439.55 → 144 %;
//   can1 = 55 + 810 + 4.55 = 869.55 → 87 %: does not fit.
//   longer period P (ms): 2245 + 8.45·P ≤ 700·P → P ≥ 2245 / 691.55 = 3.2463 ms → 3247 us.
//   bitrate: 2253.45 / 0.7 = 3219 kbit/s: none.
//   TPDOs every n-th SYNC: 625 + 1620/n + 8.45 ≤ 700 → n ≥ 1620/66.55 = 24.3 → 25.
//   encoders away and a longer period: can0 1435 + 4.55·P ≤ 700·P → P ≥ 2.0633 ms: 2064 us.
TEST(BusBudget, AdviceSaysWhatWouldFit) {
  const auto l = bus_budget({use(bus(), drives()), use(bus(), encoders())}, 0.001)[0];
  const auto a = advice(l);
  const auto has = [&](const std::string& s) {
    return std::any_of(a.begin(), a.end(), [&](const std::string& x) { return x == s; });
  };
  EXPECT_TRUE(
      has("the encoders (drivers.encoder.params) on an interface of their own: can0 "
          "144 %, the other 87 %: does not fit"))
      << ::testing::PrintToString(a);
  EXPECT_TRUE(has("loop.period_us: 3247 or more (308 Hz at most): 70 %: fits"))
      << ::testing::PrintToString(a);
  EXPECT_TRUE(
      has("TPDOs every 25th SYNC (transmission type 25; the drivers map type 1 today): "
          "70 %: fits"))
      << ::testing::PrintToString(a);
  EXPECT_TRUE(
      has("no classic CAN bitrate fits: it would take 3219 kbit/s, and classic CAN runs "
          "at 1000 kbit/s at most"))
      << ::testing::PrintToString(a);
  EXPECT_TRUE(
      has("the encoders (drivers.encoder.params) on an interface of their own and "
          "loop.period_us: 2064 or more (484 Hz at most): can0 70 %, the other 42 %: fits"))
      << ::testing::PrintToString(a);
}

TEST(BusBudget, DriversOfOneInterfaceMustAgree) {
  BusSettings other = bus();
  other.bitrate_bps = 500'000;
  EXPECT_THROW((void)bus_budget({use(bus(), drives()), use(other, encoders())}, 0.001),
               std::invalid_argument);
  NodeGroup clash = encoders();
  clash.node_ids[0] = 3;
  try {
    (void)bus_budget({use(bus(), drives()), use(bus(), clash)}, 0.001);
    FAIL() << "a node id on two drivers passed";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("node id 3 on can0"), std::string::npos) << e.what();
  }
}

// The registry's checks read the same parameters as the factories and open nothing
// (no can0 on this machine is needed).
TEST(BusBudget, RegistryChecksGiveTheDriversTraffic) {
  Params sp("drivers.servo.params");
  sp.set("rated_torque_nm", {"1", "1", "1", "1", "1", "1"});
  sp.set("bitrate", "500000");
  Params ep("drivers.encoder.params");
  ep.set("map_alarms", "false");
  ep.set("bitrate", "500000");
  DriverContext ctx;
  const DriverCheck s = check_driver(DriverKind::kServo, "cia402", sp, ctx);
  const DriverCheck e = check_driver(DriverKind::kEncoder, "cia406", ep, ctx);
  ASSERT_EQ(s.can.size(), 1u);
  ASSERT_EQ(e.can.size(), 1u);
  EXPECT_EQ(s.can[0].bus.bitrate_bps, 500'000u);
  EXPECT_EQ(s.can[0].nodes.rpdo_bytes, 4);
  EXPECT_EQ(s.can[0].nodes.tpdo_bytes, 8);
  EXPECT_EQ(e.can[0].nodes.tpdo_bytes, 4);  // position only
  EXPECT_EQ(e.can[0].nodes.node_ids.front(), 11);
  EXPECT_EQ(e.can[0].nodes.guard_time_ms, 100)
      << "an encoder may be guarded: the default guard time";
  EXPECT_EQ(s.can[0].nodes.guard_time_ms, 0) << "the drives are never guarded";
  EXPECT_TRUE(sp.unused().size() == 2);  // the caller's params are left unread
  sp.set("bitrat", "1");
  EXPECT_THROW((void)check_driver(DriverKind::kServo, "cia402", sp, ctx), ParamError);
  Params bad("drivers.encoder.params");
  bad.set("bitrate", "2000000");
  EXPECT_THROW((void)check_driver(DriverKind::kEncoder, "cia406", bad, ctx), ParamError);
}

// The servo's per-axis interfaces: one bus use per interface with the drives on it, and
// the template's 1 kHz layout of three buses of two drives each within the limit.
TEST(BusBudget, PerAxisInterfacesGiveEachBusItsOwnDrives) {
  Params sp("drivers.servo.params");
  sp.set("interface", {"can0", "can0", "can1", "can1", "can2", "can2"});
  DriverContext ctx;
  ctx.period_s = 0.001;
  const DriverCheck s = check_driver(DriverKind::kServo, "cia402", sp, ctx);
  ASSERT_EQ(s.can.size(), 3u);
  const std::vector<std::pair<std::string, std::vector<std::uint8_t>>> expected = {
      {"can0", {1, 2}}, {"can1", {3, 4}}, {"can2", {5, 6}}};
  for (std::size_t b = 0; b < 3; ++b) {
    EXPECT_EQ(s.can[b].bus.interface, expected[b].first);
    EXPECT_EQ(s.can[b].nodes.node_ids, expected[b].second);
  }
  const auto loads = bus_budget(s.can, 0.001);
  ASSERT_EQ(loads.size(), 3u);
  for (const BusLoad& l : loads) {
    EXPECT_TRUE(l.fits()) << load_line(l);
    EXPECT_NEAR(l.load_worst(), 0.523, 0.001) << load_line(l);
  }
  // All six on one: 144 %, over. Three on each of two: 75 %, over too.
  Params one("drivers.servo.params");
  const auto all = bus_budget(check_driver(DriverKind::kServo, "cia402", one, ctx).can, 0.001);
  ASSERT_EQ(all.size(), 1u);
  EXPECT_FALSE(all[0].fits());
  Params two("drivers.servo.params");
  two.set("interface", {"can0", "can0", "can0", "can1", "can1", "can1"});
  for (const BusLoad& l :
       bus_budget(check_driver(DriverKind::kServo, "cia402", two, ctx).can, 0.001))
    EXPECT_FALSE(l.fits()) << load_line(l);
  // One name per axis or one for all: four names are refused, naming the key.
  Params four("drivers.servo.params");
  four.set("interface", {"can0", "can0", "can1", "can1"});
  try {
    (void)check_driver(DriverKind::kServo, "cia402", four, ctx);
    FAIL() << "four interfaces for six axes passed";
  } catch (const ParamError& e) {
    EXPECT_NE(std::string(e.what()).find("drivers.servo.params.interface"), std::string::npos)
        << e.what();
  }
}

// The cia402 encoder is the cia402 servo's drives' positions: without that servo (checked
// first, as config::check_drivers does) it is refused; it has no bus of its own.
TEST(BusBudget, TheDrivesPositionEncoderNeedsTheCia402ServoAndHasNoBus) {
  DriverContext alone;
  try {
    (void)check_driver(DriverKind::kEncoder, "cia402", Params("drivers.encoder.params"), alone);
    FAIL() << "the cia402 encoder without the cia402 servo passed";
  } catch (const ParamError& e) {
    EXPECT_NE(std::string(e.what()).find("drivers.servo must be the cia402"), std::string::npos)
        << e.what();
  }
  DriverContext ctx;
  (void)check_driver(DriverKind::kServo, "cia402", Params("drivers.servo.params"), ctx);
  const DriverCheck e =
      check_driver(DriverKind::kEncoder, "cia402", Params("drivers.encoder.params"), ctx);
  EXPECT_TRUE(e.can.empty());
  Params extra("drivers.encoder.params");
  extra.set("interface", "can1");
  EXPECT_THROW((void)check_driver(DriverKind::kEncoder, "cia402", extra, ctx), ParamError);
}

// Node guarding instead of the heartbeat: per guard time the master's remote request
// (no data on the wire: 47 / 55 bits) and the 1-byte answer (55 / 65). Six encoders
// guarded every 100 ms at 1 ms: 0.06 requests 2.82 / 3.3 and 0.06 answers 3.3 / 3.9,
// in place of their 0.06 heartbeats 3.3 / 3.9 (the master's 0.01 heartbeats stay).
TEST(BusBudget, GuardedNodesCountTheRequestAndTheAnswerInPlaceOfTheirHeartbeat) {
  NodeGroup g = encoders();
  g.guard_time_ms = 100;
  const BusLoad l = bus_load(bus("can1"), {g}, 0.001);
  const auto line = [&](const std::string& what) {
    const auto it = std::find_if(l.frames.begin(), l.frames.end(),
                                 [&](const FrameCount& f) { return f.what == what; });
    return it == l.frames.end() ? FrameCount{} : *it;
  };
  const FrameCount req = line("guarding requests (encoder)");
  const FrameCount ans = line("guarding answers (encoder)");
  EXPECT_NEAR(req.frames_per_cycle, 0.06, 1e-12);
  EXPECT_EQ(req.dlc, 0);
  EXPECT_NEAR(req.bits_nominal, 0.06 * 47, 1e-9);
  EXPECT_NEAR(req.bits_worst, 0.06 * 55, 1e-9);
  EXPECT_NEAR(ans.frames_per_cycle, 0.06, 1e-12);
  EXPECT_NEAR(ans.bits_worst, 0.06 * 65, 1e-9);
  EXPECT_NEAR(line("heartbeats").frames_per_cycle, 0.01, 1e-12) << "the master's only";
  const BusLoad beating = bus_load(bus("can1"), {encoders()}, 0.001);
  EXPECT_NEAR(l.bits_worst - beating.bits_worst, 0.06 * 55, 1e-9) << "the requests are the extra";
  // Guarded ten times less often than they beat, the heartbeats are the dearer: counted.
  g.guard_time_ms = 1000;
  const BusLoad rare = bus_load(bus("can1"), {g}, 0.001);
  EXPECT_NEAR(rare.bits_worst, beating.bits_worst, 1e-9);
}

}  // namespace
}  // namespace rtms::drivers::can
