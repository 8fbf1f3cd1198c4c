// The link end to end on 127.0.0.1: both directions, the echo and its round trip, the
// allow-list, reply-to-sender, ring overflow and tx gaps, restarts, the text codec, the
// set-up errors, the allocation-free rt side, and timeout → HOLD → recovery on the
// virtual clock. These suites run threads (the link's), so they carry the "threaded"
// label and run under TSan.

#include "rtms/net/link.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "net_test_support.hpp"
#include "rtms/net/wire.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/rt/supervisor.hpp"

namespace rtms::net {
namespace {

using test::TempDir;
using test::UdpSocket;
using test::wait_until;

MasterSample sample(double base) {
  MasterSample m;
  for (std::size_t i = 0; i < kMasterJoints; ++i)
    m.joint_rad[i] = base + 0.01 * static_cast<double>(i);
  m.buttons = 1;
  m.state = PeerState::kRunning;
  return m;
}

SlaveFeedback feedback(double fx) {
  SlaveFeedback f;
  f.force_n = {fx, -0.5, 0.25};
  f.has_master_torque = true;
  f.master_torque_nm = {0.1, 0.2, 0.3};
  f.joint_rad = {0.0, 0.1, 0.2, 0.3, 0.4, 0.5};
  f.state = PeerState::kRunning;
  return f;
}

class LinkTest : public ::testing::Test {
 protected:
  TempDir dir_;
  std::string key_file_ = dir_.write("link.key", test::key_bytes());
  rt::RealClock clock_;

