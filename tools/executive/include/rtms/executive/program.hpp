#pragma once
// What rtms-slave and rtms-master share around their executive: exit codes, signals,
// and the main thread's loop that prints logs and status lines while the rt thread runs.

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>

#include "rtms/rt/clock.hpp"

namespace rtms::executive {

/// Exit codes of the programs (README "Exit codes").
enum ExitCode : int {
  kExitOk = 0,          ///< stopped on request, no fault latched
  kExitFailed = 1,      ///< could not start: a driver, the link, a file
  kExitUsage = 2,       ///< bad command line or invalid config
  kExitRtRefused = 3,   ///< require_rt and an RT set-up step failed
  kExitEndedFault = 4,  ///< stopped on request while a fault was latched
};

/// SIGINT/SIGTERM set stop, SIGUSR1 sets reset; the handlers only store atomics.
struct SignalFlags {
  std::atomic<bool> stop{false};
  std::atomic<bool> reset{false};
  std::atomic<int> last_signal{0};
};
SignalFlags& install_signal_handlers();

/// Writes `json` as the final line `rtms-summary {json}` on stdout and flushes.
void print_summary(const std::string& json);

/// systemd's notify protocol (Type=notify), a no-op when not run by systemd.
///   READY=1     once the executive says it is operational (drivers enabled, cycles run)
///   WATCHDOG=1  every half WatchdogSec, but only if the rt thread's heartbeat advanced
///               since the last one: a hung rt loop stops the pings and systemd kills it
///   STATUS=…    the status line;  STOPPING=1  when the stop begins
class Notifier {
 public:
  Notifier();
  [[nodiscard]] bool active() const noexcept { return active_; }
  /// Main thread, often (every 20 ms): sends what is due.
  void poll(std::int64_t now_ns, bool operational, std::uint64_t heartbeat);
  void status(const std::string& line);
  void stopping();
  [[nodiscard]] std::uint64_t watchdog_pings() const noexcept { return pings_; }

 private:
  bool active_ = false;
  bool ready_sent_ = false;
  std::int64_t watchdog_interval_ns_ = 0;  ///< half of WatchdogSec; 0 = no watchdog
  std::int64_t next_ping_ns_ = 0;
  std::uint64_t last_heartbeat_ = 0;
  std::uint64_t pings_ = 0;
};

/// The main thread while the rt thread runs `exec`: forwards signals, prints the log
/// lines as they come and one status line per interval, talks to systemd, stops after
/// duration_s (0: no limit), and returns once `done` is set by the rt thread.
template <typename Exec>
void main_thread_loop(Exec& exec, const std::atomic<bool>& done, double status_interval_s,
                      double duration_s, bool quiet = false) {
  SignalFlags& sig = install_signal_handlers();
  Notifier notify;
  rt::RealClock clock;
  const std::int64_t start = clock.now_ns();
  std::int64_t next_status = start + static_cast<std::int64_t>(status_interval_s * 1e9);
  bool stop_sent = false;
  while (!done.load(std::memory_order_acquire)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const std::int64_t now = clock.now_ns();
    if (!stop_sent &&
        (sig.stop.load() ||
         (duration_s > 0 && now - start >= static_cast<std::int64_t>(duration_s * 1e9)))) {
      exec.request_stop();
      notify.stopping();
      stop_sent = true;
    }
    notify.poll(now, exec.operational(), exec.heartbeat());
    if constexpr (requires { exec.request_reset(); }) {
      if (sig.reset.exchange(false)) exec.request_reset();
    }
    for (const auto& line : exec.drain_log(now)) std::printf("%s\n", line.c_str());
    if (now >= next_status) {
      const std::string line = exec.status_line();
      if (!quiet) std::printf("%s\n", line.c_str());
      notify.status(line);
      next_status += static_cast<std::int64_t>(status_interval_s * 1e9);
    }
    std::fflush(stdout);
  }
  for (const auto& line : exec.drain_log(clock.now_ns())) std::printf("%s\n", line.c_str());
}

}  // namespace rtms::executive
