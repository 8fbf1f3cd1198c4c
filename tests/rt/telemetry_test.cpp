// The telemetry writer: every pushed record becomes one CSV row, decimation keeps one in
// N, a full ring drops and counts, and the columns are the record type's.

#include "rtms/rt/telemetry.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace rtms::rt {
namespace {

struct TestRecord {
  std::uint64_t n = 0;
  double x = 0.0;
  static void csv_header(std::FILE* f) { std::fputs("n,x\n", f); }
  void csv_row(std::FILE* f) const { std::fprintf(f, "%" PRIu64 ",%.3f\n", n, x); }
};

class TempFile {
 public:
  TempFile() {
    char name[] = "/tmp/rtms-telemetry-XXXXXX";
    const int fd = ::mkstemp(name);
    if (fd < 0) throw std::runtime_error("mkstemp failed");
    ::close(fd);
    path_ = name;
  }
  ~TempFile() { std::remove(path_.c_str()); }
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::vector<std::string> lines() const {
    std::ifstream in(path_);
    std::vector<std::string> out;
    for (std::string l; std::getline(in, l);) out.push_back(l);
    return out;
  }

 private:
  std::string path_;
};

TEST(Telemetry, EveryRecordBecomesARowInOrder) {
  TempFile file;
  Telemetry<TestRecord, 1024> t;
  t.start(file.path());
  constexpr std::uint64_t kRows = 20'000;
  for (std::uint64_t i = 0; i < kRows; ++i) {
    // The writer drains while we push; wait (in the test, not in an rt loop) when full.
    while (!t.offer({i, 0.25 * static_cast<double>(i)})) std::this_thread::yield();
  }
  const std::uint64_t dropped = t.dropped();
  t.stop();
  const auto lines = file.lines();
  ASSERT_EQ(lines.size(), kRows + 1);
  EXPECT_EQ(lines[0], "n,x");
  EXPECT_EQ(lines[1], "0,0.000");
  EXPECT_EQ(lines[4], "3,0.750");
  EXPECT_EQ(lines.back(), "19999,4999.750");
  EXPECT_EQ(t.rows_written(), kRows);
  EXPECT_EQ(t.offered(), kRows + dropped);  // the retried ones were offered twice
}

TEST(Telemetry, DecimationKeepsTheFirstAndEveryNth) {
  TempFile file;
  TelemetryConfig c;
  c.decimation = 10;
  Telemetry<TestRecord> t(c);
  t.start(file.path());
  for (std::uint64_t i = 0; i < 1000; ++i) ASSERT_TRUE(t.offer({i, 0.0}));
  t.stop();
  const auto lines = file.lines();
  ASSERT_EQ(lines.size(), 101u);
  EXPECT_EQ(lines[1], "0,0.000");
  EXPECT_EQ(lines[2], "10,0.000");
  EXPECT_EQ(lines[100], "990,0.000");
  EXPECT_EQ(t.offered(), 1000u);
}

TEST(Telemetry, FullRingDropsAndCountsWithoutBlocking) {
  TempFile file;
  Telemetry<TestRecord, 16> t;
  // No writer yet: the ring fills, then drops.
  for (std::uint64_t i = 0; i < 40; ++i) t.offer({i, 0.0});
  EXPECT_EQ(t.dropped(), 24u);
  t.start(file.path());
  t.stop();
  EXPECT_EQ(t.rows_written(), 16u);
  EXPECT_EQ(t.rows_written() + t.dropped(), t.offered());
  const auto lines = file.lines();
  ASSERT_EQ(lines.size(), 17u);
  EXPECT_EQ(lines[16], "15,0.000");  // the oldest are kept, the newest dropped
}

TEST(Telemetry, DefaultCycleRecordColumns) {
  TempFile file;
  Telemetry<CycleRecord> t;
  t.start(file.path());
  CycleTiming timing;
  timing.info.cycle = 7;
  timing.info.wake_ns = 1'500'000'000;
  timing.info.wake_latency_ns = 12'345;
  timing.info.period_ns = 1'000'100;
  timing.compute_ns = 800;
  timing.missed = 0;
  t.offer(CycleRecord::from(timing, SupervisorState::kRunning));
  t.stop();
  const auto lines = file.lines();
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0], "cycle,t_s,state,wake_us,compute_us,period_us,missed");
  EXPECT_EQ(lines[1], "7,1.500000000,RUNNING,12.345,0.800,1000.100,0");
}

