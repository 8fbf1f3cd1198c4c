// The golden test: a session of the fake rig — start-up (identity, PDO set-up, the
// cycle and fault reactions), enable, motion, a drive fault and its reset, a lost TPDO,
// an encoder warning read by SDO, a drive's warning EMCY during motion — was recorded as the master
// saw it (tests/data/can_session.log, candump format) together with every cycle's decoded results
// (tests/data/can_session_decoded.csv). The log replays through fresh drivers in lock-step with
// identical decoded results and identical frames sent, and the live session still records exactly
// that log.
//
// To re-record after an intended change of behaviour:
//   RTMS_UPDATE_GOLDEN=1 build/tests/drivers_tests --gtest_filter='CanGolden.*'

#include <gtest/gtest.h>

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/can/candump.hpp"
#include "rtms/drivers/can/replay.hpp"
#include "rtms/registry/registry.hpp"

namespace rtms::drivers::testing {
namespace {

const std::string kLogPath = std::string(RTMS_SOURCE_DIR) + "/tests/data/can_session.log";
const std::string kDecodedPath =
    std::string(RTMS_SOURCE_DIR) + "/tests/data/can_session_decoded.csv";
// The start-up (identity, the PDOs and the unused ones switched off, the cycle, the fault
// reactions and the reactions to a dead master: ≈ 140 cycles) runs before kStart; the encoders'
// alarms and warnings come by SDO, one read of each every 100 ms, so the session runs on 140 cycles
// past the warning.
constexpr int kStart = 150;
constexpr int kCycles = kStart + 320;

// What the master does, cycle by cycle: the same in the live session and the replay.
JointVec torque_at(int k) {
  JointVec t;
  for (int i = 0; i < 6; ++i)
    t[i] = 0.032 * static_cast<double>((k * 7 + 13 * i) % 200 - 100);  // ±100 ‰
  return t;
}
void master_actions(int k, Servo& servo) {
  if (k == kStart + 80 || k == kStart + 140) servo.enable();
  if (k == kStart + 130) servo.reset_fault();
}
// What the devices do besides answering: live only — the log carries their effect.
void device_actions(int k, CanRig& rig) {
  if (k == kStart + 120) rig.drive(2).inject_fault(0x2310);
  if (k == kStart + 170) rig.drive(4).drop_tpdos(1);
  if (k == kStart + 180) rig.encoder_device(1).set_warnings(0x0004);
  if (k == kStart + 190) rig.drive(0).send_warning_emcy(0x4310);  // during motion: no fault
}

std::string decoded_header() {
  std::string h = "cycle,command,read,enabled,enabling,fault,fault_axes,fault_code";
  for (int i = 1; i <= 6; ++i) {
    const std::string a = "a" + std::to_string(i) + "_";
    h += "," + a + "phase," + a + "statusword," + a + "position_counts," + a + "torque_permille," +
         a + "fault," + a + "q_rad";
  }
  for (int i = 1; i <= 6; ++i) {
    const std::string e = "e" + std::to_string(i) + "_";
    h += "," + e + "health," + e + "raw," + e + "warnings," + e + "q_rad";
  }
  return h + "\n";
}

std::string decoded_line(int k, IoStatus command, IoStatus read, const canopen::Cia402Servo& servo,
                         const canopen::Cia406Encoder& enc) {
  char buf[256];
  const ServoStatus s = servo.status();
  std::snprintf(buf, sizeof buf, "%d,%d,%d,%d,%d,%d,%u,%u", k, static_cast<int>(command),
                static_cast<int>(read), s.enabled, s.enabling, s.fault, s.fault_axes, s.fault_code);
  std::string line = buf;
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    const auto& a = servo.axis(i);
    std::snprintf(buf, sizeof buf, ",%d,%u,%" PRId32 ",%d,%d,%.17g", static_cast<int>(a.phase),
                  a.statusword, a.position_counts, a.torque_actual_permille,
                  static_cast<int>(a.fault), a.q_rad);
    line += buf;
  }
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    const auto& e = enc.encoder(i);
    std::snprintf(buf, sizeof buf, ",%d,%u,%u,%.17g", static_cast<int>(e.health), e.raw, e.warnings,
                  e.q_rad);
    line += buf;
  }
  return line + "\n";
}

struct Recorded {
  std::string log;
  std::string decoded;
};

