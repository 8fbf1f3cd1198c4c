#include "rtms/executive/commissioning.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <thread>

#include "can_recorder.hpp"
#include "rtms/drivers/can/monitor.hpp"
#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/canopen/cia406.hpp"
#include "rtms/drivers/canopen/commissioning.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/registry/registry.hpp"

namespace rtms::executive {
namespace {

using drivers::canopen::Cia402Servo;
using drivers::canopen::Cia406Encoder;

/// The config's drivers opened outside the loop, with the CAN recording if asked for.
struct Opened {
  rt::RealClock clock;
  drivers::DriverContext ctx;
  std::unique_ptr<CanRecorder> recorder;
  std::unique_ptr<drivers::Encoder> encoder;
  std::unique_ptr<drivers::Servo> servo;
  Cia402Servo* cia402 = nullptr;
  Cia406Encoder* cia406 = nullptr;
};

void say(const char* prog, const std::string& line) {
  std::printf("%s: %s\n", prog, line.c_str());
  std::fflush(stdout);
}

void open_drivers(Opened& o, const config::SlaveConfig& cfg, const std::string& record_can) {
  o.ctx.period_s = rt::ns_to_s(cfg.loop.loop.period_ns);
  o.ctx.config_dir = cfg.config_dir.empty() ? "." : cfg.config_dir;
  o.ctx.use_clock(o.clock);
  if (!record_can.empty()) {
    o.recorder = std::make_unique<CanRecorder>(record_can);
    o.ctx.record_can = true;
  }
  // The encoder first, as the executive opens them: on the virtual rig it makes the arm.
  o.encoder = drivers::open_encoder(cfg.encoder.name, cfg.encoder.params, o.ctx);
  o.servo = drivers::open_servo(cfg.servo.name, cfg.servo.params, o.ctx);
  o.cia402 = dynamic_cast<Cia402Servo*>(o.servo.get());
  o.cia406 = dynamic_cast<Cia406Encoder*>(o.encoder.get());
  if (o.recorder) {
    if (const auto m = o.ctx.find<drivers::can::BusMonitors>(drivers::can::kBusMonitorsKey))
      o.recorder->attach(m->list);
    if (o.recorder->empty()) throw std::runtime_error("--record-can: no CAN driver in this config");
    o.recorder->start();
  }
}

// The bus of a driver's node `node` (0-based): the servo's `interface` may name one per
// axis (the drives on several buses).
std::shared_ptr<drivers::canopen::CanopenBus> bus_of(Opened& o, const drivers::Params& params,
                                                     std::string& interface, std::size_t node = 0) {
  const drivers::Params p = params;  // a copy: reading it marks nothing in the config
  interface = p.texts("interface", drivers::canopen::kAxes, "can0")[node];
  return o.ctx.find<drivers::canopen::CanopenBus>(drivers::canopen::bus_context_key(interface));
}

void print_driver_log(const char* prog, Opened& o) {
  const auto log = o.ctx.find<drivers::DriverLog>(drivers::kDriverLogKey);
  drivers::LogLine l;
  while (log && log->pop(l))
    say(prog, std::string(l.warning ? "warning: " : "") + std::string(l.text()));
}

void sleep_a_cycle() { std::this_thread::sleep_for(std::chrono::milliseconds(1)); }

// The bring-up: the plans taken from the drivers, the drivers let go before anything was
// sent, then every node reset, awaited and read (drivers::canopen::Bringup).
int bringup(const char* prog, const config::SlaveConfig& cfg, const CommissionRequest& req) {
  Opened o;
  open_drivers(o, cfg, req.record_can_path);
  if (o.cia402 == nullptr && o.cia406 == nullptr) {
    std::fprintf(stderr,
                 "%s: --bringup needs a CANopen driver (drivers.servo: cia402 or drivers.encoder: "
                 "cia406); this config has %s and %s\n",
                 prog, cfg.servo.name.c_str(), cfg.encoder.name.c_str());
    return kExitUsage;
  }
  std::vector<drivers::canopen::BringupNode> nodes;
  drivers::canopen::BringupOptions options;
  options.boot_timeout_ns = 0;
  options.boot_retries = 0;
  if (o.cia402 != nullptr) {
    std::string iface;
    for (std::size_t i = 0; i < drivers::canopen::kAxes; ++i)
      nodes.push_back({bus_of(o, cfg.servo.params, iface, i), iface, o.cia402->startup(i).node(),
                       "cia402 axis " + std::to_string(i + 1),
                       drivers::canopen::plan_of(o.cia402->startup(i))});
    options.boot_timeout_ns = o.cia402->config().boot_timeout_ns;
    options.boot_retries = o.cia402->config().boot_retries;
    options.sdo_timeout_ns = o.cia402->config().sdo_timeout_ns;
  }
  if (o.cia406 != nullptr) {
    std::string iface;
    const auto bus = bus_of(o, cfg.encoder.params, iface);
    for (std::size_t i = 0; i < drivers::canopen::kEncoders; ++i)
      nodes.push_back({bus, iface, o.cia406->startup(i).node(),
                       "cia406 encoder " + std::to_string(i + 1),
                       drivers::canopen::plan_of(o.cia406->startup(i))});
    options.boot_timeout_ns = std::max(options.boot_timeout_ns, o.cia406->config().boot_timeout_ns);
    options.boot_retries = std::max(options.boot_retries, o.cia406->config().boot_retries);
  }
  o.servo.reset();  // their nodes detached; nothing was sent
  o.encoder.reset();
  say(prog, "bring-up: " + std::to_string(nodes.size()) +
                " nodes; NMT reset communication, boot-up within " +
                std::to_string(options.boot_timeout_ns / rt::kNsPerMs) + " ms (" +
                std::to_string(options.boot_retries) +
                " retries), identity, the objects the start-up uses read (SDO uploads only: no "
                "NMT start, no PDO, no controlword — nothing is enabled)");
  drivers::canopen::Bringup b(std::move(nodes), o.clock, options,
                              [&](const std::string& l) { say(prog, "bring-up: " + l); });
  while (!b.step()) sleep_a_cycle();
  for (std::size_t i = 0; i < b.nodes().size(); ++i)
    for (const auto& l : drivers::canopen::describe_scan(b.nodes()[i], b.scans()[i])) say(prog, l);
  say(prog,
      "bring-up: the PDO mappings above are the nodes' own, read and not written; the "
      "start-up writes the plan's values when rtms-slave starts without --bringup");
  for (const auto& l : config::check_drivers(cfg).load_lines()) say(prog, "bus budget: " + l);
  if (o.recorder) o.recorder->stop();
  const auto silent = b.silent_nodes();
  if (silent.empty()) {
    say(prog,
        "bring-up: all " + std::to_string(b.nodes().size()) + " nodes answered; nothing enabled");
    return kExitOk;
  }
  std::string names;
  for (const std::size_t i : silent)
    names += (names.empty() ? "" : ", ") + std::string("node ") +
             std::to_string(b.nodes()[i].node) + " (" + b.nodes()[i].label + ", " +
             b.nodes()[i].interface + ")";
  std::fprintf(stderr, "%s: bring-up: %zu node(s) did not boot: %s\n", prog, silent.size(),
               names.c_str());
  return kExitFailed;
}

// The drives through their start-up (0x6072 at the jog's limit), nothing enabled.
bool start_drives(const char* prog, Opened& o) {
  const auto& c = o.cia402->config();
  const std::int64_t limit = o.clock.now_ns() +
                             c.boot_timeout_ns * static_cast<std::int64_t>(c.boot_retries + 1) +
                             10 * rt::kNsPerS;
  drivers::JointReading r;
  while (o.clock.now_ns() < limit) {
    o.encoder->cycle_start();
    o.servo->cycle_start();
    const drivers::IoStatus enc = o.encoder->read(r);
    (void)o.servo->command(drivers::JointVec::Zero());
    print_driver_log(prog, o);
    if (o.servo->status().fault) {
      std::fprintf(stderr, "%s: the drives' start-up failed (the lines above say why)\n", prog);
      return false;
    }
    if (o.cia402->started() && enc == drivers::IoStatus::kOk) return true;
    sleep_a_cycle();
  }
  std::fprintf(stderr, "%s: the drives or the encoder did not start in time\n", prog);
  return false;
}

int jog(const char* prog, const config::SlaveConfig& cfg, const CommissionRequest& req) {
  Opened o;
  open_drivers(o, cfg, req.record_can_path);
  if (o.cia402 == nullptr) {
    std::fprintf(stderr, "%s: --jog/--brake-test need drivers.servo: cia402; this config has %s\n",
                 prog, cfg.servo.name.c_str());
    return kExitUsage;
  }
  // The jog drives one bus and judges the drive's motion by a joint encoder of its own.
  if (o.cia402->bus_count() > 1 || o.cia406 == nullptr) {
    std::fprintf(stderr,
                 "%s: --jog/--brake-test need the drives on one bus and a joint encoder of their "
                 "own (drivers.encoder: cia406) to check each drive's direction against; this "
                 "config has the drives on %zu bus(es) and encoder %s (the drives' own 0x6064 "
                 "would check a drive against itself). Jog on the two-channel layout "
                 "(config/hp3j-canopen-2ch.yaml; the virtual rig: config/rig-sim-2ch.yaml)\n",
                 prog, o.cia402->bus_count(), cfg.encoder.name.c_str());
    return kExitUsage;
  }
  const std::size_t axis = req.axis - 1;
  if (!start_drives(prog, o)) return kExitFailed;
  for (std::size_t i = 0; i < drivers::canopen::kAxes; ++i)
    if (o.cia402->axis(i).rpdo_mapping != drivers::canopen::PdoMapping::kWanted ||
        o.cia402->axis(i).tpdo_mapping != drivers::canopen::PdoMapping::kWanted) {
      std::fprintf(stderr, "%s: axis %zu runs the drive's own PDO mapping; the jog needs rtms's\n",
                   prog, i + 1);
      return kExitFailed;
    }
  std::string iface;
  const auto bus = bus_of(o, cfg.servo.params, iface);
  const drivers::canopen::Cia402Config c = o.cia402->config();
  o.servo.reset();  // the drives stay operational, configured, disabled
  drivers::canopen::JogOptions opt;
  opt.axis = axis;
  opt.direction = req.direction;
  opt.duration_s = req.duration_s;
  opt.torque_permille = static_cast<std::int16_t>(c.max_torque_permille);
  opt.brake_test = req.mode == CommissionRequest::Mode::kBrakeTest;
  opt.enable_step_timeout_ns = c.enable_step_timeout_ns;
  opt.sdo_timeout_ns = c.sdo_timeout_ns;
  say(prog, std::string(opt.brake_test ? "brake test" : "jog") + ": axis " +
                std::to_string(req.axis) + " (node " + std::to_string(c.node_ids[axis]) + " on " +
                iface + "), 0x6072 = " + std::to_string(c.max_torque_permille) +
                " ‰ of rated, direction " + std::to_string(req.direction) +
                "; the other axes stay "
                "disabled");
  drivers::canopen::Jog j(bus, c.node_ids, c.scale[axis], *o.encoder, opt,
                          [&](const std::string& l) { say(prog, l); });
  while (!j.step()) sleep_a_cycle();
  if (o.recorder) o.recorder->stop();
  const auto& v = j.verdict();
  if (v.ok) {
    say(prog, v.message);
    return kExitOk;
  }
  std::fprintf(stderr, "%s: %s\n", prog, v.message.c_str());
  return kExitFailed;
}

}  // namespace

int run_commissioning(const char* prog, const CommandLine& cl, const CommissionRequest& req) {
  std::vector<std::string> overrides = cl.overrides;
  if (req.mode != CommissionRequest::Mode::kBringup) {
    // The drives' own limit (0x6072) at the jog's torque: more cannot reach the arm.
    overrides.push_back("drivers.servo.params.max_torque_permille=" +
                        std::to_string(std::lround(req.torque_fraction * 1000.0)));
  }
  int exit_code = kExitOk;
  const auto cfg = load_or_check<config::SlaveConfig>(prog, cl.config_path, "", overrides,
                                                      config::load_slave_config, exit_code,
                                                      req.ignore_bus_budget);
  if (!cfg) return exit_code;
  try {
    return req.mode == CommissionRequest::Mode::kBringup ? bringup(prog, *cfg, req)
                                                         : jog(prog, *cfg, req);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: cannot start: %s\n", prog, e.what());
    return kExitFailed;
  }
}

}  // namespace rtms::executive