  LinkConfig slave_config() { return test::loopback_config(key_file_); }
  LinkConfig master_config(std::uint16_t slave_port) {
    LinkConfig c = test::loopback_config(key_file_);
    c.dest_address = test::kLoopback;
    c.dest_port = slave_port;
    return c;
  }
};

TEST_F(LinkTest, MasterAndSlaveExchangeSamplesFeedbackAndEchoes) {
  SlaveLink slave(slave_config(), clock_);
  MasterLink master(master_config(slave.local_port()), clock_);
  slave.start();
  master.start();
  EXPECT_NE(master.session_id(), slave.session_id());

  ASSERT_TRUE(master.send(sample(0.5)));
  Received<MasterSample> in;
  ASSERT_TRUE(wait_until([&] { return slave.poll_newest(in); }));
  EXPECT_EQ(in.message.joint_rad, sample(0.5).joint_rad);
  EXPECT_EQ(in.message.buttons, 1);
  EXPECT_EQ(in.message.state, PeerState::kRunning);
  EXPECT_EQ(in.meta.session_id, master.session_id());
  EXPECT_EQ(in.meta.seq, 1u);
  EXPECT_LE(in.meta.sent_ns, in.rx_ns);  // one clock on one machine

  // The slave replies to the sender it accepted, echoing the sample it consumed.
  ASSERT_TRUE(slave.send(feedback(1.0)));
  Received<SlaveFeedback> fb;
  ASSERT_TRUE(wait_until([&] { return master.poll_newest(fb); }));
  EXPECT_EQ(fb.message.force_n, feedback(1.0).force_n);
  EXPECT_TRUE(fb.message.has_master_torque);
  EXPECT_EQ(fb.message.master_torque_nm, feedback(1.0).master_torque_nm);
  EXPECT_EQ(fb.message.joint_rad, feedback(1.0).joint_rad);
  EXPECT_EQ(fb.message.echo.master_session_id, master.session_id());
  EXPECT_EQ(fb.message.echo.master_seq, 1u);
  EXPECT_EQ(fb.message.echo.master_sent_ns, in.meta.sent_ns);
  EXPECT_EQ(fb.message.echo.slave_rx_ns, in.rx_ns);
  EXPECT_EQ(fb.meta.session_id, slave.session_id());

  // One round trip, measured on the master from its own send time.
  ASSERT_EQ(master.rtt_histogram().count(), 1u);
  EXPECT_GE(master.rtt_histogram().max_ns(), fb.rx_ns - in.meta.sent_ns);
  EXPECT_EQ(slave.rtt_histogram().count(), 0u);
  // A second feedback echoing the same sample is no new round trip.
  ASSERT_TRUE(slave.send(feedback(2.0)));
  ASSERT_TRUE(wait_until([&] { return master.poll_newest(fb); }));
  EXPECT_EQ(fb.message.force_n[0], 2.0);
  EXPECT_EQ(master.rtt_histogram().count(), 1u);

  const LinkStats s = slave.stats();
  EXPECT_EQ(s.datagrams_received, 1u);
  EXPECT_EQ(s.accepted, 1u);
  EXPECT_EQ(s.rejected_total(), 0u);
  EXPECT_EQ(s.consumed, 1u);
  EXPECT_EQ(s.sent, 2u);
  EXPECT_EQ(slave.rx_age_histogram().count(), 1u);
  const LinkStats m = master.stats();
  EXPECT_EQ(m.sent, 1u);
  EXPECT_EQ(m.accepted, 2u);
  EXPECT_EQ(m.tx_pushed, 1u);
  EXPECT_NE(master.summary().find("rtt: n 1"), std::string::npos) << master.summary();
}

TEST_F(LinkTest, FeedbackBeforeAnySenderHasNoDestinationAndIsCounted) {
  SlaveLink slave(slave_config(), clock_);
  slave.start();
  ASSERT_TRUE(slave.send(feedback(0.0)));
  ASSERT_TRUE(wait_until([&] { return slave.stats().tx_no_destination == 1; }));
  EXPECT_EQ(slave.stats().sent, 0u);
}

TEST_F(LinkTest, SourcesOffTheAllowListAreRefusedAsPeer) {
  UdpSocket allowed;
  UdpSocket stranger;
  LinkConfig c = slave_config();
  c.allowed_peers = {{test::kLoopback, allowed.port()}};
  SlaveLink slave(c, clock_);
  slave.start();
  const Authenticator auth{Key(test::key_bytes())};
  std::array<std::uint8_t, kMasterSampleBytes> p{};
  encode({42, 1, 0}, sample(0.1), &auth, p);
  ASSERT_TRUE(stranger.send_to(slave.local_port(), p));
  ASSERT_TRUE(wait_until([&] { return slave.stats().datagrams_received == 1; }));
  EXPECT_EQ(slave.stats().rejected_by(RejectReason::kPeer), 1u);
  // The same bytes from the allowed port pass (the stranger's copy never reached the
  // sequence check, so this is no duplicate).
  ASSERT_TRUE(allowed.send_to(slave.local_port(), p));
  ASSERT_TRUE(wait_until([&] { return slave.stats().accepted == 1; }));

  // An entry without a port admits every port of its address.
  LinkConfig any_port = slave_config();
  any_port.allowed_peers = {{test::kLoopback, 0}};
  SlaveLink open(any_port, clock_);
  open.start();
  ASSERT_TRUE(stranger.send_to(open.local_port(), p));
  ASSERT_TRUE(wait_until([&] { return open.stats().accepted == 1; }));
  LinkConfig other_host = slave_config();
  other_host.allowed_peers = {{"127.0.0.2", 0}};
  SlaveLink closed(other_host, clock_);
  closed.start();
  ASSERT_TRUE(stranger.send_to(closed.local_port(), p));
  ASSERT_TRUE(wait_until([&] { return closed.stats().datagrams_received == 1; }));
  EXPECT_EQ(closed.stats().rejected_by(RejectReason::kPeer), 1u);
}

TEST_F(LinkTest, AFullRxRingDropsAndCountsAndTheRtSideKeepsTheNewest) {
  SlaveLink slave(slave_config(), clock_);
  MasterLink master(master_config(slave.local_port()), clock_);
  slave.start();
  master.start();
  constexpr std::uint64_t kSent = SlaveLink::kRxRingCapacity + 20;
  for (std::uint64_t i = 1; i <= kSent; ++i) {
    // Keep the master's own tx ring from filling: a refused push would skip a number.
    ASSERT_TRUE(wait_until([&] {
      const LinkStats m = master.stats();
      return m.tx_pushed - m.sent < MasterLink::kTxRingCapacity / 2;
    }));
    ASSERT_TRUE(master.send(sample(0.001 * static_cast<double>(i))));
  }
  ASSERT_TRUE(wait_until([&] { return slave.stats().accepted == kSent; }));
  LinkStats s = slave.stats();
  EXPECT_EQ(s.rx_ring_drops, 20u);
  Received<MasterSample> in;
  ASSERT_TRUE(slave.poll_newest(in));
  // The ring kept the oldest 256: the newest of them is seq 256.
  EXPECT_EQ(in.meta.seq, SlaveLink::kRxRingCapacity);
  s = slave.stats();
  EXPECT_EQ(s.consumed, SlaveLink::kRxRingCapacity);
  EXPECT_EQ(s.superseded, SlaveLink::kRxRingCapacity - 1);
  EXPECT_FALSE(slave.poll_newest(in));
}

TEST_F(LinkTest, TxRingDropsBecomeSequenceGapsThePeerCountsAsLost) {
  SlaveLink slave(slave_config(), clock_);
  MasterLink master(master_config(slave.local_port()), clock_);
  slave.start();
  // The master's link thread is not running yet, so its tx ring fills.
  std::uint64_t pushed = 0;
  for (int i = 0; i < 300; ++i) pushed += master.send(sample(0.0)) ? 1u : 0u;
  EXPECT_EQ(pushed, MasterLink::kTxRingCapacity);
  EXPECT_EQ(master.stats().tx_ring_drops, 300u - MasterLink::kTxRingCapacity);
  master.start();
  ASSERT_TRUE(wait_until([&] { return slave.stats().accepted == MasterLink::kTxRingCapacity; }));
  Received<MasterSample> in;
  ASSERT_TRUE(slave.poll_newest(in));
  ASSERT_TRUE(master.send(sample(0.0)));  // seq 301
  ASSERT_TRUE(
      wait_until([&] { return slave.stats().accepted == MasterLink::kTxRingCapacity + 1; }));
  EXPECT_EQ(slave.stats().lost, 300u - MasterLink::kTxRingCapacity);
  ASSERT_TRUE(slave.poll_newest(in));
  EXPECT_EQ(in.meta.seq, 301u);
}

TEST_F(LinkTest, ARestartedMasterIsANewSessionAndItsOldSessionIsRetired) {
  SlaveLink slave(slave_config(), clock_);
  slave.start();
  UdpSocket replayer;
  const Authenticator auth{Key(test::key_bytes())};
  std::array<std::uint8_t, kMasterSampleBytes> old_packet{};
  std::uint64_t first_session = 0;
  {
    MasterLink first(master_config(slave.local_port()), clock_);
    first.start();
    first_session = first.session_id();
    for (int i = 0; i < 10; ++i) ASSERT_TRUE(first.send(sample(0.1)));
    ASSERT_TRUE(wait_until([&] { return slave.stats().accepted == 10; }));
    encode({first_session, 11, 0}, sample(0.1), &auth, old_packet);
  }
  MasterLink second(master_config(slave.local_port()), clock_);
  second.start();
  ASSERT_TRUE(second.send(sample(0.2)));
  ASSERT_TRUE(wait_until([&] { return slave.stats().accepted == 11; }));
  EXPECT_EQ(slave.stats().session_changes, 1u);
  // A valid datagram of the first session, even with a newer sequence, is refused.
  ASSERT_TRUE(replayer.send_to(slave.local_port(), old_packet));
  ASSERT_TRUE(wait_until([&] { return slave.stats().rejected_by(RejectReason::kOld) == 1; }));
  Received<MasterSample> in;
  ASSERT_TRUE(slave.poll_newest(in));
  EXPECT_EQ(in.meta.session_id, second.session_id());
  EXPECT_EQ(in.meta.seq, 1u);
}

TEST_F(LinkTest, TextLinkTalksToASeedStyleProgram) {
  UdpSocket seed_master;
  LinkConfig c = test::loopback_config("");
  c.codec = WireCodec::kText;
  c.insecure_text = true;
  c.allowed_peers = {{test::kLoopback, seed_master.port()}};
  c.text = {',', AngleUnit::kDeg};
  SlaveLink slave(c, clock_);
  EXPECT_EQ(slave.warnings().size(), 2u);  // auth none, insecure text
  slave.start();
  const std::string text = "10,20,30,40,50,60\n";
  ASSERT_TRUE(seed_master.send_to(
      slave.local_port(), {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}));
  Received<MasterSample> in;
  ASSERT_TRUE(wait_until([&] { return slave.poll_newest(in); }));
  EXPECT_NEAR(in.message.joint_rad[2], 30.0 * kDegToRad, 1e-15);
  EXPECT_EQ(in.meta.seq, 1u);
  EXPECT_EQ(in.meta.session_id, 0u);
  SlaveFeedback f;
  f.force_n = {0.5, -1.25, 3.3};
  ASSERT_TRUE(slave.send(f));
  std::array<std::uint8_t, 256> buf{};
  const ssize_t n = seed_master.receive(buf, 30'000);
  ASSERT_GT(n, 0);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(buf.data()), static_cast<std::size_t>(n)),
            "0.5,-1.25,3.3");
  const std::string bad = "10,20,30";
  ASSERT_TRUE(seed_master.send_to(slave.local_port(),
                                  {reinterpret_cast<const std::uint8_t*>(bad.data()), bad.size()}));
  ASSERT_TRUE(wait_until([&] { return slave.stats().rejected_by(RejectReason::kSyntax) == 1; }));
}

TEST_F(LinkTest, SetUpErrorsAreClear) {
  LinkConfig bad = slave_config();
  bad.bind_address = "nowhere";
  bad.poll_timeout_us = -5;
  try {
    SlaveLink l(bad, clock_);
    FAIL() << "an invalid config must throw";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bind_address 'nowhere'"), std::string::npos) << what;
    EXPECT_NE(what.find("poll_timeout_us"), std::string::npos) << what;
  }

  LinkConfig open_key = test::loopback_config(dir_.write("open.key", test::key_bytes(), 0644));
  try {
    SlaveLink l(open_key, clock_);
    FAIL() << "a world-readable key must throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("readable by every user"), std::string::npos) << e.what();
  }

  SlaveLink first(slave_config(), clock_);
  LinkConfig taken = slave_config();
  taken.bind_port = first.local_port();
  try {
    SlaveLink second(taken, clock_);
    FAIL() << "binding a port in use must throw";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("cannot bind UDP 127.0.0.1:" + std::to_string(first.local_port())),
              std::string::npos)
        << what;
  }
}

