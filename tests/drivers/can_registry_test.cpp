// The `cia402` and `cia406` rows of the driver registry: parameters, the shared bus of
// an interface, and the errors a user sees.

#include <gtest/gtest.h>

#include "can_rig.hpp"
#include "rtms/registry/registry.hpp"

namespace rtms::drivers::testing {
namespace {

Params servo_params() {
  Params p("drivers.servo.params");
  p.set("rated_torque_nm", {"0.64", "0.64", "0.64", "0.64", "0.64", "0.64"});
  p.set("gear_ratio", {"50", "50", "50", "50", "50", "50"});
  return p;
}

TEST(Cia402Registry, OpensOnTheSharedBusOfItsInterface) {
  RigOptions o;
  o.servo = false;
  o.encoders = false;
  CanRig rig(o);
  DriverContext ctx;
  // What a test or a replay does: its own clock and bus first, then the factories.
  std::shared_ptr<rt::Clock> clock(&rig.clock(), [](rt::Clock*) {});
  ctx.shared<rt::Clock>(canopen::kClockContextKey, [&] { return clock; });
  ctx.shared<canopen::CanopenBus>(canopen::bus_context_key("can0"),
                                  [&] { return rig.canopen_ptr(); });
  auto servo = open_servo("cia402", servo_params(), ctx);
  Params ep("drivers.encoder.params");
  auto encoder = open_encoder("cia406", ep, ctx);
  JointReading r;
  for (int k = 0; k < 300 && !servo->status().enabled; ++k) {
    rig.clock().advance_to_ns(kRigStartNs + k * rt::kNsPerMs);
    encoder->read(r);
    servo->command(JointVec::Zero());
    if (k == 150) servo->enable();
    rig.clock().advance_ns(200 * rt::kNsPerUs);
    rig.step_devices();
  }
  EXPECT_TRUE(servo->status().enabled);
  EXPECT_EQ(servo->name(), "cia402");
  EXPECT_NE(list_drivers_text().find("cia402"), std::string::npos);
  EXPECT_NE(list_drivers_text().find("cia406"), std::string::npos);
}

TEST(Cia402Registry, EmcyWarningsAndFollowFaultCyclesComeFromTheParams) {
  RigOptions o;
  o.servo = false;
  o.encoders = false;
  CanRig rig(o);
  DriverContext ctx;
  std::shared_ptr<rt::Clock> clock(&rig.clock(), [](rt::Clock*) {});
  ctx.shared<rt::Clock>(canopen::kClockContextKey, [&] { return clock; });
  ctx.shared<canopen::CanopenBus>(canopen::bus_context_key("can0"),
                                  [&] { return rig.canopen_ptr(); });
  Params sp = servo_params();
  sp.set("emcy_warnings", {"0x4210", "0x43F0", "33296"});
  sp.set("follow_fault_cycles", "12");
  auto servo = open_servo("cia402", sp, ctx);
  const auto& sc = dynamic_cast<canopen::Cia402Servo&>(*servo).config();
  EXPECT_EQ(sc.emcy_warnings, (std::vector<std::uint16_t>{0x4210, 0x43F0, 0x8210}));
  EXPECT_EQ(sc.follow_fault_cycles, 12U);
  EXPECT_TRUE(sp.unused().empty());
  Params ep("drivers.encoder.params");
  ep.set("emcy_warnings", "0xFF01");
  auto encoder = open_encoder("cia406", ep, ctx);
  EXPECT_EQ(dynamic_cast<canopen::Cia406Encoder&>(*encoder).config().emcy_warnings,
            (std::vector<std::uint16_t>{0xFF01}));
  // Left out: no codes listed, bit 12 checked over 5 cycles.
  Params dp = servo_params();
  dp.set("node_ids", {"21", "22", "23", "24", "25", "26"});
  auto plain = open_servo("cia402", dp, ctx);
  EXPECT_TRUE(dynamic_cast<canopen::Cia402Servo&>(*plain).config().emcy_warnings.empty());
  EXPECT_EQ(dynamic_cast<canopen::Cia402Servo&>(*plain).config().follow_fault_cycles, 5U);
}

TEST(Cia402Registry, ParameterErrorsSayWhatIsWrong) {
  RigOptions o;
  o.servo = false;
  o.encoders = false;
  CanRig rig(o);
  DriverContext ctx;
  std::shared_ptr<rt::Clock> clock(&rig.clock(), [](rt::Clock*) {});
  ctx.shared<rt::Clock>(canopen::kClockContextKey, [&] { return clock; });
  ctx.shared<canopen::CanopenBus>(canopen::bus_context_key("can0"),
                                  [&] { return rig.canopen_ptr(); });
  const auto message = [&](const Params& p) -> std::string {
    try {
      open_servo("cia402", p, ctx);
    } catch (const ParamError& e) {
      return e.what();
    }
    return "no error";
  };
  Params rated = servo_params();
  rated.set("rated_torque_nm", {"0.64", "0.64", "0.64"});
  EXPECT_NE(message(rated).find("rated_torque_nm"), std::string::npos) << message(rated);
  Params writes = servo_params();
  writes.set("sdo_writes.0.index", "0x2100");
  writes.set("sdo_writes.0.value", "5");
  EXPECT_NE(message(writes).find("needs index, size and value"), std::string::npos)
      << message(writes);
  writes.set("sdo_writes.0.size", "2");
  writes.set("sdo_writes.0.value", "70000");
  EXPECT_NE(message(writes).find("sdo_writes.0.value"), std::string::npos) << message(writes);
  Params dir = servo_params();
  dir.set("direction", {"1", "0", "1", "1", "1", "1"});
  EXPECT_NE(message(dir).find("+1 or -1"), std::string::npos) << message(dir);
  Params dup = servo_params();
  dup.set("node_ids", {"1", "2", "3", "4", "5", "5"});
  EXPECT_NE(message(dup).find("node id 5 is also axis 5's"), std::string::npos) << message(dup);
  Params master = servo_params();
  master.set("master_node_id", "100");
  EXPECT_NE(message(master).find("already open with master node id 127"), std::string::npos)
      << message(master);
  Params warn = servo_params();
  warn.set("emcy_warnings", std::vector<std::string>{"0x4210", "0"});
  EXPECT_NE(message(warn).find("emcy_warnings"), std::string::npos) << message(warn);
  warn.set("emcy_warnings", std::vector<std::string>{"0x4210", "0x1FFFF"});
  EXPECT_NE(message(warn).find("0x hex"), std::string::npos) << message(warn);
  Params hb = servo_params();
  hb.set("heartbeat_timeout_ms", "50");
  EXPECT_NE(message(hb).find("heartbeat_timeout_ms must be longer"), std::string::npos)
      << message(hb);
  auto servo = open_servo("cia402", servo_params(), ctx);
  Params clash("drivers.encoder.params");
  clash.set("node_ids", {"11", "12", "3", "14", "15", "16"});
  try {
    open_encoder("cia406", clash, ctx);
    FAIL();
  } catch (const ParamError& e) {
    EXPECT_NE(std::string(e.what()).find("node id 3 on can0 is already used by cia402 axis 3"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace rtms::drivers::testing
