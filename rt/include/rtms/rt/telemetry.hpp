#pragma once
// Telemetry: one fixed-size record per cycle from the rt thread to a sink off it: a CSV
// file by default, or any TelemetrySink (an MCAP recording, the live server's pump).
//
// The rt thread offers a record each cycle; every `decimation`-th one goes into an SPSC
// ring (full rate with decimation 1). A writer thread drains the ring into the sink. The
// rt side never blocks: a full ring drops the record and counts it, and rows + drops
// always add up to the records pushed or dropped (so a reader can tell a gap from a
// quiet loop).
//
// The columns belong to the record type, so each program defines its own:
//
//   struct MyRecord {
//     double t_s; double wake_us;
//     static void csv_header(std::FILE* f) { std::fputs("t_s,wake_us\n", f); }
//     void csv_row(std::FILE* f) const { std::fprintf(f, "%.6f,%.3f\n", t_s, wake_us); }
//   };
//   rtms::rt::Telemetry<MyRecord> telemetry({.decimation = 10});
//   telemetry.start("run.csv");      // main thread: opens the file, starts the writer
//   telemetry.offer(record);         // rt thread, each cycle
//   telemetry.stop();                // drains, flushes, closes
//
// A sink other than the CSV file: derive from TelemetrySink<MyRecord> and hand it over,
// `telemetry.start(std::make_unique<MySink>(...))`. Its calls all come from the writer
// thread, so it may allocate and block on its own output (never on the rt thread).
//
// CycleRecord is a default record (the loop's own timing) for tools and tests.

#include <sys/types.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cinttypes>
#include <concepts>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <type_traits>

#include "rtms/rt/clock.hpp"
#include "rtms/rt/cyclic_loop.hpp"
#include "rtms/rt/spsc_ring.hpp"
#include "rtms/rt/supervisor.hpp"

namespace rtms::rt {

template <typename R>
concept TelemetryRecord = std::is_trivially_copyable_v<R> && std::is_default_constructible_v<R> &&
    requires(std::FILE* f, const R& r) {
  R::csv_header(f);
  r.csv_row(f);
};

struct TelemetryConfig {
  /// Keep one record in this many (1: every cycle).
  std::uint32_t decimation = 1;
  /// How long the writer sleeps when the ring is empty.
  std::int64_t writer_poll_ns = 5 * kNsPerMs;
  /// How often the writer flushes the file, so a crash loses at most this much.
  std::int64_t flush_interval_ns = 200 * kNsPerMs;
};

/// Where the writer thread puts the records (every call on the writer thread). A sink
/// that fails throws; the writer stops writing, keeps draining the ring (so the rt side
/// sees no difference) and Telemetry::error() says what happened.
template <typename Record>
class TelemetrySink {
 public:
  virtual ~TelemetrySink() = default;
  /// Before the first record (the CSV header).
  virtual void begin() {}
  virtual void write(const Record& r) = 0;
  /// Every flush_interval_ns while records come, and at the end before finish().
  virtual void flush() {}
  /// After the last record: complete and close the output.
  virtual void finish() {}
};

/// The default sink: Record's CSV header and rows to a FILE*.
template <TelemetryRecord Record>
class CsvSink final : public TelemetrySink<Record> {
 public:
  /// Opens `path` for writing (truncating). Throws std::runtime_error naming the file.
  explicit CsvSink(const std::string& path) : out_(std::fopen(path.c_str(), "w")), own_(true) {
    if (out_ == nullptr) {
      throw std::runtime_error("telemetry: cannot open '" + path +
                               "' for writing: " + std::strerror(errno));
    }
    buffer();
  }
  /// Writes to an open file; with `own` it is closed by finish().
  CsvSink(std::FILE* out, bool own) : out_(out), own_(own) { buffer(); }
  ~CsvSink() override { close(); }
  CsvSink(const CsvSink&) = delete;
  CsvSink& operator=(const CsvSink&) = delete;

  void begin() override { Record::csv_header(out_); }
  void write(const Record& r) override { r.csv_row(out_); }
  void flush() override {
    if (out_ != nullptr) std::fflush(out_);
  }
  void finish() override { close(); }

 private:
  // A large buffer: the writer makes few, big writes.
  void buffer() { std::setvbuf(out_, nullptr, _IOFBF, std::size_t{1} << 20); }
  void close() {
    if (out_ == nullptr) return;
    std::fflush(out_);
    if (own_) std::fclose(out_);
    out_ = nullptr;
  }
  std::FILE* out_;
  bool own_;
};

template <TelemetryRecord Record, std::size_t Capacity = 8192>
class Telemetry {
 public:
  using Ring = SpscRing<Record, Capacity>;

  /// Throws std::invalid_argument on a bad config (set-up code).
  explicit Telemetry(const TelemetryConfig& config = {})
      : config_(config), ring_(std::make_unique<Ring>()) {
    if (config_.decimation == 0) throw std::invalid_argument("telemetry: decimation must be >= 1");
    if (config_.writer_poll_ns <= 0 || config_.flush_interval_ns <= 0) {
      throw std::invalid_argument("telemetry: writer_poll_ns and flush_interval_ns must be > 0");
    }
    since_kept_ = config_.decimation - 1;  // the first record offered is kept
  }
  ~Telemetry() { stop(); }
  Telemetry(const Telemetry&) = delete;
  Telemetry& operator=(const Telemetry&) = delete;

  /// rt thread: offers this cycle's record; returns false only when it was due and the
  /// ring was full (a counted drop). rt-safe.
  bool offer(const Record& record) noexcept {
    bump(offered_);
    if (++since_kept_ < config_.decimation) return true;
    since_kept_ = 0;
    return ring_->try_push(record);
  }

