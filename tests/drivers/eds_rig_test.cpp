// Real devices' dictionaries: the virtual rig with its drives or its encoders built from each
// EDS in tests/data/eds (the vendors' files, and the encoder dictionaries transcribed from
// vendors' manuals — that directory's README says which is which), the rig template's
// drivers against them, 5 s of virtual time each. Each row of the table in
// docs/can-canopen.md ("Real devices' dictionaries") is a row here: either the drives (or
// encoders) start and follow — the arm tracks a moving target through them — or the
// start-up refuses, and the refusal line names the object the table says.
//
// The other half of the rig stays the simulated model without an EDS, so a row shows one
// file's effect. Also here: the simulated node's dictionary rules themselves (objects,
// sizes, access, limits, mapping flags, PDOs) against one real file.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <memory>
#include <numbers>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/canopen/cia406.hpp"
#include "rtms/drivers/canopen/device_setup.hpp"
#include "rtms/drivers/canopen/eds.hpp"
#include "rtms/drivers/canopen/sdo.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/sim/inproc_bus.hpp"
#include "rtms/sim/sim_arm.hpp"
#include "rtms/sim/sim_cia402.hpp"
#include "rtms/sim/sim_cia406.hpp"
#include "rtms/sim/virtual_bus.hpp"
#include "rtms/sim/virtual_rig.hpp"

#ifndef RTMS_SOURCE_DIR
#error "RTMS_SOURCE_DIR must name the source tree (for tests/data/eds and config/hp3j.xml)"
#endif

namespace rtms::drivers::testing {
namespace {

using canopen::EdsDevice;
namespace sdo = canopen::sdo;
using detail::SimDefault;
using detail::SimEdsOverrides;

constexpr std::int64_t kStartNs = 1'000'000'000;
constexpr std::int64_t kPeriodNs = 2500 * rt::kNsPerUs;  // the two-channel layout's loop
constexpr double kRunS = 5.0;

std::string eds_path(const std::string& file) {
  return std::string(RTMS_SOURCE_DIR) + "/tests/data/eds/" + file;
}

std::shared_ptr<const EdsDevice> load(const std::string& file) {
  return std::make_shared<const EdsDevice>(canopen::read_eds(eds_path(file)));
}

// The rig template's drives (config/hp3j-canopen.yaml), on the two-channel layout of
// config/hp3j-canopen-2ch.yaml: the drives on can0, the encoders on can1.
canopen::Cia402Config template_servo() {
  canopen::Cia402Config c;
  const double rated[] = {1.27, 1.27, 0.64, 0.16, 0.16, 0.16};
  const double gear[] = {100, 100, 80, 60, 60, 30};
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    c.scale[i].rated_torque_nm = rated[i];
    c.scale[i].gear_ratio = gear[i];
    c.scale[i].counts_per_rev = 131072;
  }
  c.cycle_period_us = 2500;
  return c;
}

canopen::Cia406Config template_encoders() {
  canopen::Cia406Config c;
  for (auto& s : c.scale) s.counts_per_rev = 262144;
  return c;
}

/// What one EDS row does to the rig, and what a row expects of it.
struct Row {
  std::string name;           ///< the test's name
  std::string drive_eds;      ///< empty: the simulated model's dictionary
  std::string encoder_eds;    ///< empty: likewise
  SimEdsOverrides overrides;  ///< what the device reports where its file gives no value
  /// The config's encoder scale, where the row's config is not the template's (0: keep).
  double encoder_counts_per_rev = 0;
  std::uint64_t encoder_range_counts = 0;
  /// The row's change to the template's drive config (the fix a refusal names), if any.
  std::function<void(canopen::Cia402Config&)> servo_change;
  bool follows = true;
  /// A row whose drives follow: the mode every axis runs in (0: an encoder row).
  std::int8_t mode = 0;
  /// A refusal: the start-up failure line of the first node contains each of these.
  std::vector<std::string> refusal;
};

// The arm's hold: a PD on the encoders' reading around a target that moves.
JointVec hold(const JointReading& r, const JointVec& target) {
  const JointVec kp = (JointVec() << 400, 800, 400, 60, 40, 20).finished();
  JointVec u;
  for (int i = 0; i < 6; ++i) u[i] = kp[i] * (target[i] - r.q_rad[i]);
  return u;
}

/// The virtual rig of the template, by hand (the registry's factories do the same from a
/// config; the config's `eds` key is the factories' part): drives on can0, encoders on
/// can1, both on the MuJoCo arm, cycled on a virtual clock as the rt loop cycles them.
class EdsRig {
 public:
  explicit EdsRig(const Row& row) : clock_(kStartNs) {
    canopen::Cia402Config sc = template_servo();
    canopen::Cia406Config ec = template_encoders();
    if (!row.drive_eds.empty()) sc.eds.fill(load(row.drive_eds));
    if (row.servo_change) row.servo_change(sc);
    if (!row.encoder_eds.empty()) ec.eds.fill(load(row.encoder_eds));
    for (auto& s : ec.scale) {
      if (row.encoder_counts_per_rev > 0) s.counts_per_rev = row.encoder_counts_per_rev;
      if (row.encoder_range_counts > 0) s.range_counts = row.encoder_range_counts;
    }
    SimArmConfig ac;
    ac.model_path = std::string(RTMS_SOURCE_DIR) + "/config/hp3j.xml";
    ac.timestep_s = rt::ns_to_s(kPeriodNs);
    ac.initial_q_rad = (JointVec() << 0, 30, 20, 0, -50, 0).finished() * std::numbers::pi / 180;
    arm_ = std::make_shared<SimArm>(ac);
    drives_bus_ = make_bus("can0");
    encoders_bus_ = make_bus("can1");
    stepper_ = detail::add_virtual_drives(*drives_bus_, arm_, sc, {}, {}, row.overrides);
    detail::add_virtual_encoders(*encoders_bus_, arm_, ec, row.overrides);
    // A start-up planned from an EDS may refuse before any bus traffic: the driver's
    // constructor throws, naming the node, the object and the fix (the config error a
    // rig's start-up reports).
    try {
      servo_ = std::make_unique<canopen::Cia402Servo>(master(drives_bus_), sc);
      encoder_ = std::make_unique<canopen::Cia406Encoder>(master(encoders_bus_), ec);
    } catch (const std::exception& e) {
      refused_at_construction_ = e.what();
    }
  }
  /// The constructor's refusal ("" if the drivers were made).
  [[nodiscard]] const std::string& refused_at_construction() const {
    return refused_at_construction_;
  }

