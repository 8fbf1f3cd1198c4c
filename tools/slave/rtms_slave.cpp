// rtms-slave: the real-time PC's executive (see docs/programs.md).

#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>

#include "rtms/config/programs.hpp"
#include "rtms/executive/program.hpp"
#include "rtms/executive/slave_executive.hpp"
#include "rtms/registry/registry.hpp"
#include "rtms/rt/rt_setup.hpp"

using namespace rtms;

int main(int argc, char** argv) {
  CLI::App app{
      "rtms-slave: the HP3J side of rtms — drivers, UDP link, control step and supervisor at 1 "
      "kHz"};
  std::string config_path, check_path, telemetry;
  std::vector<std::string> overrides;
  double duration_s = 0.0;
  bool list = false, abort_on_alloc = false, reference = false, quiet = false;
  app.add_option("-c,--config", config_path, "config file (YAML)");
  app.add_option("--check-config", check_path,
                 "validate FILE, print the effective config, exit 0 or 2");
  app.add_option("--set", overrides, "override a key: --set shaping.T_s=0.5 (repeatable)");
  app.add_option("--telemetry", telemetry, "telemetry CSV path (overrides telemetry.path)");
  app.add_option("--duration-s", duration_s,
                 "stop after this many seconds (0: until SIGINT/SIGTERM)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--list-drivers", list, "list the compiled-in drivers and exit");
  app.add_flag("--abort-on-alloc", abort_on_alloc,
               "abort on the rt thread's first heap allocation after warm-up");
  app.add_flag("--config-reference", reference, "print every config key as Markdown and exit");
  app.add_flag("-q,--quiet", quiet, "no status lines (logs and the summary only)");
  std::string record_can;
  app.add_option("--record-can", record_can,
                 "write every frame of the CAN drivers' interfaces to PATH as a candump log")
      ->type_name("PATH");
  bool ignore_bus_budget = false;
  app.add_flag("--ignore-bus-budget", ignore_bus_budget,
               "test and demonstration: a CAN bus over its max_bus_load is a warning, not an "
               "error (shows on the virtual rig what an overloaded bus does; never on a real "
               "rig)");
  double hang_after_s = 0.0;
  app.add_option("--inject-rt-hang-after-s", hang_after_s,
                 "fault injection (tests): the rt thread blocks for good after S seconds")
      ->check(CLI::NonNegativeNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return e.get_exit_code() == 0 ? app.exit(e) : (app.exit(e), executive::kExitUsage);
  }
  if (list) {
    std::fputs(drivers::list_drivers_text().c_str(), stdout);
    return 0;
  }
  if (reference) {
    std::fputs(config::reference_markdown().c_str(), stdout);
    return 0;
  }
  int exit_code = 0;
  std::optional<config::SlaveConfig> loaded = executive::load_or_check<config::SlaveConfig>(
      "rtms-slave", config_path, check_path, overrides, config::load_slave_config, exit_code,
      ignore_bus_budget);
  if (!loaded) return exit_code;
  const config::SlaveConfig& cfg = *loaded;

  executive::install_signal_handlers();
  const std::unique_ptr<rt::RtProcess> rt_process =
      executive::rt_process_or_refuse("rtms-slave", cfg.loop.rt);
  if (!rt_process) return executive::kExitRtRefused;

  rt::RealClock clock;
  std::unique_ptr<executive::SlaveExecutive> exec;
  try {
    executive::SlaveOptions opt;
    opt.abort_on_alloc = abort_on_alloc;
    opt.telemetry_path = telemetry;
    opt.inject_rt_hang_after_s = hang_after_s;
    opt.record_can_path = record_can;
    exec = std::make_unique<executive::SlaveExecutive>(cfg, clock, opt);
    exec->start_io();
  } catch (const rt::RtSetupError& e) {
    // The link thread's net.thread steps under loop.require_rt, as the rt thread's.
    std::fprintf(stderr, "rtms-slave: refusing to start (require_rt):\n%s\n", e.what());
    return executive::kExitRtRefused;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rtms-slave: cannot start: %s\n", e.what());
    return executive::kExitFailed;
  }
  std::printf("rtms-slave: config %s, encoder %s, servo %s, telemetry %s\n", config_path.c_str(),
              cfg.encoder.name.c_str(), cfg.servo.name.c_str(),
              cfg.telemetry.enabled ? exec->telemetry_path().c_str() : "off");
  if (exec->link()) {
    executive::print_rt_warnings("rtms-slave", exec->link()->thread_report());
    std::printf("rtms-slave: link on UDP port %u\n", exec->link()->local_port());
  }
  if (!record_can.empty()) std::printf("rtms-slave: recording CAN to %s\n", record_can.c_str());
  std::fflush(stdout);

  return executive::serve("rtms-slave", *exec, cfg.loop.rt, cfg.status_interval_s, duration_s,
                          quiet);
}
