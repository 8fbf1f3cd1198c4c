// The in-process bus: delivery, filters, bounded rings, and every injection — on the
// untimed bus and on the bit-timed one — and the timed bus's arbitration, frame timing,
// transmit queue bound, saturation and load windows.

#include "rtms/sim/inproc_bus.hpp"

#include <gtest/gtest.h>

#include <limits>

#include <cstdio>
#include <random>
#include <string>

#include "rtms/drivers/can/bit_timing.hpp"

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

// The injections, on the untimed bus and on timed buses at 125 kbit/s and 1 Mbit/s.
class Injections : public ::testing::TestWithParam<std::uint32_t> {
 protected:
  rt::VirtualClock clock{1'000'000};
  InProcessBus bus{clock, InProcessBusConfig{.bitrate_bps = GetParam()}};
  InProcessEndpoint& a = bus.add_endpoint("a");
  InProcessEndpoint& b = bus.add_endpoint("b");
  // Lets a timed bus carry what is queued: 10 ms is more than 40 frames at 125 kbit/s.
  // The untimed bus has delivered at the send already.
  void settle() {
    if (bus.timed()) clock.advance_ns(10 * rt::kNsPerMs);
  }
  [[nodiscard]] std::int64_t frame_ns(const CanFrame& f) const {
    return frame_time_ns(f, GetParam());
  }
};

TEST_P(Injections, DropLosesExactlyTheMatchingFrames) {
  bus.drop_next({0x185, 0x7FF}, 2);
  EXPECT_EQ(a.send(standard_frame(0x185, {1})), SendResult::kOk) << "the sender cannot tell";
  a.send(standard_frame(0x186, {2}));
  a.send(standard_frame(0x185, {3}));
  a.send(standard_frame(0x185, {4}));
  settle();
  TimedFrame f;
  ASSERT_TRUE(b.receive(f));
  EXPECT_EQ(f.frame.data[0], 2);
  ASSERT_TRUE(b.receive(f));
  EXPECT_EQ(f.frame.data[0], 4);
  EXPECT_FALSE(b.receive(f));
  EXPECT_EQ(bus.dropped_by_injection(), 2U);
  EXPECT_EQ(bus.frames_on_bus(), 4U) << "a dropped frame went out all the same";
}

TEST_P(Injections, DelayDeliversLaterWithTheLaterTime) {
  constexpr std::int64_t kDelayNs = 5 * rt::kNsPerMs;
  const CanFrame late = standard_frame(0x185, {1});
  bus.delay_next({0x185, 0x7FF}, 1, kDelayNs);
  a.send(late);
  a.send(standard_frame(0x186, {2}));
  // Timed: 0x185 goes first and arrives kDelayNs after its end of frame.
  const std::int64_t arrival = 1'000'000 + (bus.timed() ? frame_ns(late) : 0) + kDelayNs;
  clock.advance_to_ns(arrival - 1);
  TimedFrame f;
  ASSERT_TRUE(b.receive(f));
  EXPECT_EQ(f.frame.data[0], 2) << "the undelayed frame overtakes";
  EXPECT_FALSE(b.receive(f));
  clock.advance_ns(1);
  ASSERT_TRUE(b.receive(f));
  EXPECT_EQ(f.frame.data[0], 1);
  EXPECT_EQ(f.t_ns, arrival);
  EXPECT_EQ(bus.delayed_by_injection(), 1U);
}

TEST_P(Injections, FullTransmitQueueRefusesWithoutBlocking) {
  a.set_tx_result(SendResult::kNoBuffers);
  EXPECT_EQ(a.send(standard_frame(0x1, {})), SendResult::kNoBuffers);
  a.set_tx_result(SendResult::kWouldBlock);
  EXPECT_EQ(a.send(standard_frame(0x1, {})), SendResult::kWouldBlock);
  settle();
  TimedFrame f;
  EXPECT_FALSE(b.receive(f)) << "a refused frame does not reach the bus";
  EXPECT_EQ(a.counters().tx_no_buffers, 1U);
  EXPECT_EQ(a.counters().tx_would_block, 1U);
  EXPECT_EQ(a.send_attempts(), 2U);
  a.set_tx_result(SendResult::kOk);
  EXPECT_EQ(a.send(standard_frame(0x1, {})), SendResult::kOk);
  settle();
  EXPECT_TRUE(b.receive(f));
}