TEST_F(LinkTest, TheRtSideAllocatesNothing) {
  ASSERT_TRUE(rt::AllocGuard::hooks_active());
  SlaveLink slave(slave_config(), clock_);
  MasterLink master(master_config(slave.local_port()), clock_);
  slave.start();
  master.start();
  // Warm-up: the first exchange (and the reply destination) before the guard is armed.
  ASSERT_TRUE(master.send(sample(0.0)));
  Received<MasterSample> in;
  ASSERT_TRUE(wait_until([&] { return slave.poll_newest(in); }));
  rt::AllocGuard guard;
  std::uint64_t got = 0, got_fb = 0;
  Received<SlaveFeedback> fb;
  // Cycles of 200 µs until both directions have delivered 200 messages (the iteration
  // cap only bounds a broken build).
  std::int64_t deadline = clock_.now_ns();
  guard.arm();
  for (int i = 0; i < 500'000 && (got < 200 || got_fb < 200); ++i) {
    master.send(sample(0.001 * i));
    if (slave.poll_newest(in)) ++got;
    slave.send(feedback(0.0));
    if (master.poll_newest(fb)) ++got_fb;
    deadline += 200 * rt::kNsPerUs;
    clock_.sleep_until_ns(deadline);
  }
  guard.disarm();
  EXPECT_EQ(guard.counts().total(), 0u);
  EXPECT_GE(got, 200u);  // the loop did exercise both receive paths
  EXPECT_GE(got_fb, 200u);
}

