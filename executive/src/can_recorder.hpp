#pragma once
// `--record-can`: a non-rt thread drains every recording monitor every 10 ms into one
// candump file. A batch from all interfaces is sorted by time before it is written, so
// the file is in time order across interfaces (each monitor's own frames already are).
// The rt thread never touches the file: it only fills the monitors' rings.
//
// The slave executive's (slave_executive.cpp); private to executive/src.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rtms/drivers/can/candump.hpp"
#include "rtms/drivers/can/monitor.hpp"

namespace rtms::executive {

class CanRecorder {
 public:
  static constexpr auto kDrainInterval = std::chrono::milliseconds(10);

  /// Opens (truncates) `path`. Set-up: throws naming the file and the system's reason.
  explicit CanRecorder(std::string path);
  CanRecorder(const CanRecorder&) = delete;
  CanRecorder& operator=(const CanRecorder&) = delete;
  ~CanRecorder() { stop(); }

  /// The monitors that record, one candump writer each. Set-up, before start().
  void attach(const std::vector<std::shared_ptr<drivers::can::BusMonitor>>& monitors);
  [[nodiscard]] bool empty() const noexcept { return sources_.empty(); }

  /// Starts the writer thread from the main thread, so it keeps its normal scheduler
  /// (the rt thread alone is SCHED_FIFO), as the telemetry writer does.
  void start();
  /// Stops the writer, then writes what the rt thread left (call it after the rt thread
  /// stopped). Idempotent.
  void stop();

  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  /// Lines written so far. Any thread.
  [[nodiscard]] std::uint64_t frames() const noexcept {
    return frames_.load(std::memory_order_relaxed);
  }
  /// Frames the monitors' rings lost (their reports' recording_dropped, summed).
  [[nodiscard]] std::uint64_t dropped() const;

 private:
  struct Source {
    std::shared_ptr<drivers::can::BusMonitor> monitor;
    drivers::can::CandumpWriter writer;
  };
  struct Entry {
    std::int64_t t_ns;
    std::size_t source;
    drivers::can::CanFrame frame;
  };

  /// A batch every kDrainInterval until stop(), which writes the last one itself.
  void write_loop();
  /// One batch: everything each monitor holds now (at most a ring's worth each, so a
  /// busy bus cannot keep the batch open), sorted by time, written, flushed.
  void drain();

  std::string path_;
  std::ofstream out_;
  std::vector<Source> sources_;
  std::vector<Entry> batch_;  ///< the writer thread's, reused
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;  ///< under mutex_
  std::atomic<std::uint64_t> frames_{0};
};

}  // namespace rtms::executive
