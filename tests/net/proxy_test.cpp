// Two links on 127.0.0.1, a 1 kHz master stream for 5.5 s through a proxy that drops,
// duplicates, reorders and delays by a seeded schedule: the slave's counters must equal
// what the proxy did, exactly. The slave answers every cycle (through the proxy,
// unchanged), so both directions, the echo and the round trip run at the same time.

#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <thread>

#include "net_test_support.hpp"
#include "rtms/net/link.hpp"
#include "udp_proxy.hpp"

namespace rtms::net {
namespace {

using test::wait_until;

double joint0_for(std::uint64_t seq) { return 1e-3 * static_cast<double>(seq % 1000); }

TEST(LinkThroughProxy, CountersMatchTheProxysSeededActionsExactly) {
  constexpr std::uint64_t kSamples = 5500;  // 5.5 s at 1 kHz
  test::TempDir dir;
  const std::string key = dir.write("link.key", test::key_bytes());
  rt::RealClock clock;

  SlaveLink slave(test::loopback_config(key), clock);  // replies to its sender: the proxy
  test::ProxyPlan plan;
  plan.seed = 20240605;
  plan.expected_total = kSamples;
  test::UdpProxy proxy(slave.local_port(), plan);
  LinkConfig mc = test::loopback_config(key);
  mc.dest_address = test::kLoopback;
  mc.dest_port = proxy.port();
  MasterLink master(mc, clock);
  proxy.start();
  slave.start();
  master.start();

  // The slave's rt side: a 1 kHz cycle that takes the newest sample and answers it.
  std::atomic<bool> stop{false};
  std::uint64_t out_of_order = 0, wrong_content = 0, cycles_with_input = 0, last_seq = 0;
  std::thread slave_rt([&] {
    std::int64_t deadline = clock.now_ns();
    Received<MasterSample> in;
    while (!stop.load()) {
      deadline += rt::kNsPerMs;
      clock.sleep_until_ns(deadline);
      if (slave.poll_newest(in)) {
        ++cycles_with_input;
        if (in.meta.seq <= last_seq) ++out_of_order;
        if (in.message.joint_rad[0] != joint0_for(in.meta.seq)) ++wrong_content;
        last_seq = in.meta.seq;
      }
      SlaveFeedback f;
      f.force_n = {0.1, 0.2, 0.3};
      slave.send(f);
    }
  });

  // The master's rt side: 1 kHz on absolute deadlines, one sample per cycle.
  Received<SlaveFeedback> fb;
  std::uint64_t feedbacks = 0;
  std::uint64_t seq = 0;
  std::int64_t deadline = clock.now_ns();
  const auto cycle = [&] {
    deadline += rt::kNsPerMs;
    clock.sleep_until_ns(deadline);
    if (master.poll_newest(fb)) ++feedbacks;
    MasterSample m;
    m.joint_rad[0] = joint0_for(++seq);
    return master.send(m);
  };
  // First the handshake, unimpaired, until both sides have taken a datagram of the
  // other; then, with nothing in flight, the measured stream through the schedule.
  while (master.stats().accepted == 0 || slave.stats().accepted == 0) {
    ASSERT_TRUE(cycle());
    ASSERT_LT(seq, 10'000u) << "the links never bound";
  }
  ASSERT_TRUE(wait_until(
      [&] { return proxy.client_datagrams() == seq && slave.stats().datagrams_received == seq; }));
  const LinkStats base = slave.stats();
  proxy.start_impairing();
  for (std::uint64_t i = 1; i <= kSamples; ++i) ASSERT_TRUE(cycle()) << seq;

  ASSERT_TRUE(wait_until([&] { return proxy.finished(); }));
  proxy.stop();
  const test::ProxyCounts p = proxy.counts();
  const std::uint64_t expect_received = kSamples - p.dropped + p.duplicated;
  ASSERT_TRUE(wait_until([&] {
    return slave.stats().datagrams_received - base.datagrams_received == expect_received;
  })) << slave.summary();
  // Let the slave's rt side take the last sample, then stop it.
  ASSERT_TRUE(wait_until([&] {
    return slave.stats().consumed + slave.stats().rx_ring_drops == slave.stats().accepted;
  }));
  stop.store(true);
  slave_rt.join();

  const LinkStats now = slave.stats();
  // The stream's counters: what changed since the handshake.
  LinkStats s = now;
  s.datagrams_received -= base.datagrams_received;
  s.accepted -= base.accepted;
  s.handshakes -= base.handshakes;
  for (std::size_t r = 0; r < kRejectReasonCount; ++r) s.rejected[r] -= base.rejected[r];
  s.lost -= base.lost;
  s.reordered -= base.reordered;
  std::printf("handshake: %llu samples before the links bound, %llu handshakes at the slave\n",
              static_cast<unsigned long long>(p.passed_before),
              static_cast<unsigned long long>(base.handshakes));
  std::printf(
      "proxy: %llu sent, %llu dropped, %llu duplicated, %llu reordered, %llu delayed, %llu "
      "forwarded, %llu returned\n",
      static_cast<unsigned long long>(kSamples), static_cast<unsigned long long>(p.dropped),
      static_cast<unsigned long long>(p.duplicated), static_cast<unsigned long long>(p.reordered),
      static_cast<unsigned long long>(p.delayed), static_cast<unsigned long long>(p.forwarded),
      static_cast<unsigned long long>(p.returned));
  std::printf("slave, the stream after the handshake:\n%sslave, in all:\n%s", to_string(s).c_str(),
              slave.summary().c_str());
  std::printf("master:\n%s", master.summary().c_str());

  // The schedule did something of every kind (else the test proves less than it says).
  EXPECT_GT(p.dropped, 0u);
  EXPECT_GT(p.duplicated, 0u);
  EXPECT_GT(p.reordered, 0u);
  EXPECT_GT(p.delayed, 0u);
  EXPECT_EQ(p.received, kSamples);
  EXPECT_EQ(p.send_failures, 0u);
  EXPECT_EQ(p.kernel_drops, 0u);
  EXPECT_EQ(master.stats().tx_ring_drops, 0u);
  EXPECT_EQ(master.stats().sent, seq);
  EXPECT_EQ(p.passed_before + p.received, seq);

  EXPECT_EQ(s.datagrams_received, expect_received);
  EXPECT_EQ(s.accepted, kSamples - p.dropped - p.reordered);
  EXPECT_EQ(s.rejected_by(RejectReason::kDuplicate), p.duplicated);
  EXPECT_EQ(s.rejected_by(RejectReason::kOld), p.reordered);
  EXPECT_EQ(s.rejected_total(), p.duplicated + p.reordered);
  EXPECT_EQ(s.lost, p.dropped);
  EXPECT_EQ(s.reordered, p.reordered);
  EXPECT_EQ(s.session_changes, 0u);
  EXPECT_EQ(s.kernel_drops, 0u);
  EXPECT_EQ(s.handshakes, 0u);
  EXPECT_EQ(now.consumed + now.rx_ring_drops, now.accepted);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(wrong_content, 0u);
  EXPECT_GT(cycles_with_input, 0u);

  // The feedback direction passed unchanged; the master saw round trips from echoes.
  const LinkStats m = master.stats();
  EXPECT_EQ(m.rejected_total(), 0u);  // only handshakes before the slave heard the master
  EXPECT_EQ(m.lost, 0u);
  EXPECT_GT(feedbacks, 0u);
  EXPECT_GT(master.rtt_histogram().count(), 0u);
}

}  // namespace
}  // namespace rtms::net
