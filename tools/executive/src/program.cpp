#include "rtms/executive/program.hpp"

#include <systemd/sd-daemon.h>

#include <cstdlib>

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

Notifier::Notifier() {
  active_ = std::getenv("NOTIFY_SOCKET") != nullptr;
  std::uint64_t usec = 0;
  if (active_ && sd_watchdog_enabled(0, &usec) > 0 && usec > 0)
    watchdog_interval_ns_ = static_cast<std::int64_t>(usec) * 1000 / 2;
}

void Notifier::poll(std::int64_t now_ns, bool operational, std::uint64_t heartbeat) {
  if (!active_) return;
  if (operational && !ready_sent_) {
    sd_notify(0, "READY=1");
    ready_sent_ = true;
  }
  if (watchdog_interval_ns_ > 0 && now_ns >= next_ping_ns_) {
    // Only a moving heartbeat earns a ping; a hung rt loop runs the watchdog out.
    if (heartbeat != last_heartbeat_) {
      sd_notify(0, "WATCHDOG=1");
      ++pings_;
      last_heartbeat_ = heartbeat;
    }
    next_ping_ns_ = now_ns + watchdog_interval_ns_;
  }
}

void Notifier::status(const std::string& line) {
  if (!active_) return;
  std::string msg = "STATUS=";
  msg += line;
  sd_notify(0, msg.c_str());
}

void Notifier::stopping() {
  if (active_) sd_notify(0, "STOPPING=1");
}

void print_summary(const std::string& json) {
  std::printf("rtms-summary %s\n", json.c_str());
  std::fflush(stdout);
}

}  // namespace rtms::executive
