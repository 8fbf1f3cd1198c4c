// rtms-master: the host PC's side — the Touch and the link at 1 kHz. The door into the
// programs' common path (rtms/executive/program.hpp): its name and start-up line.

#include <cstdio>

#include "rtms/config/programs.hpp"
#include "rtms/executive/master_executive.hpp"
#include "rtms/executive/program.hpp"

using namespace rtms;

int main(int argc, char** argv) {
  const executive::ProgramInfo program{
      .name = "rtms-master",
      .description =
          "rtms-master: the Touch side of rtms — haptic driver and UDP link, force "
          "clamped and slewed locally",
      .set_example = "force.limit_n=2"};
  executive::CommandLine cl;
  if (const auto exit_now = executive::parse_command_line(argc, argv, program, cl))
    return *exit_now;
  return executive::run_program<executive::MasterExecutive>(
      program, cl, config::load_master_config, {},
      [&](const config::MasterConfig& cfg, const executive::MasterExecutive& exec) {
        executive::print_rt_warnings("rtms-master", exec.link().thread_report());
        std::printf("rtms-master: config %s, haptic %s, sending to %s:%u\n", cl.config_path.c_str(),
                    cfg.haptic.name.c_str(), cfg.net.dest_address.c_str(), cfg.net.dest_port);
      });
}
