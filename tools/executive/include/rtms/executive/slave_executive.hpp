#pragma once
// The slave executive: wires the drivers, the link, the control step, the supervisor and
// telemetry into the cycle (DESIGN.md §3). rtms-slave runs it on the real clock with the
// UDP link; rtms-replay and the tests run the very same cycle on a virtual clock with the
// master's angles from a recorded track. Only the sleeping differs.
//
// Per cycle, on the rt thread:
//   read encoder → servo status → newest master sample (link or track) → supervisor
//   → control step → servo command → feedback to the tx ring → telemetry row

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rtms/config/programs.hpp"
#include "rtms/control/control_step.hpp"
#include "rtms/drivers/master_csv.hpp"
#include "rtms/drivers/registry.hpp"
#include "rtms/net/link.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/rt/cyclic_loop.hpp"
#include "rtms/rt/supervisor.hpp"
#include "rtms/rt/telemetry.hpp"

namespace rtms::executive {

/// One telemetry row: the columns of README's "Telemetry CSV", in that order.
struct SlaveRecord {
  double t_s = 0;
  std::uint8_t state = 0;
  std::array<double, 6> m_deg{}, th_deg{}, thd_deg{}, q_deg{}, u_nm{};
  std::array<double, 3> tau{}, F{}, Ft{}, Fd{};
  double wake_us = 0, compute_us = 0, rx_age_ms = 0;

  static void csv_header(std::FILE* f);
  void csv_row(std::FILE* f) const;
};

struct SlaveOptions {
  /// Master input: the UDP link (rtms-slave) or a recorded track in virtual time.
  const drivers::MasterTrack* track = nullptr;
  bool abort_on_alloc = false;
  /// Replaces telemetry.path when not empty.
  std::string telemetry_path;
  /// READY → start without an operator command (the programs' default).
  bool autostart = true;
  /// Fault injection for the watchdog test: after this many seconds the rt thread
  /// blocks for good (as in a driver call that never returns). 0: never.
  double inject_rt_hang_after_s = 0.0;
};

class SlaveExecutive {
 public:
  /// Opens the drivers and the link (unless a track is given). Set-up: throws with a
  /// message a user can act on.
  SlaveExecutive(const config::SlaveConfig& config, rt::Clock& clock, SlaveOptions options);
  ~SlaveExecutive();
  SlaveExecutive(const SlaveExecutive&) = delete;
  SlaveExecutive& operator=(const SlaveExecutive&) = delete;

  /// Starts the link thread and the telemetry writer (main thread).
  void start_io();
  /// Runs cycles on the calling thread (the rt thread) until stopped or max_cycles.
  std::uint64_t run(std::uint64_t max_cycles = 0) noexcept;
  /// A controlled stop: torque 0, servos disabled, the force faded, then the loop ends.
  /// Any thread; async-signal-safe (one atomic store).
  void request_stop() noexcept { stop_requested_.store(true, std::memory_order_release); }
  /// The operator's fault reset (any thread).
  void request_reset() noexcept { supervisor_.request_reset(); }
  /// Stops the link and flushes telemetry (main thread, after run() returned).
  void finish();

  /// Main thread: the transitions and overrun warnings since the last call, as lines.
  std::vector<std::string> drain_log(std::int64_t now_ns);
  /// The supervisor was in FAULT when the run ended (or when the stop began).
  [[nodiscard]] bool ended_in_fault() const noexcept;
  /// One journald-friendly status line.
  [[nodiscard]] std::string status_line() const;
  /// The `rtms-summary {json}` line's JSON.
  [[nodiscard]] std::string summary_json() const;

  [[nodiscard]] const rt::CyclicLoop& loop() const noexcept { return loop_; }
  [[nodiscard]] const rt::Supervisor& supervisor() const noexcept { return supervisor_; }
  [[nodiscard]] rt::AllocCounts allocations() const noexcept { return guard_.counts(); }
  [[nodiscard]] const net::SlaveLink* link() const noexcept { return link_.get(); }
  [[nodiscard]] std::uint64_t telemetry_rows() const noexcept;
  [[nodiscard]] std::uint64_t telemetry_dropped() const noexcept;
  [[nodiscard]] const std::string& telemetry_path() const noexcept { return telemetry_path_; }
  /// True once the drivers were enabled and cycles ran (systemd READY=1).
  [[nodiscard]] bool operational() const noexcept {
    return operational_.load(std::memory_order_acquire);
  }
  /// Advances every cycle; the watchdog checks that it moves.
  [[nodiscard]] std::uint64_t heartbeat() const noexcept {
    return heartbeat_.load(std::memory_order_relaxed);
  }

 private:
  class Task;
  friend class Task;

  config::SlaveConfig config_;
  SlaveOptions options_;
  rt::Clock& clock_;
  drivers::DriverContext context_;
  std::unique_ptr<drivers::Encoder> encoder_;
  std::unique_ptr<drivers::Servo> servo_;
  std::unique_ptr<net::SlaveLink> link_;
  control::ControlStep control_;
  rt::Supervisor supervisor_;
  rt::CyclicLoop loop_;
  rt::AllocGuard guard_;
  std::unique_ptr<rt::Telemetry<SlaveRecord>> telemetry_;
  std::string telemetry_path_;
  std::unique_ptr<Task> task_;
  rt::OverrunReporter overruns_;
  std::vector<rt::Transition> transitions_;  ///< main thread's copy, for the summary
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> operational_{false};
  std::atomic<std::uint64_t> heartbeat_{0};
  std::int64_t start_ns_ = 0;
};

}  // namespace rtms::executive
