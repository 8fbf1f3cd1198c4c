// The CANopen master pieces: NMT, SYNC, heartbeat, EMCY, the SDO client's expedited
// transfers (segmented ones: sdo_test.cpp), PDO packing, the shared bus, and one node's
// start-up against a fake node.

#include "rtms/drivers/canopen/canopen.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "can_rig.hpp"
#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/pdo.hpp"
#include "rtms/drivers/canopen/sdo.hpp"
#include "rtms/drivers/canopen/startup.hpp"
#include "rtms/sim/inproc_bus.hpp"

namespace rtms::drivers::canopen {
namespace {

using can::standard_frame;

TEST(Nmt, FramesAndHeartbeats) {
  EXPECT_EQ(nmt_frame(NmtCommand::kResetCommunication, 5), standard_frame(0x000, {0x82, 5}));
  EXPECT_EQ(nmt_frame(NmtCommand::kStart, 0), standard_frame(0x000, {0x01, 0}));
  EXPECT_EQ(heartbeat_frame(3, NmtState::kOperational), standard_frame(0x703, {0x05}));
  EXPECT_EQ(decode_heartbeat(standard_frame(0x703, {0x00})), NmtState::kBootUp);
  EXPECT_EQ(decode_heartbeat(standard_frame(0x703, {0x85})), NmtState::kOperational)
      << "bit 7 is the node-guarding toggle";
  EXPECT_EQ(decode_heartbeat(standard_frame(0x77F, {0x7F})), NmtState::kPreOperational);
  EXPECT_FALSE(decode_heartbeat(standard_frame(0x703, {0x06})));
  EXPECT_FALSE(decode_heartbeat(standard_frame(0x703, {0x05, 0})));
  EXPECT_FALSE(decode_heartbeat(standard_frame(0x700, {0x05}))) << "node 0 has no heartbeat";
  EXPECT_FALSE(decode_heartbeat(standard_frame(0x183, {0x05})));
  EXPECT_EQ(to_string(NmtState::kStopped), "stopped");
}

TEST(Nmt, WhoSendsWhat) {
  const std::uint8_t master = 127;
  for (const std::uint32_t id : {0x000U, 0x080U, 0x205U, 0x305U, 0x405U, 0x505U, 0x605U, 0x77FU})
    EXPECT_TRUE(sent_by_master(standard_frame(id, {}), master)) << std::hex << id;
  for (const std::uint32_t id : {0x085U, 0x185U, 0x285U, 0x385U, 0x485U, 0x585U, 0x705U})
    EXPECT_FALSE(sent_by_master(standard_frame(id, {}), master)) << std::hex << id;
}

TEST(Sync, CounterRunsFromOneToTheOverflowValue) {
  SyncProducer plain;
  EXPECT_EQ(plain.next(), standard_frame(0x080, {}));
  SyncProducer counted(3);
  EXPECT_EQ(counted.next(), standard_frame(0x080, {1}));
  EXPECT_EQ(counted.next(), standard_frame(0x080, {2}));
  EXPECT_EQ(counted.next(), standard_frame(0x080, {3}));
  EXPECT_EQ(counted.next(), standard_frame(0x080, {1}));
  EXPECT_EQ(SyncProducer(1).counter_overflow(), 0) << "1 is not a valid overflow value";
  EXPECT_EQ(SyncProducer(241).counter_overflow(), 0);
}

TEST(Heartbeat, ProducerBeatsOncePerPeriodAndOnceAfterAStall) {
  HeartbeatProducer p(127, 100);
  EXPECT_TRUE(p.poll(0));
  EXPECT_FALSE(p.poll(99));
  ASSERT_TRUE(p.poll(100));
  EXPECT_EQ(*p.poll(1000), heartbeat_frame(127, NmtState::kOperational));
  EXPECT_FALSE(p.poll(1050)) << "no burst after the stall";
  HeartbeatProducer off(127, 0);
  EXPECT_FALSE(off.poll(0));
}

TEST(Heartbeat, ConsumerExpiresByTheFramesOwnStamps) {
  HeartbeatConsumer c;
  EXPECT_EQ(c.check(0), HeartbeatConsumer::Verdict::kNotStarted);
  c.start(1000, 300);
  EXPECT_EQ(c.check(1300), HeartbeatConsumer::Verdict::kAlive);
  EXPECT_EQ(c.check(1301), HeartbeatConsumer::Verdict::kExpired);
  // A heartbeat that arrived at 1200 but was drained only now keeps the node alive
  // until 1500: a late drain is not a silent node.
  c.on_heartbeat(NmtState::kOperational, 1200);
  EXPECT_EQ(c.check(1500), HeartbeatConsumer::Verdict::kAlive);
  EXPECT_EQ(c.check(1501), HeartbeatConsumer::Verdict::kExpired);
  EXPECT_EQ(c.state(), NmtState::kOperational);
  EXPECT_EQ(c.count(), 1U);
}

TEST(Emcy, DecodesCodeRegisterAndManufacturerBytes) {
  const auto e = decode_emcy(standard_frame(0x083, {0x10, 0x23, 0x03, 1, 2, 3, 4, 5}));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->error_code, 0x2310);
  EXPECT_EQ(e->error_register, 0x03);
  EXPECT_EQ(e->manufacturer[4], 5);
  EXPECT_FALSE(decode_emcy(standard_frame(0x080, {0x10, 0x23, 0x03}))) << "that is SYNC";
  EXPECT_FALSE(decode_emcy(standard_frame(0x083, {0x10, 0x23}))) << "too short";
  Emcy back;
  back.error_code = 0x8130;
  back.error_register = 0x11;
  EXPECT_EQ(decode_emcy(emcy_frame(4, back))->error_code, 0x8130);
  EXPECT_EQ(emcy_frame(4, back).id, 0x084U);
  EXPECT_EQ(emcy_description(0x0000), "error reset or no error");
  EXPECT_EQ(emcy_description(0x2310), "current");
  EXPECT_EQ(emcy_description(0x3210), "voltage: DC link over-voltage");
  EXPECT_EQ(emcy_description(0x3220), "voltage: DC link under-voltage");
  EXPECT_EQ(emcy_description(0x3280), "voltage");
  EXPECT_EQ(emcy_description(0x4210), "temperature: excess temperature device");
  EXPECT_EQ(emcy_description(0x4310), "temperature: excess temperature drive");
  EXPECT_EQ(emcy_description(0x43F0), "temperature");
  EXPECT_EQ(emcy_description(0x8130), "communication: life guard or heartbeat error");
  EXPECT_EQ(emcy_description(0x8250), "protocol: RPDO timeout");
  EXPECT_EQ(emcy_description(0x8611), "monitoring: following error");
  EXPECT_EQ(emcy_description(0xFF42), "device specific");
}

Emcy emcy_of(std::uint16_t code, std::uint8_t error_register) {
  Emcy e;
  e.error_code = code;
  e.error_register = error_register;
  return e;
}

TEST(Emcy, TheGenericBitMakesAnErrorAndItsAbsenceAWarning) {
  const std::vector<std::uint16_t> none;
  EXPECT_EQ(classify_emcy(emcy_of(0x2310, 0x03), none), EmcyClass::kError) << "generic, current";
  EXPECT_EQ(classify_emcy(emcy_of(0xFF42, 0x81), none), EmcyClass::kError);
  EXPECT_EQ(classify_emcy(emcy_of(0x4210, 0x00), none), EmcyClass::kWarning) << "register 0";
  EXPECT_EQ(classify_emcy(emcy_of(0x4210, 0x08), none), EmcyClass::kWarning)
      << "temperature without generic: no error active";
  EXPECT_EQ(classify_emcy(emcy_of(0x0000, 0x00), none), EmcyClass::kReset);
  EXPECT_EQ(classify_emcy(emcy_of(0x0000, 0x01), none), EmcyClass::kReset)
      << "a reset whose register still shows other errors is still a reset";
}

TEST(Emcy, AConfiguredWarningCodeIsAWarningWhateverTheRegister) {
  const std::vector<std::uint16_t> warnings{0x43F0, 0x8100};
  EXPECT_EQ(classify_emcy(emcy_of(0x43F0, 0x03), warnings), EmcyClass::kWarning)
      << "FAULHABER's temperature warning sets bits 0 and 1";
  EXPECT_EQ(classify_emcy(emcy_of(0x8100, 0x11), warnings), EmcyClass::kWarning);
  EXPECT_EQ(classify_emcy(emcy_of(0x8110, 0x11), warnings), EmcyClass::kError)
      << "only the listed codes";
  EXPECT_EQ(classify_emcy(emcy_of(0x0000, 0x00), std::vector<std::uint16_t>{0x0000}),
            EmcyClass::kReset);
}

TEST(Emcy, DescribedWithCodeNameAndRegisterBits) {
  LogLine line;
  describe_emcy(line, emcy_of(0x4210, 0x09), EmcyClass::kWarning);
  EXPECT_EQ(line.text(),
            "EMCY warning 0x4210 (temperature: excess temperature device), error register 0x09 "
            "(generic, temperature)");
  LogLine zero;
  describe_emcy(zero, emcy_of(0x0000, 0x00), EmcyClass::kReset);
  EXPECT_EQ(zero.text(), "EMCY reset 0x0000 (error reset or no error), error register 0x00");
}

TEST(Sdo, DownloadRequestsCarryTheSizeInTheCommandByte) {
  EXPECT_EQ(sdo_download_request(5, 0x6060, 0, 10, 1),
            standard_frame(0x605, {0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0}));
  EXPECT_EQ(sdo_download_request(5, 0x1017, 0, 100, 2),
            standard_frame(0x605, {0x2B, 0x17, 0x10, 0x00, 0x64, 0, 0, 0}));
  EXPECT_EQ(sdo_download_request(5, 0x1A00, 2, 0x60640020, 4),
            standard_frame(0x605, {0x23, 0x00, 0x1A, 0x02, 0x20, 0x00, 0x64, 0x60}));
  EXPECT_EQ(sdo_upload_request(5, 0x6061, 0),
            standard_frame(0x605, {0x40, 0x61, 0x60, 0, 0, 0, 0, 0}));
}

TEST(Sdo, ClientCompletesAbortsAndTimesOut) {
  SdoClient c(5, 1000);
  c.start_download(0x1017, 0, 100, 2, 0);
  EXPECT_EQ(c.status(), SdoStatus::kBusy);
  c.on_frame(standard_frame(0x586, {0x60, 0x17, 0x10, 0, 0, 0, 0, 0}));
  EXPECT_EQ(c.status(), SdoStatus::kBusy) << "another node's answer";
  c.on_frame(standard_frame(0x585, {0x60, 0x17, 0x10, 0, 0, 0, 0, 0}));
  EXPECT_EQ(c.status(), SdoStatus::kDone);

  c.start_upload(0x6061, 0, 0);
  c.on_frame(standard_frame(0x585, {0x4F, 0x61, 0x60, 0x00, 0x0A, 0xEE, 0xEE, 0xEE}));
  EXPECT_EQ(c.status(), SdoStatus::kDone);
  EXPECT_EQ(c.value(), 10U) << "a 1-byte answer ignores the padding";
  EXPECT_EQ(c.value_size(), 1);

  c.start_upload(0x6064, 0, 0);
  c.on_frame(standard_frame(0x585, {0x42, 0x64, 0x60, 0x00, 1, 2, 3, 4}));
  EXPECT_EQ(c.value(), 0x04030201U) << "size not indicated: 4 bytes";

  c.start_download(0x6060, 0, 10, 1, 0);
  c.on_frame(standard_frame(0x585, {0x80, 0x60, 0x60, 0x00, 0x11, 0x00, 0x09, 0x06}));
  EXPECT_EQ(c.status(), SdoStatus::kAborted);
  EXPECT_EQ(c.abort_code(), 0x06090011U);
  EXPECT_EQ(sdo_abort_text(c.abort_code()), "sub-index does not exist");

  c.start_download(0x6060, 0, 10, 1, 5000);
  c.on_frame(standard_frame(0x585, {0x60, 0x61, 0x60, 0, 0, 0, 0, 0}));
  EXPECT_EQ(c.status(), SdoStatus::kProtocol) << "an answer for another object";

  c.start_download(0x6060, 0, 10, 1, 5000);
  EXPECT_FALSE(c.poll(5999));
  const auto abort = c.poll(6000);
  ASSERT_TRUE(abort);
  EXPECT_EQ(c.status(), SdoStatus::kTimedOut);
  EXPECT_EQ(*abort, sdo_abort(0x605, 0x6060, 0, sdo::kAbortTimeout));
  EXPECT_FALSE(c.poll(7000)) << "the abort goes out once";
}

TEST(Pdo, MappingWordsAndPacking) {
  const PdoLayout l{{0x6041, 0, 16}, {0x6064, 0, 32}, {0x6077, 0, 16}};
  EXPECT_EQ(l.bytes(), 8);
  EXPECT_EQ(l.mapping_word(1), 0x60640020U);
  const PdoEntry e = PdoLayout::from_mapping_word(0x60770010);
  EXPECT_EQ(e.index, 0x6077);
  EXPECT_EQ(e.bits, 16);
  can::CanFrame f = l.frame(0x185);
  EXPECT_EQ(f.len, 8);
  l.put(f, 0, 0x0237);
  l.put(f, 1, static_cast<std::uint32_t>(-123456));
  l.put(f, 2, static_cast<std::uint16_t>(-250));
  EXPECT_EQ(f, standard_frame(0x185, {0x37, 0x02, 0xC0, 0x1D, 0xFE, 0xFF, 0x06, 0xFF}));
  EXPECT_EQ(l.get(f, 0), 0x0237U);
  EXPECT_EQ(l.get_signed(f, 1), -123456);
  EXPECT_EQ(l.get_signed(f, 2), -250);
  EXPECT_EQ(l.get(f, 2), 0xFF06U);
  EXPECT_THROW((PdoLayout{{0x6040, 0, 12}}), std::invalid_argument);
  EXPECT_THROW((PdoLayout{{1, 0, 32}, {2, 0, 32}, {3, 0, 8}}), std::invalid_argument);
}

struct CanopenBusTest : ::testing::Test {
  rt::VirtualClock clock{0};
  can::InProcessBus wire{clock};
  can::InProcessEndpoint& master = wire.add_endpoint("can0");
  can::InProcessEndpoint& device = wire.add_endpoint("device");
  CanopenBus bus{std::make_unique<testing::BorrowedTransport>(master), clock, BusConfig{}};
};

struct Collect final : NodeSink {
  std::vector<can::TimedFrame> frames;
  void on_frame(const can::TimedFrame& f) noexcept override { frames.push_back(f); }
};

TEST_F(CanopenBusTest, DispatchesByNodeAndFiltersTheRest) {
  Collect five, six;
  bus.attach(5, five, "a");
  bus.attach(6, six, "b");
  device.send(standard_frame(0x185, {1}));
  device.send(standard_frame(0x706, {5}));
  device.send(standard_frame(0x187, {1}));  // no one's: the filters keep it out
  device.send(standard_frame(0x080, {}));   // another master's SYNC
  bus.poll();
  ASSERT_EQ(five.frames.size(), 1U);
  EXPECT_EQ(five.frames[0].frame.id, 0x185U);
  ASSERT_EQ(six.frames.size(), 1U);
  EXPECT_EQ(bus.health().unhandled_frames, 0U);
  EXPECT_THROW(bus.attach(5, six, "c"), std::invalid_argument);
  try {
    bus.attach(5, six, "cia406 encoder 1");
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("already used by a"), std::string::npos) << e.what();
  }
  EXPECT_THROW(bus.attach(127, six, "c"), std::invalid_argument) << "the master's own id";
  EXPECT_THROW(bus.attach(0, six, "c"), std::invalid_argument);
  bus.detach(5);
  device.send(standard_frame(0x185, {1}));
  bus.poll();
  EXPECT_EQ(five.frames.size(), 1U);
}

