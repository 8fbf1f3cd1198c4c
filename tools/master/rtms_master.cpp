// rtms-master: the host PC's side — the Touch and the link at 1 kHz.

#include <CLI/CLI.hpp>
#include <atomic>
#include <cstdio>

#include "rtms/config/programs.hpp"
#include "rtms/drivers/registry.hpp"
#include "rtms/executive/master_executive.hpp"
#include "rtms/executive/program.hpp"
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
  if (!check_path.empty() || config_path.empty()) {
    if (check_path.empty()) {
      std::fprintf(stderr,
                   "rtms-master: give --config FILE (or --check-config FILE); see --help\n");
      return executive::kExitUsage;
    }
    try {
      config::MasterConfig c = config::load_master_config(check_path, overrides);
      std::fputs(config::effective_yaml(c).c_str(), stdout);
      std::fprintf(stderr, "rtms-master: %s is valid\n", check_path.c_str());
      return 0;
    } catch (const config::ConfigErrors& e) {
      std::fprintf(stderr, "%s\nrtms-master: %zu error(s) in %s\n", e.what(), e.errors().size(),
                   check_path.c_str());
      return executive::kExitUsage;
    }
  }
  config::MasterConfig cfg;
  try {
    cfg = config::load_master_config(config_path, overrides);
  } catch (const config::ConfigErrors& e) {
    std::fprintf(stderr, "%s\nrtms-master: %zu error(s) in %s; nothing started\n", e.what(),
                 e.errors().size(), config_path.c_str());
    return executive::kExitUsage;
  }
  executive::install_signal_handlers();
  std::unique_ptr<rt::RtProcess> rt_process;
  try {
    rt_process = std::make_unique<rt::RtProcess>(cfg.loop.rt);
    for (const auto& s : rt_process->report().steps)
      if (s.status == rt::RtStepStatus::kFailed)
        std::printf("rtms-master: warning: %s: %s\n", rt::to_string(s.step), s.message.c_str());
  } catch (const rt::RtSetupError& e) {
    std::fprintf(stderr, "rtms-master: refusing to start (require_rt):\n%s\n", e.what());
    return executive::kExitRtRefused;
  }
  rt::RealClock clock;
  std::unique_ptr<executive::MasterExecutive> exec;
  try {
    executive::MasterOptions opt;
    opt.abort_on_alloc = abort_on_alloc;
    opt.telemetry_path = telemetry;
    exec = std::make_unique<executive::MasterExecutive>(cfg, clock, opt);
    exec->start_io();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rtms-master: cannot start: %s\n", e.what());
    return executive::kExitFailed;
  }
  std::printf("rtms-master: config %s, haptic %s, sending to %s:%u\n", config_path.c_str(),
              cfg.haptic.name.c_str(), cfg.net.dest_address.c_str(), cfg.net.dest_port);
  std::fflush(stdout);
  std::atomic<bool> done{false};
  rt::RtThread thread;
  try {
    thread.start(cfg.loop.rt, [&] {
      exec->run();
      done.store(true, std::memory_order_release);
    });
  } catch (const rt::RtSetupError& e) {
    std::fprintf(stderr, "rtms-master: refusing to start (require_rt):\n%s\n", e.what());
    return executive::kExitRtRefused;
  }
  executive::main_thread_loop(*exec, done, cfg.status_interval_s, duration_s, quiet);
  thread.join();
  exec->finish();
  executive::print_summary(exec->summary_json());
  return executive::kExitOk;
}