TEST_P(Injections, BusOffStopsTrafficUntilRestart) {
  // Timed: a frame on the wire and one queued behind it when the bus goes off; neither
  // arrives, not even after the restart.
  a.send(standard_frame(0x10, {1}));
  a.send(standard_frame(0x11, {2}));
  TimedFrame f;
  if (bus.timed()) {
    clock.advance_ns(1);  // 0x10 is on the wire
    EXPECT_FALSE(b.receive(f));
  } else {
    ASSERT_TRUE(b.receive(f));
    ASSERT_TRUE(b.receive(f));
  }
  bus.set_bus_off();
  EXPECT_EQ(bus.state(), BusState::kBusOff);
  ASSERT_TRUE(a.receive(f));
  EXPECT_TRUE(f.frame.error());
  EXPECT_TRUE(decode_error_frame(f.frame).bus_off);
  EXPECT_EQ(a.counters().rx_error_frames, 1U);
  EXPECT_EQ(a.send(standard_frame(0x1, {})), SendResult::kDown);
  EXPECT_EQ(a.tx_queued(), 0U);
  settle();
  ASSERT_TRUE(b.receive(f));  // b's bus-off report
  EXPECT_TRUE(f.frame.error());
  EXPECT_FALSE(b.receive(f));
  bus.restart();
  EXPECT_EQ(bus.state(), BusState::kErrorActive);
  ASSERT_TRUE(b.receive(f));
  EXPECT_TRUE(decode_error_frame(f.frame).restarted);
  EXPECT_EQ(a.send(standard_frame(0x1, {9})), SendResult::kOk);
  settle();
  ASSERT_TRUE(b.receive(f));
  EXPECT_EQ(f.frame.data[0], 9) << "nothing from before the bus-off comes back";
  EXPECT_FALSE(b.receive(f));
}

TEST_P(Injections, ErrorPassiveAndWarningReportsKeepTrafficGoing) {
  bus.set_error_warning();
  EXPECT_EQ(bus.state(), BusState::kErrorWarning);
  bus.set_error_passive();
  EXPECT_EQ(bus.state(), BusState::kErrorPassive);
  EXPECT_EQ(a.send(standard_frame(0x1, {})), SendResult::kOk);
  settle();
  TimedFrame f;
  ASSERT_TRUE(b.receive(f));
  EXPECT_TRUE(decode_error_frame(f.frame).tx_warning);
  ASSERT_TRUE(b.receive(f));
  EXPECT_TRUE(decode_error_frame(f.frame).tx_passive);
  ASSERT_TRUE(b.receive(f));
  EXPECT_FALSE(f.frame.error());
}

TEST_P(Injections, SendAndReceiveAllocateNothing) {
  rt::AllocGuard guard;
  TimedFrame f;
  bus.delay_next({0x100, 0x700}, 10, 100);
  guard.arm();
  std::uint64_t received = 0;
  for (int i = 0; i < 1000; ++i) {
    a.send(standard_frame(0x100 + static_cast<std::uint32_t>(i % 0x100), {1, 2, 3}));
    clock.advance_ns(bus.timed() ? rt::kNsPerMs : 10);  // > one 3-byte frame at 125 kbit/s
    while (b.receive(f)) ++received;
    (void)bus.load();
  }
  guard.disarm();
  EXPECT_TRUE(rt::AllocGuard::hooks_active());
  EXPECT_EQ(guard.counts().allocations(), 0U);
  EXPECT_EQ(received, 1000U);
}

INSTANTIATE_TEST_SUITE_P(Bitrates, Injections, ::testing::Values(0U, 125'000U, 1'000'000U),
                         [](const ::testing::TestParamInfo<std::uint32_t>& i) {
                           return i.param == 0 ? std::string("untimed")
                                               : std::to_string(i.param) + "bps";
                         });

CanFrame extended_frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  CanFrame f = standard_frame(0, bytes);
  f.id = id;
  f.flags = kExtended;
  return f;
}

