#include "rtms/executive/program.hpp"

namespace rtms::executive {
namespace {

SignalFlags g_flags;

extern "C" void on_signal(int signo) {
  g_flags.last_signal.store(signo);
  if (signo == SIGUSR1)
    g_flags.reset.store(true);
  else
    g_flags.stop.store(true);
}

}  // namespace

SignalFlags& install_signal_handlers() {
  static const bool installed = [] {
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    sigaction(SIGUSR1, &sa, nullptr);
    return true;
  }();
  (void)installed;
  return g_flags;
}

void print_summary(const std::string& json) {
  std::printf("rtms-summary %s\n", json.c_str());
  std::fflush(stdout);
}

}  // namespace rtms::executive
