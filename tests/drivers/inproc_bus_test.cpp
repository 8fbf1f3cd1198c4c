// The in-process bus: delivery, filters, bounded rings, and every injection.

#include "rtms/drivers/can/inproc_bus.hpp"

#include <gtest/gtest.h>

#include "rtms/rt/alloc_guard.hpp"

namespace rtms::drivers::can {
namespace {

struct Bus {
  rt::VirtualClock clock{1'000'000};
  InProcessBus bus{clock};
  InProcessEndpoint& a = bus.add_endpoint("a");
  InProcessEndpoint& b = bus.add_endpoint("b");
  InProcessEndpoint& c = bus.add_endpoint("c");
};

TEST(InProcessBus, DeliversToEveryOtherEndpointWithTheSendTime) {
  Bus t;
  t.clock.advance_ns(500);
  ASSERT_EQ(t.a.send(standard_frame(0x123, {0xDE, 0xAD})), SendResult::kOk);
  TimedFrame f;
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.frame, standard_frame(0x123, {0xDE, 0xAD}));
  EXPECT_EQ(f.t_ns, 1'000'500);
  EXPECT_FALSE(t.b.receive(f));
  ASSERT_TRUE(t.c.receive(f));
  EXPECT_FALSE(t.a.receive(f)) << "a sender does not hear itself by default";
  t.a.set_receive_own(true);
  t.a.send(standard_frame(0x1, {}));
  EXPECT_TRUE(t.a.receive(f));
  EXPECT_EQ(t.a.counters().tx_frames, 2U);
  EXPECT_EQ(t.b.counters().rx_frames, 1U) << "counted when taken, not when delivered";
  EXPECT_TRUE(t.b.receive(f));
  EXPECT_EQ(t.b.counters().rx_frames, 2U);
  EXPECT_EQ(t.bus.frames_on_bus(), 2U);
}

TEST(InProcessBus, FiltersSelectWhatAnEndpointReceives) {
  Bus t;
  const CanFilter only_node5[] = {{5, 0x7F, false}};
  t.b.set_filters(only_node5);
  t.a.send(standard_frame(0x185, {}));
  t.a.send(standard_frame(0x186, {}));
  t.a.send(standard_frame(0x705, {5}));
  TimedFrame f;
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.frame.id, 0x185U);
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.frame.id, 0x705U);
  EXPECT_FALSE(t.b.receive(f));
  std::vector<CanFilter> too_many(InProcessEndpoint::kMaxFilters + 1);
  EXPECT_THROW(t.b.set_filters(too_many), std::invalid_argument);
}

TEST(InProcessBus, AFullReceiveRingDropsAndCounts) {
  Bus t;
  for (std::size_t i = 0; i < InProcessEndpoint::kRxCapacity + 5; ++i)
    t.a.send(standard_frame(0x100, {static_cast<std::uint8_t>(i)}));
  EXPECT_EQ(t.b.counters().rx_dropped, 5U);
  TimedFrame f;
  std::size_t n = 0;
  while (t.b.receive(f)) ++n;
  EXPECT_EQ(n, InProcessEndpoint::kRxCapacity);
}

TEST(InProcessBus, DropInjectionLosesExactlyTheMatchingFrames) {
  Bus t;
  t.bus.drop_next({0x185, 0x7FF}, 2);
  EXPECT_EQ(t.a.send(standard_frame(0x185, {1})), SendResult::kOk) << "the sender cannot tell";
  t.a.send(standard_frame(0x186, {2}));
  t.a.send(standard_frame(0x185, {3}));
  t.a.send(standard_frame(0x185, {4}));
  TimedFrame f;
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.frame.data[0], 2);
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.frame.data[0], 4);
  EXPECT_FALSE(t.b.receive(f));
  EXPECT_EQ(t.bus.dropped_by_injection(), 2U);
}

TEST(InProcessBus, DelayInjectionDeliversLaterWithTheLaterTime) {
  Bus t;
  t.bus.delay_next({0x185, 0x7FF}, 1, 1500);
  t.a.send(standard_frame(0x185, {1}));
  t.a.send(standard_frame(0x186, {2}));
  TimedFrame f;
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.frame.data[0], 2) << "the undelayed frame overtakes";
  EXPECT_FALSE(t.b.receive(f));
  t.clock.advance_ns(1499);
  EXPECT_FALSE(t.b.receive(f));
  t.clock.advance_ns(1);
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.frame.data[0], 1);
  EXPECT_EQ(f.t_ns, 1'001'500);
}

