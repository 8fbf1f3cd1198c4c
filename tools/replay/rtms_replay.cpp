// rtms-replay: the slave's cycle in virtual time, as fast as it runs, with the master's
// angles from a recorded CSV and the simulated arm. Same executive as rtms-slave; only
// the clock differs, so the output is byte-identical for the same inputs.

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "rtms/config/programs.hpp"
#include "rtms/drivers/master_csv.hpp"
#include "rtms/executive/program.hpp"
#include "rtms/executive/slave_executive.hpp"

using namespace rtms;

int main(int argc, char** argv) {
  CLI::App app{
      "rtms-replay: run the slave's control cycle on recorded master angles in virtual time"};
  std::string config_path, csv, out_dir;
  std::vector<std::string> overrides;
  double duration_s = 0.0;
  app.add_option("-c,--config", config_path, "slave config (YAML); its drivers must be simulated")
      ->required();
  app.add_option("--master-csv", csv,
                 "recorded master: t_s, m1_deg … m6_deg[, buttons] (buttons: bit 0 button 1, bit 1 "
                 "button 2)")
      ->required();
  app.add_option("--out", out_dir, "output folder; DIR/telemetry.csv is written")->required();
  app.add_option("--set", overrides, "override a config key (repeatable)");
  app.add_option("--duration-s", duration_s, "virtual seconds to run (default: the CSV's length)")
      ->check(CLI::NonNegativeNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return e.get_exit_code() == 0 ? app.exit(e) : (app.exit(e), executive::kExitUsage);
  }
  config::SlaveConfig cfg;
  try {
    cfg = config::load_slave_config(config_path, overrides);
  } catch (const config::ConfigErrors& e) {
    std::fprintf(stderr, "%s\nrtms-replay: %zu error(s) in %s\n", e.what(), e.errors().size(),
                 config_path.c_str());
    return executive::kExitUsage;
  }
  try {
    const drivers::MasterTrack track = drivers::MasterTrack::load(csv);
    const double length_s = duration_s > 0 ? duration_s : track.end_s() - track.start_s();
    const double period_s = rt::ns_to_s(cfg.loop.loop.period_ns);
    const auto cycles = static_cast<std::uint64_t>(std::llround(length_s / period_s)) + 1;
    std::filesystem::create_directories(out_dir);
    rt::VirtualClock clock;
    executive::SlaveOptions opt;
    opt.track = &track;
    opt.telemetry_path = (std::filesystem::path(out_dir) / "telemetry.csv").string();
    cfg.telemetry.enabled = true;
    executive::SlaveExecutive exec(cfg, clock, opt);
    exec.start_io();
    exec.run(cycles);
    exec.finish();
    for (const auto& line : exec.drain_log(clock.now_ns()))
      std::fprintf(stderr, "%s\n", line.c_str());
    std::fprintf(stderr, "rtms-replay: %llu cycles (%.3f s virtual) → %s\n",
                 static_cast<unsigned long long>(exec.loop().cycles()),
                 static_cast<double>(exec.loop().cycles()) * period_s, opt.telemetry_path.c_str());
    executive::print_summary(exec.summary_json());
    return exec.ended_in_fault() ? executive::kExitEndedFault : executive::kExitOk;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rtms-replay: %s\n", e.what());
    return executive::kExitFailed;
  }
}
