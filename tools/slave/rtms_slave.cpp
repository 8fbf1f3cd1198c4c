// rtms-slave: the real-time PC's executive (see docs/programs.md). The door into the
// programs' common path (rtms/executive/program.hpp): its name, its own flags (the CAN
// recording, the bus budget, the rt hang's injection, the commissioning modes) and its
// start-up lines.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "rtms/config/programs.hpp"
#include "rtms/executive/commissioning.hpp"
#include "rtms/executive/program.hpp"
#include "rtms/executive/slave_executive.hpp"

using namespace rtms;

int main(int argc, char** argv) {
  const executive::ProgramInfo program{
      .name = "rtms-slave",
      .description =
          "rtms-slave: the HP3J side of rtms — drivers, UDP link, control step and "
          "supervisor at 1 kHz",
      .set_example = "shaping.T_s=0.5",
      .config_reference = true};
  std::string record_can;
  bool ignore_bus_budget = false;
  double hang_after_s = 0.0;
  executive::CommissionRequest commission;
  bool bringup = false;
  std::size_t jog_axis = 0, brake_axis = 0;
  const auto own_flags = [&](CLI::App& app) {
    app.add_flag("--bringup", bringup,
                 "commissioning: reset every CANopen node, wait for its boot-up, read its "
                 "identity and the objects the start-up would write, print the plan and the bus "
                 "budget; nothing is enabled; exit 0, or 1 naming the nodes that did not boot");
    app.add_option("--jog", jog_axis,
                   "commissioning: enable AXIS alone at a small torque limit (--jog-torque) and "
                   "check that its drive's 0x6064 and its joint encoder move the same way by the "
                   "configured ratio; exit 0, or 1 with both readings")
        ->type_name("AXIS")
        ->check(CLI::Range(1, 6));
    app.add_option("--brake-test", brake_axis,
                   "commissioning: close AXIS's brake (0x60FE), enable it at the small torque: "
                   "no motion allowed; exit 0, or 1 with both readings")
        ->type_name("AXIS")
        ->check(CLI::Range(1, 6));
    app.add_option("--jog-torque", commission.torque_fraction,
                   "the jog's torque, a fraction of rated (0x6072 too; default 0.05)")
        ->check(CLI::Range(0.001, 0.2));
    app.add_option("--jog-direction", commission.direction, "the jog's way: 1 or -1 (default 1)")
        ->check(CLI::IsMember({1, -1}));
    app.add_option("--jog-duration-s", commission.duration_s,
                   "the jog's torque time, s (default 0.5; it ends sooner after 5° of travel)")
        ->check(CLI::Range(0.01, 5.0));
    app.add_option("--record-can", record_can,
                   "write every frame of the CAN drivers' interfaces to PATH as a candump log")
        ->type_name("PATH");
    app.add_flag("--ignore-bus-budget", ignore_bus_budget,
                 "test and demonstration: a CAN bus over its max_bus_load is a warning, not an "
                 "error (shows on the virtual rig what an overloaded bus does; never on a real "
                 "rig)");
    app.add_option("--inject-rt-hang-after-s", hang_after_s,
                   "fault injection (tests): the rt thread blocks for good after S seconds")
        ->check(CLI::NonNegativeNumber);
  };
  executive::CommandLine cl;
  if (const auto exit_now = executive::parse_command_line(argc, argv, program, cl, own_flags))
    return *exit_now;
  using Mode = executive::CommissionRequest::Mode;
  if (int(bringup) + int(jog_axis > 0) + int(brake_axis > 0) > 1) {
    std::fprintf(stderr, "rtms-slave: give one of --bringup, --jog, --brake-test\n");
    return executive::kExitUsage;
  }
  commission.mode = bringup          ? Mode::kBringup
                    : jog_axis > 0   ? Mode::kJog
                    : brake_axis > 0 ? Mode::kBrakeTest
                                     : Mode::kNone;
  if (commission.mode != Mode::kNone) {
    commission.axis = jog_axis > 0 ? jog_axis : brake_axis;
    commission.record_can_path = record_can;
    commission.ignore_bus_budget = ignore_bus_budget;
    return executive::run_commissioning(program.name, cl, commission);
  }
  const auto own_options = [&](executive::SlaveOptions& opt) {
    opt.inject_rt_hang_after_s = hang_after_s;
    opt.record_can_path = record_can;
  };
  const auto announce = [&](const config::SlaveConfig& cfg, const executive::SlaveExecutive& exec) {
    std::printf("rtms-slave: config %s, encoder %s, servo %s, telemetry %s\n",
                cl.config_path.c_str(), cfg.encoder.name.c_str(), cfg.servo.name.c_str(),
                cfg.telemetry.enabled ? exec.telemetry_path().c_str() : "off");
    if (exec.link()) {
      executive::print_rt_warnings("rtms-slave", exec.link()->thread_report());
      std::printf("rtms-slave: link on UDP port %u\n", exec.link()->local_port());
    }
    if (!record_can.empty()) std::printf("rtms-slave: recording CAN to %s\n", record_can.c_str());
  };
  return executive::run_program<executive::SlaveExecutive>(
      program, cl, config::load_slave_config, own_options, announce, ignore_bus_budget);
}