TEST(InProcessBus, FullTransmitQueueRefusesWithoutBlocking) {
  Bus t;
  t.a.set_tx_result(SendResult::kNoBuffers);
  EXPECT_EQ(t.a.send(standard_frame(0x1, {})), SendResult::kNoBuffers);
  t.a.set_tx_result(SendResult::kWouldBlock);
  EXPECT_EQ(t.a.send(standard_frame(0x1, {})), SendResult::kWouldBlock);
  TimedFrame f;
  EXPECT_FALSE(t.b.receive(f)) << "a refused frame does not reach the bus";
  EXPECT_EQ(t.a.counters().tx_no_buffers, 1U);
  EXPECT_EQ(t.a.counters().tx_would_block, 1U);
  EXPECT_EQ(t.a.send_attempts(), 2U);
  t.a.set_tx_result(SendResult::kOk);
  EXPECT_EQ(t.a.send(standard_frame(0x1, {})), SendResult::kOk);
  EXPECT_TRUE(t.b.receive(f));
}

TEST(InProcessBus, BusOffStopsTrafficUntilRestart) {
  Bus t;
  t.bus.set_bus_off();
  EXPECT_EQ(t.bus.state(), BusState::kBusOff);
  TimedFrame f;
  ASSERT_TRUE(t.a.receive(f));
  EXPECT_TRUE(f.frame.error());
  EXPECT_TRUE(decode_error_frame(f.frame).bus_off);
  EXPECT_EQ(t.a.counters().rx_error_frames, 1U);
  EXPECT_EQ(t.a.send(standard_frame(0x1, {})), SendResult::kDown);
  ASSERT_TRUE(t.b.receive(f));  // b's bus-off report
  EXPECT_FALSE(t.b.receive(f));
  t.bus.restart();
  EXPECT_EQ(t.bus.state(), BusState::kErrorActive);
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_TRUE(decode_error_frame(f.frame).restarted);
  EXPECT_EQ(t.a.send(standard_frame(0x1, {})), SendResult::kOk);
}

TEST(InProcessBus, ErrorPassiveAndWarningReportsKeepTrafficGoing) {
  Bus t;
  t.bus.set_error_warning();
  EXPECT_EQ(t.bus.state(), BusState::kErrorWarning);
  t.bus.set_error_passive();
  EXPECT_EQ(t.bus.state(), BusState::kErrorPassive);
  EXPECT_EQ(t.a.send(standard_frame(0x1, {})), SendResult::kOk);
  TimedFrame f;
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_TRUE(decode_error_frame(f.frame).tx_warning);
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_TRUE(decode_error_frame(f.frame).tx_passive);
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_FALSE(f.frame.error());
}

TEST(InProcessBus, FdFramesOnlyOnFdEndpoints) {
  rt::VirtualClock clock;
  InProcessBus bus(clock);
  auto& fd_a = bus.add_endpoint("fd-a", true);
  auto& fd_b = bus.add_endpoint("fd-b", true);
  auto& classic = bus.add_endpoint("classic");
  CanFrame f;
  f.id = 0x123;
  f.flags = kFd | kBrs;
  f.len = 64;
  f.data[63] = 0x5A;
  EXPECT_EQ(classic.send(f), SendResult::kDown) << "a classic controller cannot send FD";
  EXPECT_EQ(fd_a.send(f), SendResult::kOk);
  TimedFrame got;
  ASSERT_TRUE(fd_b.receive(got));
  EXPECT_EQ(got.frame, f);
  EXPECT_FALSE(classic.receive(got));
}

TEST(InProcessBus, SendAndReceiveAllocateNothing) {
  Bus t;
  rt::AllocGuard guard;
  TimedFrame f;
  t.bus.delay_next({0x100, 0x700}, 10, 100);
  guard.arm();
  for (int i = 0; i < 1000; ++i) {
    t.a.send(standard_frame(0x100 + static_cast<std::uint32_t>(i % 0x100), {1, 2, 3}));
    t.clock.advance_ns(10);
    while (t.b.receive(f)) {
    }
  }
  guard.disarm();
  EXPECT_TRUE(rt::AllocGuard::hooks_active());
  EXPECT_EQ(guard.counts().allocations(), 0U);
}

}  // namespace
}  // namespace rtms::drivers::can