TEST_F(CanopenBusTest, SendsTheMasterHeartbeatAndCountsSyncs) {
  Collect sink;
  bus.attach(5, sink, "a");
  bus.poll();
  can::TimedFrame f;
  ASSERT_TRUE(device.receive(f));
  EXPECT_EQ(f.frame, heartbeat_frame(127, NmtState::kOperational));
  clock.advance_ns(5 * rt::kNsPerMs);  // half the default 10 ms
  bus.poll();
  EXPECT_FALSE(device.receive(f));
  clock.advance_ns(5 * rt::kNsPerMs);
  bus.poll();
  EXPECT_TRUE(device.receive(f));
  EXPECT_EQ(bus.sync_cycles(), 0U);
  bus.send_sync();
  EXPECT_EQ(bus.sync_cycles(), 1U);
  EXPECT_EQ(bus.last_sync_ns(), clock.now_ns());
  ASSERT_TRUE(device.receive(f));
  EXPECT_EQ(f.frame, standard_frame(0x080, {}));
  bus.claim_sync("servo");
  EXPECT_NO_THROW(bus.claim_sync("servo"));
  EXPECT_THROW(bus.claim_sync("other"), std::invalid_argument);
}

TEST_F(CanopenBusTest, TracksTheControllerStateFromErrorFrames) {
  Collect sink;
  bus.attach(5, sink, "a");
  wire.set_error_warning();
  bus.poll();
  EXPECT_EQ(bus.health().state, can::BusState::kErrorWarning);
  wire.set_error_passive();
  bus.poll();
  EXPECT_EQ(bus.health().passive_events, 1U);
  EXPECT_FALSE(bus.health().off());
  wire.set_bus_off();
  bus.poll();
  EXPECT_TRUE(bus.health().off());
  EXPECT_EQ(bus.health().bus_off_events, 1U);
  EXPECT_EQ(bus.send(standard_frame(0x205, {})), can::SendResult::kDown);
  EXPECT_TRUE(bus.health().transport_down);
  wire.restart();
  bus.poll();
  EXPECT_EQ(bus.health().state, can::BusState::kErrorActive);
  EXPECT_EQ(bus.health().restarts, 1U);
  EXPECT_EQ(bus.send(standard_frame(0x205, {})), can::SendResult::kOk);
  EXPECT_FALSE(bus.health().off());
  master.set_tx_result(can::SendResult::kNoBuffers);
  bus.send(standard_frame(0x205, {}));
  EXPECT_EQ(bus.health().tx_failures, 1U);
}

