// rtms-master: the host PC's side — the Touch and the link at 1 kHz.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>

#include "rtms/config/programs.hpp"
#include "rtms/executive/master_executive.hpp"
#include "rtms/executive/program.hpp"
#include "rtms/registry/registry.hpp"
#include "rtms/rt/rt_setup.hpp"

using namespace rtms;

int main(int argc, char** argv) {
  CLI::App app{
      "rtms-master: the Touch side of rtms — haptic driver and UDP link, force clamped and slewed "
      "locally"};
  std::string config_path, check_path, telemetry;
  std::vector<std::string> overrides;
  double duration_s = 0.0;
  bool list = false, abort_on_alloc = false, quiet = false;
  app.add_option("-c,--config", config_path, "config file (YAML)");
  app.add_option("--check-config", check_path,
                 "validate FILE, print the effective config, exit 0 or 2");
  app.add_option("--set", overrides, "override a key: --set force.limit_n=2 (repeatable)");
  app.add_option("--telemetry", telemetry, "telemetry CSV path (overrides telemetry.path)");
  app.add_option("--duration-s", duration_s,
                 "stop after this many seconds (0: until SIGINT/SIGTERM)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--list-drivers", list, "list the compiled-in drivers and exit");
  app.add_flag("--abort-on-alloc", abort_on_alloc,
               "abort on the rt thread's first heap allocation after warm-up");
  app.add_flag("-q,--quiet", quiet, "no status lines (logs and the summary only)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return e.get_exit_code() == 0 ? app.exit(e) : (app.exit(e), executive::kExitUsage);
  }
  if (list) {
    std::fputs(drivers::list_drivers_text().c_str(), stdout);
    return 0;
  }
  int exit_code = 0;
  std::optional<config::MasterConfig> loaded = executive::load_or_check<config::MasterConfig>(
      "rtms-master", config_path, check_path, overrides, config::load_master_config, exit_code);
  if (!loaded) return exit_code;
  const config::MasterConfig& cfg = *loaded;

  executive::install_signal_handlers();
  const std::unique_ptr<rt::RtProcess> rt_process =
      executive::rt_process_or_refuse("rtms-master", cfg.loop.rt);
  if (!rt_process) return executive::kExitRtRefused;

  rt::RealClock clock;
  std::unique_ptr<executive::MasterExecutive> exec;
  try {
    executive::MasterOptions opt;
    opt.abort_on_alloc = abort_on_alloc;
    opt.telemetry_path = telemetry;
    exec = std::make_unique<executive::MasterExecutive>(cfg, clock, opt);
    exec->start_io();
  } catch (const rt::RtSetupError& e) {
    // The link thread's net.thread steps under loop.require_rt, as the rt thread's.
    std::fprintf(stderr, "rtms-master: refusing to start (require_rt):\n%s\n", e.what());
    return executive::kExitRtRefused;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rtms-master: cannot start: %s\n", e.what());
    return executive::kExitFailed;
  }
  executive::print_rt_warnings("rtms-master", exec->link().thread_report());
  std::printf("rtms-master: config %s, haptic %s, sending to %s:%u\n", config_path.c_str(),
              cfg.haptic.name.c_str(), cfg.net.dest_address.c_str(), cfg.net.dest_port);
  std::fflush(stdout);
  return executive::serve("rtms-master", *exec, cfg.loop.rt, cfg.status_interval_s, duration_s,
                          quiet);
}