  void cycle(rt::AllocGuard* guard = nullptr) {
    clock_.advance_to_ns(kStartNs + cycles_ * kPeriodNs);
    if (guard) guard->arm();
    encoder_->cycle_start();
    servo_->cycle_start();
    const IoStatus s = encoder_->read(reading_);
    if (have_target_) target_ += target_rad_s_ * rt::ns_to_s(kPeriodNs);
    servo_->command(have_target_ ? hold(reading_, target_) : JointVec::Zero());
    if (guard) guard->disarm();
    if (s == IoStatus::kOk && !have_target_) {
      target_ = reading_.q_rad;
      have_target_ = true;
    }
    ++cycles_;
  }
  [[nodiscard]] double seconds() const { return rt::ns_to_s(cycles_ * kPeriodNs); }
  canopen::Cia402Servo& servo() { return *servo_; }
  canopen::Cia406Encoder& encoder() { return *encoder_; }
  const JointReading& reading() const { return reading_; }
  const JointVec& target() const { return target_; }
  const SimArm& arm() const { return *arm_; }
  void move_target(const JointVec& rad_s) { target_rad_s_ = rad_s; }

 private:
  std::shared_ptr<can::VirtualBus> make_bus(const std::string& interface) {
    can::VirtualBusConfig vc;
    vc.interface = interface;
    vc.cycle_ns = kPeriodNs;
    return std::make_shared<can::VirtualBus>(clock_, vc);
  }
  std::shared_ptr<canopen::CanopenBus> master(const std::shared_ptr<can::VirtualBus>& rig) {
    return std::make_shared<canopen::CanopenBus>(can::VirtualBus::master_transport(rig), clock_,
                                                 canopen::BusConfig{});
  }