// A timed bus at 1 Mbit/s with four nodes and a listener.
struct TimedBus {
  static constexpr std::uint32_t kBitrate = 1'000'000;
  explicit TimedBus(std::size_t tx_queue = InProcessBusConfig::kDefaultTxQueueFrames)
      : bus(clock, InProcessBusConfig{.bitrate_bps = kBitrate, .tx_queue_frames = tx_queue}) {}
  rt::VirtualClock clock{1'000'000};
  InProcessBus bus;
  InProcessEndpoint& a = bus.add_endpoint("a");
  InProcessEndpoint& b = bus.add_endpoint("b");
  InProcessEndpoint& c = bus.add_endpoint("c");
  InProcessEndpoint& d = bus.add_endpoint("d");
  InProcessEndpoint& listener = bus.add_endpoint("listener");
};

TEST(TimedBus, SimultaneousFramesWinArbitrationByIdentifier) {
  TimedBus t;
  const CanFrame a1 = standard_frame(0x300, {1});
  const CanFrame a2 = standard_frame(0x100, {2});  // behind 0x300 in a's FIFO
  const CanFrame b1 = extended_frame((0x181U << 18) | 0x5, {3});
  const CanFrame c1 = standard_frame(0x181, {4});
  const CanFrame d1 = standard_frame(0x080, {});
  // All sent at the same instant, in the worst order for the bus.
  t.a.send(a1);
  t.a.send(a2);
  t.b.send(b1);
  t.c.send(c1);
  t.d.send(d1);
  t.clock.advance_ns(rt::kNsPerMs);
  // SYNC first; standard 0x181 before the extended frame of the same base id; a's
  // 0x100 waits behind a's own 0x300 (one FIFO per node).
  const CanFrame expected[] = {d1, c1, b1, a1, a2};
  std::int64_t end_ns = 1'000'000;
  TimedFrame f;
  for (const CanFrame& e : expected) {
    ASSERT_TRUE(t.listener.receive(f));
    EXPECT_EQ(f.frame, e) << std::hex << "got 0x" << f.frame.id << ", expected 0x" << e.id;
    end_ns += frame_time_ns(e, TimedBus::kBitrate);
    EXPECT_EQ(f.t_ns, end_ns) << std::hex << "0x" << e.id;
  }
  EXPECT_FALSE(t.listener.receive(f));
}

TEST(TimedBus, RemoteFramesLoseToDataFramesAndWinOverExtendedOnes) {
  TimedBus t;
  CanFrame remote = standard_frame(0x181, {});
  remote.flags = kRtr;
  remote.len = 8;
  const CanFrame data = standard_frame(0x181, {1});
  const CanFrame ext = extended_frame(0x181U << 18, {2});  // extension bits all dominant
  t.a.send(ext);
  t.b.send(remote);
  t.c.send(data);
  t.clock.advance_ns(rt::kNsPerMs);
  // Data: RTR dominant beats the remote frame's recessive RTR. Remote against extended:
  // RTR and SRR both recessive, then IDE dominant (standard) wins.
  const CanFrame expected[] = {data, remote, ext};
  TimedFrame f;
  for (const CanFrame& e : expected) {
    ASSERT_TRUE(t.listener.receive(f));
    EXPECT_EQ(f.frame, e) << "got 0x" << std::hex << f.frame.id << " flags " << +f.frame.flags;
  }
}