TEST(Telemetry, UnwritablePathIsNamed) {
  Telemetry<TestRecord> t;
  try {
    t.start("/nonexistent-dir/telemetry.csv");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/telemetry.csv"), std::string::npos);
  }
}

// A sink of the test's own: what it was given, and whether it fails at record `fail_at`.
struct Recorded {
  std::vector<std::uint64_t> n;
  int begins = 0, flushes = 0, finishes = 0;
};
class RecordingSink final : public TelemetrySink<TestRecord> {
 public:
  RecordingSink(Recorded& out, std::uint64_t fail_at) : out_(out), fail_at_(fail_at) {}
  void begin() override { ++out_.begins; }
  void write(const TestRecord& r) override {
    if (r.n == fail_at_) throw std::runtime_error("disk full at record " + std::to_string(r.n));
    out_.n.push_back(r.n);
  }
  void flush() override { ++out_.flushes; }
  void finish() override { ++out_.finishes; }

 private:
  Recorded& out_;
  std::uint64_t fail_at_;
};

TEST(Telemetry, AnotherSinkGetsEveryRecordInOrderAndIsFinishedOnce) {
  Recorded got;
  Telemetry<TestRecord, 64> t;
  t.start(std::make_unique<RecordingSink>(got, UINT64_MAX));
  EXPECT_EQ(got.begins, 1);
  for (std::uint64_t i = 0; i < 5000; ++i)
    while (!t.offer({i, 0.0})) std::this_thread::yield();
  t.stop();
  t.stop();
  ASSERT_EQ(got.n.size(), 5000u);
  for (std::uint64_t i = 0; i < got.n.size(); ++i) ASSERT_EQ(got.n[i], i);
  EXPECT_EQ(got.finishes, 1);
  EXPECT_GE(got.flushes, 1);  // at least the final one
  EXPECT_FALSE(t.failed());
  EXPECT_EQ(t.rows_written(), 5000u);
}

TEST(Telemetry, AFailingSinkStopsWritingSaysWhyAndTheRingKeepsDraining) {
  Recorded got;
  Telemetry<TestRecord, 16> t;
  t.start(std::make_unique<RecordingSink>(got, 100));
  // Far more than the ring holds: a failed sink must still empty it, or the ring stays
  // full and these are refused for good (the test gives each one 2 s).
  std::uint64_t accepted = 0;
  for (std::uint64_t i = 0; i < 2000; ++i) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    bool ok = false;
    while (!(ok = t.offer({i, 0.0})) && std::chrono::steady_clock::now() < deadline)
      std::this_thread::yield();
    if (!ok) break;
    ++accepted;
  }
  t.stop();
  EXPECT_EQ(accepted, 2000u);
  EXPECT_TRUE(t.failed());
  EXPECT_NE(t.error().find("disk full at record 100"), std::string::npos) << t.error();
  EXPECT_EQ(got.n.size(), 100u);
  EXPECT_EQ(t.rows_written(), 100u);
  EXPECT_EQ(got.finishes, 0);  // a failed output is not finished as if it were whole
}

TEST(Telemetry, RejectsZeroDecimation) {
  TelemetryConfig c;
  c.decimation = 0;
  EXPECT_THROW(Telemetry<TestRecord>{c}, std::invalid_argument);
}

}  // namespace
}  // namespace rtms::rt