TEST_F(CanopenBusTest, OnePollTakesAtMostItsBudget) {
  BusConfig small;
  small.max_frames_per_poll = 10;
  small.master_heartbeat_ns = 0;
  CanopenBus b(std::make_unique<testing::BorrowedTransport>(master), clock, small);
  Collect sink;
  b.attach(5, sink, "a");
  for (int i = 0; i < 25; ++i) device.send(standard_frame(0x185, {}));
  b.poll();
  EXPECT_EQ(sink.frames.size(), 10U);
  EXPECT_EQ(b.health().truncated_polls, 1U);
  b.poll();
  b.poll();
  EXPECT_EQ(sink.frames.size(), 25U);
}

// A bare node with one application object to check.
class TestNode final : public SimCanopenNode {
 public:
  TestNode(can::Transport& ep, const rt::Clock& clock, std::uint8_t node)
      : SimCanopenNode(ep, clock, node) {
    define(0x6001, 0, 262144, 4);
  }

 protected:
  void on_sync(std::int64_t) override {}
};

struct NodeStartupTest : CanopenBusTest {
  TestNode node{device, clock, 5};
  struct Route final : NodeSink {
    NodeStartup* s = nullptr;
    void on_frame(const can::TimedFrame& f) noexcept override { s->on_frame(f); }
  } route;
  NodeStartup startup{5, StartupTimeouts{50 * rt::kNsPerMs, 5 * rt::kNsPerMs, 10 * rt::kNsPerMs}};
  NodeStartupTest() {
    route.s = &startup;
    bus.attach(5, route, "test");
  }
  void cycle() {
    bus.poll();
    startup.step(bus, clock.now_ns());
    clock.advance_ns(200 * rt::kNsPerUs);
    node.step();
    clock.advance_ns(800 * rt::kNsPerUs);
  }
  bool run(int max) {
    for (int k = 0; k < max && !startup.done() && !startup.failed(); ++k) cycle();
    return startup.done();
  }
};