  rt::VirtualClock clock_;
  std::shared_ptr<SimArm> arm_;
  std::shared_ptr<can::VirtualBus> drives_bus_, encoders_bus_;
  std::shared_ptr<detail::ArmStepper> stepper_;
  std::unique_ptr<canopen::Cia402Servo> servo_;
  std::unique_ptr<canopen::Cia406Encoder> encoder_;
  JointReading reading_{};
  JointVec target_ = JointVec::Zero();
  JointVec target_rad_s_ = JointVec::Zero();
  bool have_target_ = false;
  std::int64_t cycles_ = 0;
  std::string refused_at_construction_;
};

std::string failure_line(const canopen::NodeStartup& st) {
  LogLine line;
  canopen::describe_startup_failure(line, st);
  return std::string(line.text());
}

const std::vector<Row>& rows();

// gtest prints a failing row by its name, not its bytes.
void PrintTo(const Row& r, std::ostream* os) { *os << r.name; }

class EdsTable : public ::testing::TestWithParam<Row> {};

// A row that follows: all six axes enabled and following within 1 s; then joint 1's target
// moves at 0.2 rad/s (joints 2–6 hold) to the end of the 5 s; every encoder reading tracks it.
void expect_follows(EdsRig& rig, const Row& row) {
  while (rig.seconds() < 1.0 && !rig.servo().started()) rig.cycle();
  for (std::size_t i = 0; i < 6; ++i)
    if (!rig.servo().startup(i).done())
      ADD_FAILURE() << "axis " << i + 1 << ": " << failure_line(rig.servo().startup(i));
  ASSERT_TRUE(rig.servo().started()) << failure_line(rig.servo().startup(0));
  while (rig.seconds() < 1.0 && !rig.encoder().encoder(0).running) rig.cycle();
  ASSERT_TRUE(rig.encoder().encoder(0).running) << failure_line(rig.encoder().startup(0));
  rig.servo().enable();
  while (rig.seconds() < 1.5) rig.cycle();
  ASSERT_TRUE(rig.servo().status().enabled);
  for (std::size_t i = 0; row.mode != 0 && i < canopen::kAxes; ++i)
    EXPECT_EQ(rig.servo().axis(i).mode, row.mode) << "axis " << i + 1;
  const JointVec start = rig.reading().q_rad;
  rig.move_target((JointVec() << 0.2, 0, 0, 0, 0, 0).finished());
  double worst_rad = 0;
  rt::AllocGuard guard;
  while (rig.seconds() < kRunS) {
    rig.cycle(&guard);
    if (rig.seconds() > 2.5)  // past the PD's transient after the target starts moving
      worst_rad = std::max(worst_rad, (rig.reading().q_rad - rig.target()).cwiseAbs().maxCoeff());
  }
  EXPECT_TRUE(rig.servo().status().enabled);
  EXPECT_EQ(guard.counts().total(), 0U) << "heap calls in the master's cycle";
  const double moved_rad = rig.reading().q_rad[0] - start[0];
  EXPECT_NEAR(moved_rad, 0.2 * (kRunS - 1.5), 0.1) << "joint 1 did not follow its target";
  EXPECT_LT(worst_rad, 0.05) << "tracking error";
  // The encoders read the arm: the simulated joint is where the encoder says it is.
  EXPECT_NEAR(rig.arm().q_rad()[0], rig.reading().q_rad[0], 1e-3);
  std::printf("  follows (%s): joint 1 moved %.3f rad, worst tracking error %.4f rad\n",
              canopen::describe(rig.servo().plan(0)).c_str(), moved_rad, worst_rad);
}

// A row that refuses: within the 5 s the first node's start-up fails (it then retries, and
// fails again, as a rig's does), nothing starts, and the failure line names the row's object.
void expect_refuses(EdsRig& rig, const Row& row, bool drives) {
  if (!rig.refused_at_construction().empty()) {
    for (const std::string& s : row.refusal)
      EXPECT_NE(rig.refused_at_construction().find(s), std::string::npos)
          << rig.refused_at_construction();
    std::printf("  refuses before the bus opens: %s\n", rig.refused_at_construction().c_str());
    return;
  }
  std::string line;
  while (rig.seconds() < kRunS) {
    rig.cycle();
    const canopen::NodeStartup& st = drives ? rig.servo().startup(0) : rig.encoder().startup(0);
    if (line.empty() && st.error() != canopen::StartupError::kNone) line = failure_line(st);
    ASSERT_FALSE(st.done()) << "started at " << rig.seconds() << " s";
  }
  ASSERT_FALSE(line.empty()) << "no start-up failure in " << kRunS << " s";
  if (drives)
    EXPECT_FALSE(rig.servo().status().enabled);
  else
    EXPECT_FALSE(rig.encoder().encoder(0).running);
  for (const std::string& s : row.refusal) EXPECT_NE(line.find(s), std::string::npos) << line;
  std::printf("  refuses: %s\n", line.c_str());
}

TEST_P(EdsTable, RunsTheRigTemplateFiveSeconds) {
  const Row& row = GetParam();
  EdsRig rig(row);
  if (row.follows) {
    ASSERT_EQ(rig.refused_at_construction(), "");
    expect_follows(rig, row);
  } else {
    expect_refuses(rig, row, !row.drive_eds.empty());
  }
}

// Every file in tests/data/eds has its row (a file added without one fails here).
TEST(EdsTableRows, EveryFileHasARow) {
  std::set<std::string> covered;
  for (const Row& r : rows()) {
    if (!r.drive_eds.empty()) covered.insert(r.drive_eds);
    if (!r.encoder_eds.empty()) covered.insert(r.encoder_eds);
  }
  for (const auto& f : std::filesystem::directory_iterator(eds_path(""))) {
    const std::string name = f.path().filename().string();
    const std::string ext = f.path().extension().string();
    if (ext == ".eds" || ext == ".dcf") {
      EXPECT_TRUE(covered.count(name)) << name << " has no row";
    }
  }
}

// Each axis's 0x6076 written from the config (mN·m), as a config's sdo_writes for Elmo do.
void write_rated_torque(canopen::Cia402Config& c) {
  for (std::size_t i = 0; i < canopen::kAxes; ++i)
    c.sdo_writes.push_back(
        {0x6076, 0, 4, static_cast<std::uint32_t>(std::lround(c.scale[i].rated_torque_nm * 1000)),
         1U << i});
}

constexpr std::int8_t od402_cst = canopen::od402::kModeCyclicSyncTorque;
constexpr std::int8_t od402_pt = 4;  // profile torque

Row drive_row(std::string name, std::string file, std::vector<std::string> refusal,
              std::function<void(canopen::Cia402Config&)> change = {}, std::int8_t mode = 0) {
  Row r;
  r.mode = mode;
  r.name = std::move(name);
  r.drive_eds = std::move(file);
  r.follows = refusal.empty();
  r.refusal = std::move(refusal);
  r.servo_change = std::move(change);
  return r;
}

Row encoder_row(std::string name, std::string file, std::vector<std::string> refusal,
                double counts_per_rev = 0, std::uint64_t range_counts = 0) {
  Row r;
  r.name = std::move(name);
  r.encoder_eds = std::move(file);
  r.follows = refusal.empty();
  r.refusal = std::move(refusal);
  r.encoder_counts_per_rev = counts_per_rev;
  r.encoder_range_counts = range_counts;
  return r;
}

// The rows of docs/can-canopen.md's table, in its order: the template against the file,
// then the template with the fix the refusal names, until the rig starts or no config can.
const std::vector<Row>& rows() {
  static const std::vector<Row> table = [] {
    const auto no_consumer = [](canopen::Cia402Config& c) { c.drive_master_timeout_ms = 0; };
    std::vector<Row> t;
    t.push_back(drive_row("Copley", "copley-accelnet.eds", {"0x1016:01"}));
    t.push_back(drive_row("CopleyWithoutHeartbeatConsumer", "copley-accelnet.eds", {}, no_consumer,
                          od402_cst));
    t.push_back(drive_row("Epos4", "maxon-epos4-50-15.dcf", {"0x6076:00", "1270", "512871"}));
    // 0x6072, 0x605A and 0x1006 are optional (logged: the drive's own setting acts).
    // maxon's EPOS4 keeps 0x6076 in µN·m (4760 mA × 107.746 mN·m/A = 512871 µN·m), not
    // CiA 402's mN·m: rated_torque_unit: uNm and the motor's own rated torque.
    const auto epos4_rated = [](canopen::Cia402Config& c) {
      c.rated_torque_units_per_nm = 1e6;
      for (auto& a : c.scale) a.rated_torque_nm = 0.512871;
    };
    t.push_back(
        drive_row("Epos4InMicroNewtonMetres", "maxon-epos4-50-15.dcf", {"0x6087:00"}, epos4_rated));
    t.push_back(drive_row(
        "Epos4WithoutTorqueSlope", "maxon-epos4-50-15.dcf", {},
        [epos4_rated](canopen::Cia402Config& c) {
          epos4_rated(c);
          c.torque_slope_permille_s = 0;
        },
        od402_cst));
    t.push_back(drive_row("ZeroErr", "zeroerr-edriver-v1.5.eds", {"0x6085:00", "too high"}));
    t.push_back(drive_row(
        "ZeroErrWithItsOwnQuickStopDeceleration", "zeroerr-edriver-v1.5.eds", {},
        [](canopen::Cia402Config& c) {
          for (auto& d : c.quick_stop_decel_rad_s2) d = 0;
        },
        od402_cst));
    t.push_back(drive_row("Elmo", "elmo-gold.eds", {"0x6076:00", "found 0"}));
    // The fix: sdo_writes set 0x6076 (they run before its check). Then the file leaves
    // 0x6502 to the device, and the simulated drive reports 0 there: no mode.
    t.push_back(drive_row("ElmoWithRatedTorqueWritten", "elmo-gold.eds",
                          {"0x6502:00", "0x00000000"},
                          [](canopen::Cia402Config& c) { write_rated_torque(c); }));
    // What the Gold reports in 0x6502 its file leaves to the device. Elmo's SimplIQ CANopen
    // DSP 402 guide (MAN-CAN402IG 1.2, §5.3) lists HM, PP, IP, PV and profile torque: 0x6D.
    // The Gold's file lets 0x6060 go up to 10, so a Gold that offers CST too is the other row.
    // Elmo's file limits 0x1016:01 to 0…65535: no room for the master's node id in bits
    // 16–23, so the drive refuses every consumer entry (0x06090031) as its file says.
    for (const auto& [name, modes] : {std::pair{"ElmoReportingProfileTorque", 0x0000'006DU},
                                      std::pair{"ElmoReportingCst", 0x0000'026DU}}) {
      Row r = drive_row(name, "elmo-gold.eds", {"0x1016:01", "0x06090031"},
                        [](canopen::Cia402Config& c) { write_rated_torque(c); });
      r.overrides.drives.push_back({0x6502, 0, modes});
      t.push_back(r);
    }
    for (const auto& [name, modes, mode] :
         {std::tuple{"ElmoProfileTorqueWithoutHeartbeatConsumer", 0x0000'006DU, od402_pt},
          std::tuple{"ElmoCstWithoutHeartbeatConsumer", 0x0000'026DU, od402_cst}}) {
      Row r = drive_row(
          name, "elmo-gold.eds", {},
          [](canopen::Cia402Config& c) {
            write_rated_torque(c);
            c.drive_master_timeout_ms = 0;
          },
          mode);
      r.overrides.drives.push_back({0x6502, 0, modes});
      t.push_back(r);
    }
    // Refused before the bus opens: the plan from the file has no torque mode, or no 0x6071.
    t.push_back(drive_row("Technosoft", "technosoft-ipos-v1.04.eds",
                          {"0x6502", "0x001F0065", "neither cyclic synchronous torque"}));
    t.push_back(drive_row("Epos2", "maxon-epos2-347717.eds", {"0x6071", "not in its EDS"}));
    t.push_back(drive_row("KollmorgenRgm", "kollmorgen-rgm-v2.eds", {"0x1600:00", "0x6071:00"}));
    t.push_back(encoder_row("Cia406GenericProfile", "cia406-generic-profile.eds",
                            {"0x1000:00", "found 0"}));
    // It ships scaling off (0x6000 = 0): counts_per_rev is checked against its native 0x6501.
    t.push_back(encoder_row("PepperlFuchs", "pepperl-fuchs-absolute-rotary-encoder-2017-04.eds",
                            {"0x6501:00", "0x00002000"}));
    t.push_back(encoder_row("PepperlFuchsAtItsResolution",
                            "pepperl-fuchs-absolute-rotary-encoder-2017-04.eds", {}, 8192,
                            std::uint64_t{1} << 25));
    t.push_back(
        encoder_row("Bei", "bei-ideacod-posi-plus-canopen-v1.02.eds", {"0x6001:00", "0x00002000"}));
    t.push_back(encoder_row("BeiAtItsResolution", "bei-ideacod-posi-plus-canopen-v1.02.eds", {},
                            8192, std::uint64_t{1} << 29));
    return t;
  }();
  return table;
}

// --- The simulated node's dictionary from a real file -----------------------------------

constexpr std::uint8_t kNode = 3;

/// A drive or encoder from an EDS on the in-process bus, and an SDO client to ask it, one
/// 1 ms cycle per request as NodeStartup runs one.
template <typename Device>
struct OnTheBus {
  rt::VirtualClock clock{0};
  can::InProcessBus wire{clock};
  can::InProcessEndpoint& master = wire.add_endpoint("can0");
  can::InProcessEndpoint& ep = wire.add_endpoint("device");
  std::unique_ptr<Device> device;
  canopen::SdoClient client{kNode, 10 * rt::kNsPerMs};

  canopen::SdoStatus run(const can::CanFrame& first) {
    std::optional<can::CanFrame> out = first;
    for (int k = 0; k < 100; ++k) {
      if (out) master.send(*out);
      out.reset();
      if (const auto abort = client.poll(clock.now_ns())) master.send(*abort);
      if (client.status() != canopen::SdoStatus::kBusy) break;
      clock.advance_ns(200 * rt::kNsPerUs);
      device->step();
      clock.advance_ns(800 * rt::kNsPerUs);
      can::TimedFrame f;
      while (master.receive(f))
        if (const auto reply = client.on_frame(f.frame)) out = reply;
    }
    return client.status();
  }
  /// The abort code of an upload (0: it went through).
  std::uint32_t read(std::uint16_t index, std::uint8_t sub) {
    return run(client.start_upload(index, sub, clock.now_ns())) == canopen::SdoStatus::kDone
               ? 0
               : client.abort_code();
  }
  /// The abort code of a download of `size` bytes (0: done).
  std::uint32_t write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                      std::size_t size) {
    std::array<std::uint8_t, 4> b{};
    for (std::size_t i = 0; i < 4; ++i) b[i] = static_cast<std::uint8_t>(value >> (8 * i));
    return run(client.start_download(index, sub, std::span<const std::uint8_t>(b.data(), size),
                                     clock.now_ns())) == canopen::SdoStatus::kDone
               ? 0
               : client.abort_code();
  }
};

struct DriveOnTheBus : OnTheBus<canopen::SimCia402Drive> {
  explicit DriveOnTheBus(const std::string& file) {
    device = std::make_unique<canopen::SimCia402Drive>(
        ep, clock, kNode, canopen::SimCia402Drive::Plant{}, *load(file));
  }
};

TEST(SimNodeFromEds, HasTheFilesObjectsAndSubIndicesOnly) {
  DriveOnTheBus copley("copley-accelnet.eds");
  auto& d = *copley.device;
  EXPECT_TRUE(d.has(0x6071, 0));
  EXPECT_EQ(copley.read(0x60FE, 1), sdo::kAbortNoObject) << "Copley has no 0x60FE";
  EXPECT_EQ(copley.read(0x1400, 5), sdo::kAbortNoSubindex) << "its 0x1400 has subs 0-2 only";
  EXPECT_EQ(copley.write(0x1400, 5, 10, 2), sdo::kAbortNoSubindex);
  EXPECT_EQ(d.size_of(0x6071, 0), 2) << "INTEGER16";
  EXPECT_EQ(d.size_of(0x6064, 0), 4);
  // $NODEID applied; the PDOs the file has, valid or not as it ships them.
  EXPECT_EQ(d.tpdo_count(), 8);
  EXPECT_EQ(d.rpdo_count(), 8);
  EXPECT_EQ(d.get(0x1801, 1), 0x280U + kNode);
  EXPECT_EQ(d.get(0x1804, 1), 0x8000'0000U) << "TPDO5-8 invalid by default";
  EXPECT_EQ(d.get(0x1000, 0), 0x0006'0192U) << "393618, as the file writes it";
  EXPECT_EQ(d.get(0x6502, 0), 1005U);
  EXPECT_EQ(d.get(0x1018, 1), 0xABU) << "no default in 0x1018:1: [DeviceInfo]'s VendorNumber";
}

TEST(SimNodeFromEds, AnswersAccessLengthAndLimitsAsTheFileSays) {
  DriveOnTheBus elmo("elmo-gold.eds");
  EXPECT_EQ(elmo.write(0x6077, 0, 0, 2), sdo::kAbortReadOnly) << "ro";
  EXPECT_EQ(elmo.read(0x1024, 0), 0x0601'0001U) << "wo: OS command mode";
  EXPECT_EQ(elmo.write(0x6060, 0, 10, 2), sdo::kAbortLengthMismatch) << "INTEGER8 in 2 bytes";
  // 0x60C2:02, the period's index: −6 … −2 in Elmo's file.
  EXPECT_EQ(elmo.write(0x60C2, 2, 0xFD, 1), 0U);
  EXPECT_EQ(elmo.write(0x60C2, 2, 0xF9, 1), 0x0609'0032U) << "-7: value too low";
  EXPECT_EQ(elmo.write(0x60C2, 2, 0xFF, 1), 0x0609'0031U) << "-1: value too high";
  EXPECT_EQ(elmo.device->get(0x6076, 0), 0U) << "Elmo ships its rated torque 0";
  DriveOnTheBus epos4("maxon-epos4-50-15.dcf");
  EXPECT_EQ(epos4.write(0x6071, 0, static_cast<std::uint16_t>(-2000), 2), 0U);
  EXPECT_EQ(epos4.write(0x6071, 0, 2001, 2), 0x0609'0031U) << "EPOS4's 0x6071 is ±2000";
}

TEST(SimNodeFromEds, MapsOnlyWhatTheFileLetsBeMapped) {
  DriveOnTheBus copley("copley-accelnet.eds");
  ASSERT_EQ(copley.write(0x1800, 1, 0x8000'0180U + kNode, 4), 0U);
  ASSERT_EQ(copley.write(0x1A00, 0, 0, 1), 0U);
  EXPECT_EQ(copley.write(0x1A00, 1, 0x6076'0020, 4), sdo::kAbortCannotMap)
      << "0x6076 is PDOMapping=0 in Copley's file";
  EXPECT_EQ(copley.write(0x1A00, 1, 0x6077'0020, 4), sdo::kAbortCannotMap)
      << "0x6077 is 16 bits: a 32-bit entry is not it";
  EXPECT_EQ(copley.write(0x1A00, 1, 0x6064'0020, 4), 0U);
  EXPECT_EQ(copley.write(0x1A00, 2, 0x6064'0020, 4), 0U);
  EXPECT_EQ(copley.write(0x1A00, 3, 0x6041'0010, 4), 0U);
  EXPECT_EQ(copley.write(0x1A00, 3, 0x6041'0010, 4), 0U);
  EXPECT_EQ(copley.write(0x1A00, 0, 3, 1), 0x0604'0042U) << "80 bits: longer than a frame";
  EXPECT_EQ(copley.write(0x1A00, 0, 2, 1), 0U);
}

TEST(SimDriveFromEds, RefusesTheModesItsFileDoesNotOffer) {
  DriveOnTheBus technosoft("technosoft-ipos-v1.04.eds");
  auto& d = *technosoft.device;
  ASSERT_EQ(d.get(0x6502, 0), 0x001F'0065U) << "PP, PV, HM, IP: no CST, no profile torque";
  EXPECT_EQ(technosoft.write(0x6060, 0, 10, 1), sdo::kAbortValueRange);
  EXPECT_EQ(technosoft.write(0x6060, 0, 4, 1), sdo::kAbortValueRange);
  ASSERT_EQ(technosoft.read(0x6061, 0), 0U);
  EXPECT_EQ(technosoft.client.value(), 0U) << "the display keeps the mode it had";
  EXPECT_EQ(technosoft.write(0x6060, 0, 1, 1), 0U) << "profile position it has";
  DriveOnTheBus copley("copley-accelnet.eds");
  EXPECT_EQ(copley.write(0x6060, 0, 4, 1), 0U) << "Copley's 0x6502 = 1005 offers profile torque";
  EXPECT_EQ(copley.write(0x6060, 0, 10, 1), 0U) << "and CST";
}

// Enables the drive by SDO (NMT start, then shutdown, switch on, enable operation, each on a
// SYNC) in `mode` with `target` ‰, and returns the torque it applies after a few SYNCs.
int applied_after_enable(DriveOnTheBus& d, std::int8_t mode, std::uint32_t target,
                         std::size_t torque_size) {
  const auto sync = [&d] {
    d.master.send(can::standard_frame(canopen::cob::kSync, {}));
    d.clock.advance_ns(rt::kNsPerMs);
    d.device->step();
  };
  d.master.send(canopen::nmt_frame(canopen::NmtCommand::kStart, kNode));
  d.device->step();
  EXPECT_EQ(d.write(0x6060, 0, static_cast<std::uint8_t>(mode), 1), 0U);
  EXPECT_EQ(d.write(0x6071, 0, target, torque_size), 0U);
  for (const std::uint32_t cw : {0x06U, 0x07U, 0x0FU}) {
    EXPECT_EQ(d.write(0x6040, 0, cw, 2), 0U);
    sync();
  }
  for (int k = 0; k < 3; ++k) sync();
  return d.device->applied_permille();
}

TEST(SimDriveFromEds, FollowsInProfileTorqueWhereItsFileOffersIt) {
  DriveOnTheBus copley("copley-accelnet.eds");
  EXPECT_EQ(applied_after_enable(copley, 4, 250, 2), 250) << "profile torque, as CST";
  EXPECT_TRUE(copley.device->following());
}

TEST(SimDriveFromEds, TakesATorqueOf32BitsWhereItsFileTypesItSo) {
  // No drive file here has a 32-bit 0x6071 (AKD2G's is, by its manual); Copley's with the
  // type changed stands for one.
  std::ifstream in(eds_path("copley-accelnet.eds"), std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto section = text.find("[6071]");
  ASSERT_NE(section, std::string::npos);
  const auto type = text.find("DataType=3", section);
  ASSERT_NE(type, std::string::npos);
  text.replace(type, 10, "DataType=4");
  DriveOnTheBus d("copley-accelnet.eds");
  d.device = std::make_unique<canopen::SimCia402Drive>(
      d.ep, d.clock, kNode, canopen::SimCia402Drive::Plant{},
      canopen::parse_eds(text, "copley-accelnet.eds (0x6071 as INTEGER32)"));
  EXPECT_EQ(d.device->size_of(0x6071, 0), 4);
  EXPECT_EQ(d.write(0x6071, 0, 100, 2), sdo::kAbortLengthMismatch) << "16 bits no longer fit";
  // 40000 ‰ read as 32 bits is past the drive's 0x6072 (3000: clamped there); read as 16
  // bits it would be −25536 (clamped at −3000).
  EXPECT_EQ(applied_after_enable(d, 10, 40000, 4), 3000);
}

TEST(SimDriveFromEds, IsAllocationFreeAfterConstruction) {
  DriveOnTheBus zeroerr("zeroerr-edriver-v1.5.eds");
  rt::AllocGuard guard;
  guard.arm();
  for (int k = 0; k < 50; ++k) {
    zeroerr.master.send(can::standard_frame(0x080, {}));  // SYNC
    zeroerr.clock.advance_ns(rt::kNsPerMs);
    zeroerr.device->step();
  }
  guard.disarm();
  EXPECT_EQ(zeroerr.write(0x1400, 5, 20, 2), 0U) << "ZeroErr's file has the RPDO deadline";
  guard.arm();
  zeroerr.device->step();
  guard.disarm();
  EXPECT_EQ(guard.counts().total(), 0U);
}

struct EncoderOnTheBus : OnTheBus<canopen::SimCia406Encoder> {
  double turns = 0;
  explicit EncoderOnTheBus(const std::string& file) {
    device = std::make_unique<canopen::SimCia406Encoder>(
        ep, clock, kNode, [this] { return turns; }, *load(file));
  }
};

TEST(SimEncoderFromEds, CountsByItsOperatingParameters) {
  EncoderOnTheBus pf("pepperl-fuchs-absolute-rotary-encoder-2017-04.eds");
  auto& e = *pf.device;
  ASSERT_EQ(e.get(0x6000, 0), 0U) << "P+F ships scaling off";
  // Scaling off: the native 0x6501 (8192) whatever 0x6001 says.
  ASSERT_EQ(pf.write(0x6001, 0, 1000, 4), 0U);
  EXPECT_EQ(e.counts_at(1.5), 12288U);
  ASSERT_EQ(pf.write(0x6000, 0, 0x4, 2), 0U);  // scaling on: 0x6001's 1000 per turn
  EXPECT_EQ(e.counts_at(1.5), 1500U);
  ASSERT_EQ(pf.write(0x6000, 0, 0x5, 2), 0U);  // and counting down (code sequence CCW)
  EXPECT_EQ(e.counts_at(0.5), 33554432U - 500U) << "wraps at 0x6002 (2^25)";
  EXPECT_EQ(pf.read(0x1017, 0), 0U) << "P+F has the heartbeat";
  EncoderOnTheBus bei("bei-ideacod-posi-plus-canopen-v1.02.eds");
  EXPECT_EQ(bei.device->get(0x6000, 0), 4U) << "BEI ships scaling on";
  EXPECT_EQ(bei.device->counts_at(2.0), 16384U);
  EXPECT_EQ(bei.device->get(0x6200, 0), 0U);
  EXPECT_EQ(bei.read(0x100C, 0), sdo::kAbortNoObject) << "no node guarding in the pages read";
}

INSTANTIATE_TEST_SUITE_P(RealDictionaries, EdsTable, ::testing::ValuesIn(rows()),
                         [](const ::testing::TestParamInfo<Row>& row) { return row.param.name; });

}  // namespace
}  // namespace rtms::drivers::testing