// Timeout → HOLD and recovery, on the virtual clock: the link thread stamps arrivals with
// the virtual time and the test alone moves it, so every age is exact.
TEST_F(LinkTest, StaleInputHoldsTheSupervisorAndFreshInputResumesOnTheVirtualClock) {
  rt::VirtualClock vc(10 * rt::kNsPerS);
  SlaveLink slave(slave_config(), vc);
  slave.start();
  UdpSocket master_socket;
  const Authenticator auth{Key(test::key_bytes())};
  std::uint64_t seq = 0;
  const auto send_sample = [&] {
    std::array<std::uint8_t, kMasterSampleBytes> p{};
    // The sender's clock reads 5 ms behind: the age counts from the arrival, not from it.
    encode({77, ++seq, vc.now_ns() - 5 * rt::kNsPerMs}, sample(0.3), &auth, p);
    ASSERT_TRUE(master_socket.send_to(slave.local_port(), p));
    ASSERT_TRUE(wait_until([&] { return slave.stats().accepted == seq; }));
  };

  rt::SupervisorConfig sc;
  sc.input_timeout_ns = 100 * rt::kNsPerMs;
  rt::Supervisor sup(sc);
  // One rt cycle: 1 ms passes, the newest sample's receive time is the input time.
  const auto cycle = [&] {
    vc.advance_ns(rt::kNsPerMs);
    Received<MasterSample> in;
    const bool got = slave.poll_newest(in);
    if (got) sup.note_input(in.rx_ns);
    sup.update(vc.now_ns());
    return got;
  };
  sup.mark_ready(vc.now_ns());
  sup.start(vc.now_ns());
  EXPECT_EQ(sup.state(), rt::SupervisorState::kHold);  // no input yet

  send_sample();
  const std::int64_t rx1_ns = vc.now_ns();
  EXPECT_TRUE(cycle());
  EXPECT_EQ(sup.state(), rt::SupervisorState::kRunning);
  EXPECT_EQ(slave.rx_age_histogram().last_ns(), rt::kNsPerMs);

  // 100 ms of silence is still fresh (age = timeout); the next cycle holds.
  for (int i = 0; i < 99; ++i) {
    EXPECT_FALSE(cycle());
    ASSERT_EQ(sup.state(), rt::SupervisorState::kRunning) << i;
  }
  EXPECT_EQ(vc.now_ns() - rx1_ns, 100 * rt::kNsPerMs);
  EXPECT_FALSE(cycle());
  EXPECT_EQ(sup.state(), rt::SupervisorState::kHold);

  // Input again: the next cycle runs.
  for (int i = 0; i < 50; ++i) cycle();
  EXPECT_EQ(sup.state(), rt::SupervisorState::kHold);
  send_sample();
  EXPECT_TRUE(cycle());
  EXPECT_EQ(sup.state(), rt::SupervisorState::kRunning);

  std::vector<rt::Transition> log;
  rt::Transition t;
  while (sup.pop_transition(t)) log.push_back(t);
  ASSERT_EQ(log.size(), 5u);
  EXPECT_EQ(log[1].reason, rt::Reason::kNoInputYet);
  EXPECT_EQ(log[2].reason, rt::Reason::kInputFresh);
  EXPECT_EQ(log[3].reason, rt::Reason::kInputStale);
  EXPECT_EQ(log[3].detail, 101);  // ms since the sample arrived
  EXPECT_EQ(log[3].t_ns, rx1_ns + 101 * rt::kNsPerMs);
  EXPECT_EQ(log[4].reason, rt::Reason::kInputFresh);
  EXPECT_EQ(slave.rx_age_histogram().count(), 2u);
  EXPECT_EQ(slave.rx_age_histogram().max_ns(), rt::kNsPerMs);
}

}  // namespace
}  // namespace rtms::net