TEST_F(NodeStartupTest, ResetsConfiguresAndStartsANode) {
  startup.add_write(0x1017, 0, 20, 2);
  startup.add_write(0x1800, 2, 1, 1);
  startup.add_verify(0x6001, 0, 262144, 4);
  startup.begin();
  ASSERT_TRUE(run(100)) << to_string(startup.error());
  EXPECT_EQ(node.resets_received(), 1);
  EXPECT_EQ(node.get(0x1017, 0), 20U);
  EXPECT_EQ(node.get(0x1800, 2), 1U);
  EXPECT_EQ(node.nmt_state(), NmtState::kOperational);
  EXPECT_EQ(startup.boot_ups(), 1U);
}

TEST_F(NodeStartupTest, AnAbortFailsTheStepAndKeepsTheCode) {
  startup.add_write(0x1017, 0, 20, 2);
  startup.add_write(0x2000, 0, 1, 1);  // the node has no 0x2000
  startup.begin();
  EXPECT_FALSE(run(100));
  EXPECT_EQ(startup.error(), StartupError::kSdoAborted);
  EXPECT_EQ(startup.abort_code(), sdo::kAbortNoObject);
  EXPECT_EQ(startup.current_step().index, 0x2000);
}

TEST_F(NodeStartupTest, ASilentNodeFailsWithNoBootUp) {
  node.set_silent(true);
  startup.add_write(0x1017, 0, 20, 2);
  startup.begin();
  EXPECT_FALSE(run(200));
  EXPECT_EQ(startup.error(), StartupError::kNoBootUp);
}

