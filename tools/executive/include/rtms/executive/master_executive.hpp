#pragma once
// The master executive: the Touch driver and the link at the loop rate. It renders the
// slave's force but never trusts it: the force is clamped to the Touch's peak and
// slew-limited here too, and when feedback stops for longer than the timeout it fades
// to zero through the same slew limiter.

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "rtms/config/programs.hpp"
#include "rtms/control/force_limiter.hpp"
#include "rtms/drivers/registry.hpp"
#include "rtms/net/link.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/rt/cyclic_loop.hpp"
#include "rtms/rt/telemetry.hpp"

namespace rtms::executive {

struct MasterRecord {
  double t_s = 0;
  std::array<double, 6> m_deg{};
  std::array<double, 3> Fs{}, Fd{};  ///< force received from the slave / rendered
  double fb_age_ms = 0, rtt_ms = 0, wake_us = 0, compute_us = 0;
  std::uint8_t slave_state = 0;
  static void csv_header(std::FILE* f);
  void csv_row(std::FILE* f) const;
};

struct MasterOptions {
  bool abort_on_alloc = false;
  std::string telemetry_path;
};

class MasterExecutive {
 public:
  MasterExecutive(const config::MasterConfig& config, rt::Clock& clock, MasterOptions options);
  ~MasterExecutive();
  MasterExecutive(const MasterExecutive&) = delete;
  MasterExecutive& operator=(const MasterExecutive&) = delete;

  void start_io();
  std::uint64_t run(std::uint64_t max_cycles = 0) noexcept;
  /// Fades the force to zero, then ends the loop. Async-signal-safe.
  void request_stop() noexcept { stop_requested_.store(true, std::memory_order_release); }
  void finish();

  std::vector<std::string> drain_log(std::int64_t now_ns);
  [[nodiscard]] std::string status_line() const;
  [[nodiscard]] std::string summary_json() const;
  [[nodiscard]] const rt::CyclicLoop& loop() const noexcept { return loop_; }
  [[nodiscard]] const net::MasterLink& link() const noexcept { return *link_; }
  /// The loop runs (systemd READY=1).
  [[nodiscard]] bool operational() const noexcept { return heartbeat() > 10; }
  [[nodiscard]] std::uint64_t heartbeat() const noexcept {
    return heartbeat_.load(std::memory_order_relaxed);
  }

 private:
  class Task;
  friend class Task;

  config::MasterConfig config_;
  MasterOptions options_;
  rt::Clock& clock_;
  drivers::DriverContext context_;
  std::unique_ptr<drivers::HapticDevice> haptic_;
  std::unique_ptr<net::MasterLink> link_;
  rt::CyclicLoop loop_;
  rt::AllocGuard guard_;
  std::unique_ptr<rt::Telemetry<MasterRecord>> telemetry_;
  std::string telemetry_path_;
  std::unique_ptr<Task> task_;
  rt::OverrunReporter overruns_;
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> feedback_live_{false};
  std::atomic<std::uint64_t> feedback_losses_{0};
  std::atomic<std::uint64_t> heartbeat_{0};
  bool reported_live_ = false;
  std::int64_t start_ns_ = 0;
};

}  // namespace rtms::executive