Recorded live_session() {
  CanRig rig;
  std::ostringstream log;
  rig.record_to(log);
  std::string decoded = decoded_header();
  for (int k = 0; k < kCycles; ++k) {
    master_actions(k, rig.servo());
    rig.cycle(torque_at(k));
    decoded += decoded_line(k, rig.command_status(), rig.read_status(), rig.servo(), rig.encoder());
    device_actions(k, rig);
  }
  return {log.str(), decoded};
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Compares line by line so that a difference names its cycle.
void expect_golden(const std::string& decoded) {
  const std::string golden = read_file(kDecodedPath);
  ASSERT_FALSE(golden.empty()) << kDecodedPath << " is missing";
  std::istringstream got(decoded), want(golden);
  std::string g, w;
  int line = 0;
  while (std::getline(want, w)) {
    ASSERT_TRUE(std::getline(got, g)) << "the replay ended early at line " << line;
    ASSERT_EQ(g, w) << "decoded results differ at line " << line;
    ++line;
  }
  EXPECT_FALSE(std::getline(got, g)) << "the replay decoded more cycles than the golden file";
}

// Whether some row of a decoded CSV has `value` in column `name`.
bool column_ever(const std::string& csv, const std::string& name, const std::string& value) {
  std::istringstream in(csv);
  std::string line;
  const auto cells = [](const std::string& l) {
    std::vector<std::string> out;
    std::stringstream ss(l);
    for (std::string c; std::getline(ss, c, ',');) out.push_back(c);
    return out;
  };
  if (!std::getline(in, line)) return false;
  const auto header = cells(line);
  const auto it = std::find(header.begin(), header.end(), name);
  if (it == header.end()) return false;
  const auto col = static_cast<std::size_t>(it - header.begin());
  while (std::getline(in, line)) {
    const auto row = cells(line);
    if (col < row.size() && row[col] == value) return true;
  }
  return false;
}

bool update_requested() { return std::getenv("RTMS_UPDATE_GOLDEN") != nullptr; }

bool own_frame(const can::CanFrame& f, const void*) { return canopen::sent_by_master(f, 127); }

TEST(CanGolden, TheLiveSessionStillRecordsTheCommittedLog) {
  const Recorded r = live_session();
  if (update_requested()) {
    std::ofstream(kLogPath) << r.log;
    std::ofstream(kDecodedPath) << r.decoded;
    GTEST_SKIP() << "re-recorded " << kLogPath << " and " << kDecodedPath;
  }
  // The session itself exercises what the golden test is about.
  EXPECT_NE(r.decoded.find(",1,4,8976,"), std::string::npos) << "the axis-3 fault (0x2310)";
  EXPECT_TRUE(column_ever(r.decoded, "e2_warnings", "4")) << "the encoder warning, read by SDO";
  const std::string log = read_file(kLogPath);
  ASSERT_FALSE(log.empty()) << kLogPath << " is missing";
  EXPECT_TRUE(r.log == log) << "the live session no longer records " << kLogPath
                            << " (re-record with RTMS_UPDATE_GOLDEN=1 if the change is intended)";
  EXPECT_TRUE(r.decoded == read_file(kDecodedPath)) << kDecodedPath;
}

TEST(CanGolden, TheCommittedLogReplaysWithIdenticalDecodedResults) {
  const auto records = can::read_candump_file(kLogPath);
  ASSERT_GT(records.size(), 1000U);
  rt::VirtualClock clock(kRigStartNs);
  auto transport = std::make_unique<can::ReplayTransport>(
      records, clock, 0, can::OwnFrames{own_frame, nullptr}, "can0");
  can::ReplayTransport& replay = *transport;
  auto bus =
      std::make_shared<canopen::CanopenBus>(std::move(transport), clock, canopen::BusConfig{});
  canopen::Cia406Encoder encoder(bus, rig_encoder_config());
  canopen::Cia402Servo servo(bus, rig_servo_config());
  std::string decoded = decoded_header();
  JointReading reading;
  for (int k = 0; k < kCycles; ++k) {
    clock.advance_to_ns(kRigStartNs + k * kRigPeriodNs);
    master_actions(k, servo);
    const IoStatus read = encoder.read(reading);
    const IoStatus command = servo.command(torque_at(k));
    decoded += decoded_line(k, command, read, servo, encoder);
  }
  expect_golden(decoded);
  EXPECT_EQ(replay.sends_mismatched(), 0U)
      << "first mismatch at log record " << replay.first_mismatch().record_index << ": expected "
      << can::format_frame(replay.first_mismatch().expected) << ", sent "
      << can::format_frame(replay.first_mismatch().actual);
  EXPECT_GT(replay.sends_matched(), 1000U);
  EXPECT_EQ(replay.own_frames_left(), 0U) << "the driver sent fewer frames than the log has";
  EXPECT_TRUE(replay.finished());
}

TEST(CanGolden, TheLogReplaysThroughTheRegistryWithTransportReplay) {
  // What a user does to replay a rig's log through the executive: transport: replay.
  rt::VirtualClock clock(kRigStartNs);
  DriverContext ctx;
  std::shared_ptr<rt::Clock> shared_clock(&clock, [](rt::Clock*) {});
  ctx.shared<rt::Clock>(canopen::kClockContextKey, [&] { return shared_clock; });
  const auto replay_params = [&](Params p) {
    p.set("transport", "replay");
    p.set("replay_log", kLogPath);
    p.set("direction", {"1", "-1", "1", "-1", "1", "-1"});
    return p;
  };
  Params ep = replay_params(Params("drivers.encoder.params"));
  Params sp = replay_params(Params("drivers.servo.params"));
  sp.set("rated_torque_nm", {"0.64", "0.64", "0.64", "0.64", "0.64", "0.64"});
  sp.set("gear_ratio", {"50", "50", "50", "50", "50", "50"});
  auto encoder = open_encoder("cia406", ep, ctx);
  auto servo = open_servo("cia402", sp, ctx);
  EXPECT_TRUE(ep.unused().empty() && sp.unused().empty());
  const auto& cia402 = dynamic_cast<const canopen::Cia402Servo&>(*servo);
  const auto& cia406 = dynamic_cast<const canopen::Cia406Encoder&>(*encoder);
  std::string decoded = decoded_header();
  JointReading reading;
  for (int k = 0; k < kCycles; ++k) {
    clock.advance_to_ns(kRigStartNs + k * kRigPeriodNs);
    master_actions(k, *servo);
    const IoStatus read = encoder->read(reading);
    const IoStatus command = servo->command(torque_at(k));
    decoded += decoded_line(k, command, read, cia402, cia406);
  }
  expect_golden(decoded);
  const auto& replay = dynamic_cast<const can::ReplayTransport&>(cia402.bus().transport());
  EXPECT_EQ(replay.sends_mismatched(), 0U);
  EXPECT_TRUE(replay.finished());
}

}  // namespace
}  // namespace rtms::drivers::testing