TEST_F(NodeStartupTest, ACheckThatNeverHoldsFailsAfterItsTimeout) {
  startup.add_verify(0x6001, 0, 4096, 4);
  startup.begin();
  EXPECT_FALSE(run(200));
  EXPECT_EQ(startup.error(), StartupError::kVerifyFailed);
  EXPECT_EQ(startup.read_value(), 262144U);
}

TEST_F(NodeStartupTest, ANodeThatStopsAnsweringTimesOut) {
  startup.add_write(0x1017, 0, 20, 2);
  startup.add_write(0x1800, 2, 1, 1);
  startup.begin();
  for (int k = 0; k < 4; ++k) cycle();  // reset, boot-up, first write
  node.set_silent(true);
  EXPECT_FALSE(run(100));
  EXPECT_EQ(startup.error(), StartupError::kSdoTimeout);
}

TEST_F(NodeStartupTest, ARebootWhileConfiguringStartsTheConfigurationOver) {
  startup.add_write(0x1017, 0, 20, 2);
  startup.add_write(0x1800, 2, 1, 1);
  startup.add_write(0x1800, 2, 1, 1);
  startup.add_write(0x1800, 2, 1, 1);
  startup.begin();
  for (int k = 0; k < 5; ++k) cycle();
  node.reboot();  // forgets 0x1017 = 20
  ASSERT_TRUE(run(100));
  EXPECT_EQ(node.get(0x1017, 0), 20U) << "configured again after the reboot";
  EXPECT_EQ(startup.boot_ups(), 2U);
}

}  // namespace
}  // namespace rtms::drivers::canopen