TEST(TimedBus, DelayedFramesKeepTheRingInTimeOrder) {
  TimedBus t;
  const CanFrame first = standard_frame(0x185, {1});
  const CanFrame second = standard_frame(0x186, {2, 2, 2, 2, 2, 2, 2, 2});
  t.bus.delay_next({0x185, 0x7FF}, 1, 10'000);  // due long before `second` ends
  t.a.send(first);
  t.b.send(second);
  t.clock.advance_ns(rt::kNsPerMs);
  const std::int64_t end1 = 1'000'000 + frame_time_ns(first, TimedBus::kBitrate);
  TimedFrame f;
  ASSERT_TRUE(t.listener.receive(f));
  EXPECT_EQ(f.frame, first);
  EXPECT_EQ(f.t_ns, end1 + 10'000);
  ASSERT_TRUE(t.listener.receive(f));
  EXPECT_EQ(f.frame, second);
  EXPECT_EQ(f.t_ns, end1 + frame_time_ns(second, TimedBus::kBitrate));
}

TEST(TimedBus, ArbitrationAmongRandomSimultaneousFramesIsByArbitrationField) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::uint32_t> id(0, kStandardIdMask);
  std::bernoulli_distribution coin(0.5);
  for (int round = 0; round < 200; ++round) {
    TimedBus t;
    InProcessEndpoint* nodes[] = {&t.a, &t.b, &t.c, &t.d};
    for (InProcessEndpoint* n : nodes) {
      const std::uint32_t base = id(rng);
      n->send(coin(rng) ? standard_frame(base, {}) : extended_frame((base << 18) | id(rng), {}));
    }
    t.clock.advance_ns(rt::kNsPerMs);
    TimedFrame prev;
    TimedFrame f;
    ASSERT_TRUE(t.listener.receive(prev));
    for (int k = 1; k < 4; ++k) {
      ASSERT_TRUE(t.listener.receive(f));
      const std::uint32_t prev_base = prev.frame.extended() ? prev.frame.id >> 18 : prev.frame.id;
      const std::uint32_t base = f.frame.extended() ? f.frame.id >> 18 : f.frame.id;
      ASSERT_LE(prev_base, base) << round;
      if (prev_base == base && prev.frame.extended() == f.frame.extended()) {
        ASSERT_LE(prev.frame.id, f.frame.id) << round;
      }
      if (prev_base == base) {
        ASSERT_FALSE(prev.frame.extended() && !f.frame.extended()) << round;
      }
      prev = f;
    }
  }
}

TEST(TimedBus, ReceiveStampsAreSpacedByTheFrameTime) {
  TimedBus t;
  const CanFrame tpdo = standard_frame(0x181, {0x37, 0x02, 0, 0, 0, 0, 0, 0});  // 123 bits
  ASSERT_EQ(frame_time_ns(tpdo, TimedBus::kBitrate), 123'000);
  for (int i = 0; i < 5; ++i) ASSERT_EQ(t.a.send(tpdo), SendResult::kOk);
  TimedFrame f;
  t.clock.advance_ns(123'000 - 1);
  EXPECT_FALSE(t.b.receive(f)) << "nothing arrives before its end of frame";
  t.clock.advance_ns(1);
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.t_ns, 1'123'000);
  EXPECT_FALSE(t.b.receive(f));
  t.clock.advance_ns(rt::kNsPerMs);
  for (int k = 2; k <= 5; ++k) {
    ASSERT_TRUE(t.b.receive(f));
    EXPECT_EQ(f.t_ns, 1'000'000 + k * 123'000);
  }
  EXPECT_EQ(t.bus.busy_ns(), 5 * 123'000);
  EXPECT_EQ(t.bus.frames_on_bus(), 5U);
  // A send on an idle bus starts at the send, not at the previous end.
  t.clock.advance_ns(7'777);
  const std::int64_t sent = t.clock.now_ns();
  t.c.send(standard_frame(0x000, {}));  // 53 bits
  t.clock.advance_ns(rt::kNsPerMs);
  ASSERT_TRUE(t.b.receive(f));
  EXPECT_EQ(f.t_ns, sent + 53'000);
}

TEST(TimedBus, NextEventIsTheNextStartOrEndOfAFrame) {
  TimedBus t;
  constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();
  EXPECT_EQ(t.bus.next_event_ns(), kNever) << "an idle bus has nothing to do";
  const CanFrame tpdo = standard_frame(0x181, {0x37, 0x02, 0, 0, 0, 0, 0, 0});  // 123 bits
  ASSERT_EQ(t.a.send(tpdo), SendResult::kOk);
  ASSERT_EQ(t.b.send(tpdo), SendResult::kOk);
  // Queued at 1 ms: arbitration is decided once the clock has passed that instant.
  EXPECT_EQ(t.bus.next_event_ns(), 1'000'001);
  t.clock.advance_to_ns(t.bus.next_event_ns());
  t.bus.pump();
  EXPECT_EQ(t.bus.next_event_ns(), 1'123'000) << "the winner's end of frame";
  t.clock.advance_to_ns(t.bus.next_event_ns());
  t.bus.pump();
  EXPECT_EQ(t.bus.next_event_ns(), 1'123'001) << "the loser starts once the bus is free";
  t.clock.advance_to_ns(t.bus.next_event_ns());
  t.bus.pump();
  EXPECT_EQ(t.bus.next_event_ns(), 1'246'000);
  t.clock.advance_to_ns(t.bus.next_event_ns());
  t.bus.pump();
  EXPECT_EQ(t.bus.next_event_ns(), kNever);
  TimedFrame f;
  int received = 0;
  while (t.listener.receive(f)) ++received;
  EXPECT_EQ(received, 2);
  // Off, the bus has no events: its queues are gone and nothing starts.
  ASSERT_EQ(t.a.send(tpdo), SendResult::kOk);
  t.bus.set_bus_off();
  EXPECT_EQ(t.bus.next_event_ns(), kNever);
}

TEST(TimedBus, ASaturatedBusCarriesNoMoreThanBitrateOverFrameBits) {
  // Three nodes keep their queues full for one second of virtual time.
  for (const bool random_data : {false, true}) {
    TimedBus t;
    std::mt19937 rng(3);
    std::uniform_int_distribution<int> byte(0, 255);
    InProcessEndpoint* senders[] = {&t.a, &t.b, &t.c};
    const std::int64_t t0 = t.clock.now_ns();
    std::uint64_t received = 0;
    std::uint64_t bits = 0;
    TimedFrame f;
    bool done = false;
    while (!done) {
      for (std::size_t k = 0; k < 3; ++k) {
        CanFrame frame = standard_frame(0x555, {0x55, 0x55, 0x55, 0x55, 0x55, 0x55, 0x55, 0x55});
        frame.id = 0x555 + static_cast<std::uint32_t>(k);
        if (random_data)
          for (std::size_t i = 0; i < 8; ++i) frame.data[i] = static_cast<std::uint8_t>(byte(rng));
        while (senders[k]->send(frame) == SendResult::kOk) {
        }
      }
      t.clock.advance_ns(50 * rt::kNsPerUs);
      while (t.listener.receive(f)) {
        if (f.t_ns > t0 + rt::kNsPerS) {
          done = true;
          break;
        }
        ++received;
        bits += frame_bits(f.frame);
      }
    }
    // 1 s of bus: the bits carried fit in 1e6 bit times, so 8-byte standard frames of at
    // least 111 bits are at most 1e6 / 111 a second (0x555…0x557 with 0x55 data: 112…114).
    EXPECT_LE(bits, TimedBus::kBitrate);
    EXPECT_GE(bits, TimedBus::kBitrate - 135) << "saturated: idle at most one frame's time";
    EXPECT_LE(received, TimedBus::kBitrate / frame_bits_unstuffed(false, 8));
    EXPECT_GE(received, TimedBus::kBitrate / frame_bits_worst_case(false, 8));
    const BusLoadStats load = t.bus.load();
    EXPECT_GE(load.windows, 1000U);
    EXPECT_NEAR(load.max, 1.0, 1e-12);
    EXPECT_GT(load.mean, 0.999);
    EXPECT_GT(t.a.counters().tx_no_buffers, 0U) << "the queues were kept full";
    if (!random_data) {
      EXPECT_LE(received, TimedBus::kBitrate / 112);
      std::printf("saturated 1 Mbit/s, 112-114-bit frames: %llu frames/s\n",
                  static_cast<unsigned long long>(received));
    } else {
      std::printf("saturated 1 Mbit/s, random 8-byte frames: %llu frames/s\n",
                  static_cast<unsigned long long>(received));
    }
  }
}

TEST(TimedBus, TheTransmitQueueIsBounded) {
  TimedBus t(4);
  for (int i = 0; i < 4; ++i)
    EXPECT_EQ(t.a.send(standard_frame(0x100, {static_cast<std::uint8_t>(i)})), SendResult::kOk);
  EXPECT_EQ(t.a.tx_queued(), 4U);
  EXPECT_EQ(t.a.send(standard_frame(0x100, {4})), SendResult::kNoBuffers);
  EXPECT_EQ(t.a.send(standard_frame(0x100, {5})), SendResult::kNoBuffers);
  EXPECT_EQ(t.b.send(standard_frame(0x101, {})), SendResult::kOk) << "one queue per node";
  EXPECT_EQ(t.a.counters().tx_no_buffers, 2U);
  EXPECT_EQ(t.a.counters().tx_frames, 4U);
  EXPECT_EQ(t.bus.tx_queue_full(), 2U);
  // The first frame goes on the wire and leaves the queue: one place frees.
  t.clock.advance_ns(1);
  TimedFrame f;
  EXPECT_FALSE(t.listener.receive(f));
  EXPECT_EQ(t.a.tx_queued(), 3U);
  t.clock.advance_ns(frame_time_ns(standard_frame(0x100, {0}), TimedBus::kBitrate));
  ASSERT_TRUE(t.listener.receive(f));
  EXPECT_EQ(f.frame.data[0], 0);
  EXPECT_EQ(t.a.send(standard_frame(0x100, {6})), SendResult::kOk);
  EXPECT_EQ(t.a.send(standard_frame(0x100, {7})), SendResult::kOk);
  EXPECT_EQ(t.a.send(standard_frame(0x100, {8})), SendResult::kNoBuffers);
  EXPECT_THROW(InProcessBus(t.clock, InProcessBusConfig{.bitrate_bps = 1, .tx_queue_frames = 0}),
               std::invalid_argument);
  EXPECT_THROW(InProcessBus(t.clock, InProcessBusConfig{.tx_queue_frames = 65}),
               std::invalid_argument);
}

TEST(TimedBus, LoadPerWindowIsBusyTimeOverTheWindow) {
  TimedBus t;  // windows of 1 ms from t = 1 ms
  const CanFrame zeros = standard_frame(0x000, {0, 0, 0, 0, 0, 0, 0, 0});  // 127 bits
  for (int i = 0; i < 3; ++i) t.a.send(zeros);                             // 381 µs in window 0
  t.clock.advance_ns(2 * rt::kNsPerMs);                                    // window 1 idle
  BusLoadStats l = t.bus.load();
  EXPECT_EQ(l.windows, 2U);
  EXPECT_NEAR(l.max, 0.381, 1e-12);
  EXPECT_NEAR(l.mean, 0.1905, 1e-12);
  EXPECT_NEAR(l.last, 0.0, 1e-12);
  // A frame across the end of window 2: 27 µs in it, 100 µs in window 3.
  t.clock.advance_ns(rt::kNsPerMs - 27'000);
  t.a.send(zeros);
  t.clock.advance_ns(rt::kNsPerMs);
  l = t.bus.load();
  EXPECT_EQ(l.windows, 3U) << "window 3 has not ended";
  EXPECT_NEAR(l.last, 0.027, 1e-12);
  t.clock.advance_ns(rt::kNsPerMs);
  l = t.bus.load();
  EXPECT_EQ(l.windows, 4U);
  EXPECT_NEAR(l.last, 0.100, 1e-12);
  EXPECT_NEAR(l.max, 0.381, 1e-12);
  EXPECT_NEAR(l.mean, (0.381 + 0.127) / 4, 1e-12);
  EXPECT_EQ(t.bus.busy_ns(), 4 * 127'000);
  // A long idle spell closes its windows at once, each with load 0.
  t.clock.advance_ns(10 * rt::kNsPerS);
  l = t.bus.load();
  EXPECT_EQ(l.windows, 10'004U);
  EXPECT_NEAR(l.mean, 0.508 / 10'004, 1e-12);
  t.bus.reset_load();
  t.a.send(zeros);
  t.clock.advance_ns(rt::kNsPerMs);
  l = t.bus.load();
  EXPECT_EQ(l.windows, 1U);
  EXPECT_NEAR(l.max, 0.127, 1e-12);
}

TEST(TimedBus, UntimedBusHasNoLoadAndNoQueue) {
  rt::VirtualClock clock;
  InProcessBus bus(clock);
  auto& a = bus.add_endpoint("a");
  auto& b = bus.add_endpoint("b");
  EXPECT_FALSE(bus.timed());
  for (int i = 0; i < 100; ++i) EXPECT_EQ(a.send(standard_frame(0x1, {})), SendResult::kOk);
  EXPECT_EQ(a.tx_queued(), 0U);
  TimedFrame f;
  ASSERT_TRUE(b.receive(f));
  EXPECT_EQ(f.t_ns, 0) << "instant: stamped with the send time";
  EXPECT_EQ(bus.busy_ns(), 0);
}

TEST(TimedBus, FdFramesAreRefusedOnTheClassicTimedBus) {
  rt::VirtualClock clock;
  InProcessBus bus(clock, InProcessBusConfig{.bitrate_bps = 500'000});
  auto& fd_a = bus.add_endpoint("fd-a", true);
  CanFrame f;
  f.id = 0x123;
  f.flags = kFd;
  f.len = 12;
  EXPECT_EQ(fd_a.send(f), SendResult::kDown);
  EXPECT_EQ(fd_a.send(standard_frame(0x123, {1})), SendResult::kOk);
}

}  // namespace
}  // namespace rtms::drivers::can