  /// Records in the ring, not yet written (a hint while the writer runs). Any thread.
  [[nodiscard]] std::size_t pending() const noexcept { return ring_->size_approx(); }
  [[nodiscard]] static constexpr std::size_t capacity() noexcept { return Capacity; }

  /// Opens `path` for writing (truncating), writes the CSV header and starts the writer.
  /// Throws std::runtime_error naming the file when it cannot be opened.
  void start(const std::string& path) { start(std::make_unique<CsvSink<Record>>(path)); }
  /// Writes CSV to an open file; with `own` the writer closes it on stop().
  void start(std::FILE* out, bool own) { start(std::make_unique<CsvSink<Record>>(out, own)); }
  /// Starts the writer thread on `sink` (its begin() runs here, on the calling thread, so
  /// a sink that cannot start throws to the caller).
  void start(std::unique_ptr<TelemetrySink<Record>> sink) {
    if (writer_.joinable()) throw std::logic_error("telemetry: writer already started");
    sink_ = std::move(sink);
    sink_->begin();
    stopping_.store(false, std::memory_order_relaxed);
    writer_ = std::thread([this] { write_loop(); });
  }
  /// Stops the writer after it has written everything pushed so far; flushes, finishes
  /// the sink. Call it once the rt thread has stopped offering (e.g. after joining it).
  void stop() {
    if (!writer_.joinable()) return;
    stopping_.store(true, std::memory_order_release);
    writer_.join();
    if (!failed_.load(std::memory_order_acquire))
      guarded([this] {
        sink_->flush();
        sink_->finish();
      });
    sink_.reset();
  }

  /// The sink's failure, if it threw ("" while it works). Read after stop(), or while
  /// running once failed() is true.
  [[nodiscard]] bool failed() const noexcept { return failed_.load(std::memory_order_acquire); }
  [[nodiscard]] const std::string& error() const noexcept { return error_; }

  /// Records offered / dropped because the ring was full / rows in the file. Any thread.
  [[nodiscard]] std::uint64_t offered() const noexcept {
    return offered_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t dropped() const noexcept { return ring_->drops(); }
  [[nodiscard]] std::uint64_t rows_written() const noexcept {
    return rows_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] const TelemetryConfig& config() const noexcept { return config_; }

 private:
  static void bump(std::atomic<std::uint64_t>& c) noexcept {
    c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }

  // Runs a sink call; the first exception fails the sink for good (writer thread).
  template <typename F>
  void guarded(F&& f) noexcept {
    try {
      f();
    } catch (const std::exception& e) {
      error_ = e.what();
      failed_.store(true, std::memory_order_release);
    } catch (...) {
      error_ = "telemetry: the sink failed";
      failed_.store(true, std::memory_order_release);
    }
  }

  std::size_t drain() {
    Record r;
    std::size_t n = 0;
    while (ring_->try_pop(r)) {
      // A failed sink still empties the ring, so the rt side keeps its full rate.
      if (!failed_.load(std::memory_order_relaxed)) {
        guarded([&] { sink_->write(r); });
        if (!failed_.load(std::memory_order_relaxed)) ++n;
      }
    }
    rows_.fetch_add(n, std::memory_order_relaxed);
    return n;
  }

  void write_loop() {
    using namespace std::chrono;
    auto last_flush = steady_clock::now();
    for (;;) {
      // Read the flag before draining: whatever was pushed before stop() is then in
      // the ring when the final drain runs.
      const bool last = stopping_.load(std::memory_order_acquire);
      const std::size_t n = drain();
      if (last) break;
      const auto now = steady_clock::now();
      if (now - last_flush >= nanoseconds(config_.flush_interval_ns)) {
        if (!failed_.load(std::memory_order_relaxed)) guarded([this] { sink_->flush(); });
        last_flush = now;
      }
      if (n == 0) std::this_thread::sleep_for(nanoseconds(config_.writer_poll_ns));
    }
  }

  TelemetryConfig config_;
  std::unique_ptr<Ring> ring_;
  std::uint32_t since_kept_ = 0;  // rt thread only
  std::atomic<std::uint64_t> offered_{0};
  std::atomic<std::uint64_t> rows_{0};
  std::atomic<bool> stopping_{false};
  std::atomic<bool> failed_{false};
  std::string error_;  // written by the writer thread before failed_ is set
  std::unique_ptr<TelemetrySink<Record>> sink_;
  std::thread writer_;
};

/// The default record: the loop's own account of one cycle.
struct CycleRecord {
  std::uint64_t cycle = 0;
  std::int64_t t_ns = 0;  ///< wake time
  std::int64_t wake_latency_ns = 0;
  std::int64_t compute_ns = 0;
  std::int64_t period_ns = 0;
  std::uint32_t missed = 0;
  SupervisorState state = SupervisorState::kBoot;

  static CycleRecord from(const CycleTiming& t, SupervisorState state) noexcept {
    return {t.info.cycle, t.info.wake_ns, t.info.wake_latency_ns, t.compute_ns, t.info.period_ns,
            t.missed,     state};
  }
  static void csv_header(std::FILE* f) {
    std::fputs("cycle,t_s,state,wake_us,compute_us,period_us,missed\n", f);
  }
  void csv_row(std::FILE* f) const {
    std::fprintf(f, "%" PRIu64 ",%.9f,%s,%.3f,%.3f,%.3f,%" PRIu32 "\n", cycle, ns_to_s(t_ns),
                 to_string(state), ns_to_us(wake_latency_ns), ns_to_us(compute_ns),
                 ns_to_us(period_ns), missed);
  }
};

}  // namespace rtms::rt
