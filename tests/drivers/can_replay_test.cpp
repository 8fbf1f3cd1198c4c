// Recording a driver's view of the bus, and replaying a log to it in lock-step.

#include "rtms/drivers/can/replay.hpp"

#include <gtest/gtest.h>

#include <sstream>

#include "rtms/drivers/canopen/canopen.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/sim/inproc_bus.hpp"

namespace rtms::drivers::can {
namespace {

bool id_below_0x180(const CanFrame& f, const void*) { return f.id < 0x180; }

TEST(RecordingTransport, RecordsWhatWentOutAndWhatCameIn) {
  rt::VirtualClock clock(1'000'000'000);
  InProcessBus bus(clock);
  auto& master = bus.add_endpoint("can0");
  auto& device = bus.add_endpoint("dev");
  RecordingTransport rec(master, clock);
  rec.send(standard_frame(0x080, {}));
  clock.advance_ns(200'000);
  device.send(standard_frame(0x185, {1, 2}));
  master.set_tx_result(SendResult::kNoBuffers);
  EXPECT_EQ(rec.send(standard_frame(0x205, {})), SendResult::kNoBuffers);
  TimedFrame f;
  ASSERT_TRUE(rec.receive(f));
  std::ostringstream out;
  CandumpWriter w(out, "can0");
  EXPECT_EQ(drain_to_candump(rec, w), 2U) << "the refused send was not on the bus";
  EXPECT_EQ(out.str(),
            "(0000000001.000000) can0 080#\n"
            "(0000000001.000200) can0 185#0102\n");
  EXPECT_EQ(rec.dropped(), 0U);
}

std::vector<LogRecord> log_of(const char* text) {
  std::istringstream in(text);
  return read_candump(in, "t.log");
}

TEST(ReplayTransport, FeedsOthersFramesOnTimeAndComparesOwnFrames) {
  rt::VirtualClock clock(10'000'000'000);
  const auto records = log_of(
      "(0000000001.000000) can0 080#\n"
      "(0000000001.000200) can0 185#01\n"
      "(0000000001.001000) can0 080#\n"
      "(0000000001.001200) can0 185#02\n");
  // The log's 1.000000 plays at the clock's 10.000000.
  ReplayTransport t(records, clock, 9'000'000'000, OwnFrames{id_below_0x180, nullptr});
  TimedFrame f;
  EXPECT_EQ(t.send(standard_frame(0x080, {})), SendResult::kOk);
  EXPECT_FALSE(t.receive(f)) << "not yet: 200 µs to go";
  clock.advance_ns(200'000);
  ASSERT_TRUE(t.receive(f));
  EXPECT_EQ(f.frame, standard_frame(0x185, {1}));
  EXPECT_EQ(f.t_ns, 10'000'200'000);
  EXPECT_FALSE(t.receive(f));
  t.send(standard_frame(0x080, {0x01}));  // not what the log has
  EXPECT_EQ(t.sends_matched(), 1U);
  EXPECT_EQ(t.sends_mismatched(), 1U);
  EXPECT_EQ(t.first_mismatch().record_index, 2U);
  EXPECT_EQ(t.first_mismatch().actual, standard_frame(0x080, {0x01}));
  EXPECT_FALSE(t.finished());
  clock.advance_ns(5'000'000);
  ASSERT_TRUE(t.receive(f));
  EXPECT_TRUE(t.finished());
  EXPECT_EQ(t.own_frames_left(), 0U);
  t.send(standard_frame(0x080, {}));
  EXPECT_TRUE(t.first_mismatch().actual == standard_frame(0x080, {0x01}))
      << "the first one is kept";
  EXPECT_EQ(t.sends_mismatched(), 2U) << "a send past the log's end";
}

TEST(ReplayTransport, DirectionMarksOverrideTheClassifierAndFiltersApply) {
  rt::VirtualClock clock(0);
  const auto records = log_of(
      "(0.000000) can0 185#01 T\n"
      "(0.000000) can0 186#02\n"
      "(0.000000) can0 187#03 R\n");
  ReplayTransport t(records, clock, 0, OwnFrames{});
  const CanFilter only_7[] = {{7, 0x7F, false}};
  t.set_filters(only_7);
  TimedFrame f;
  ASSERT_TRUE(t.receive(f));
  EXPECT_EQ(f.frame.id, 0x187U);
  EXPECT_FALSE(t.receive(f));
  t.send(standard_frame(0x185, {1}));
  EXPECT_EQ(t.sends_matched(), 1U) << "the T line is the driver's own";
}

TEST(ReplayTransport, ReceiveAndSendAllocateNothing) {
  rt::VirtualClock clock(0);
  std::ostringstream text;
  for (int i = 0; i < 500; ++i) {
    text << format_candump_line(i * 1'000'000, "can0", standard_frame(0x080, {})) << "\n";
    text << format_candump_line(i * 1'000'000 + 200'000, "can0", standard_frame(0x181, {1}))
         << "\n";
  }
  std::istringstream in(text.str());
  ReplayTransport t(read_candump(in, "t"), clock, 0, OwnFrames{id_below_0x180, nullptr});
  rt::AllocGuard guard;
  TimedFrame f;
  guard.arm();
  for (int i = 0; i < 500; ++i) {
    t.send(standard_frame(0x080, {}));
    clock.advance_ns(1'000'000);
    while (t.receive(f)) {
    }
  }
  guard.disarm();
  EXPECT_EQ(guard.counts().allocations(), 0U);
  EXPECT_EQ(t.sends_matched(), 500U);
  EXPECT_TRUE(t.finished());
}

}  // namespace
}  // namespace rtms::drivers::can
