// CAN frames, filters and SocketCAN error frames.

#include "rtms/drivers/can/frame.hpp"

#include <gtest/gtest.h>

#include "rtms/drivers/can/error_frame.hpp"
#include "rtms/drivers/can/transport.hpp"

namespace rtms::drivers::can {
namespace {

TEST(CanFrame, EqualityIgnoresBytesPastTheLength) {
  CanFrame a = standard_frame(0x123, {1, 2});
  CanFrame b = a;
  b.data[5] = 0xEE;
  EXPECT_EQ(a, b);
  b.data[1] = 3;
  EXPECT_NE(a, b);
  CanFrame r = a;
  r.flags |= kRtr;
  CanFrame r2 = r;
  r2.data[0] = 9;  // an RTR carries no data
  EXPECT_EQ(r, r2);
  EXPECT_NE(a, r);
}

TEST(CanFrame, StandardFrameTruncatesToEightBytesAndElevenBits) {
  const CanFrame f = standard_frame(0x1FFF, {1, 2, 3, 4, 5, 6, 7, 8, 9});
  EXPECT_EQ(f.id, 0x7FFU);
  EXPECT_EQ(f.len, 8);
}

TEST(CanFrame, Validity) {
  CanFrame f = standard_frame(0x7FF, {});
  EXPECT_TRUE(valid(f));
  f.id = 0x800;
  EXPECT_FALSE(valid(f)) << "11-bit id out of range";
  f.flags = kExtended;
  EXPECT_TRUE(valid(f));
  f.id = 0x2000'0000;
  EXPECT_FALSE(valid(f)) << "29-bit id out of range";
  CanFrame fd;
  fd.flags = kFd | kBrs;
  fd.len = 12;
  EXPECT_TRUE(valid(fd));
  fd.len = 13;
  EXPECT_FALSE(valid(fd)) << "13 is not an FD length";
  fd.len = 8;
  fd.flags |= kRtr;
  EXPECT_FALSE(valid(fd)) << "FD has no remote frames";
  CanFrame c = standard_frame(0x1, {1, 2, 3, 4, 5, 6, 7, 8});
  c.len8_dlc = 12;
  EXPECT_TRUE(valid(c));
  c.len = 7;
  EXPECT_FALSE(valid(c)) << "len8_dlc only with 8 bytes";
  CanFrame brs = standard_frame(0x1, {});
  brs.flags = kBrs;
  EXPECT_FALSE(valid(brs)) << "BRS only on FD";
  for (std::size_t n : {0U, 8U, 12U, 16U, 20U, 24U, 32U, 48U, 64U})
    EXPECT_TRUE(valid_fd_len(n)) << n;
  for (std::size_t n : {9U, 11U, 33U, 63U, 65U}) EXPECT_FALSE(valid_fd_len(n)) << n;
}

TEST(CanFilter, PassesByMaskAndFormat) {
  const CanFilter filters[] = {{0x180, 0x780, false}, {0x1234567, 0x1FFFFFFF, true}};
  EXPECT_TRUE(passes(filters, standard_frame(0x185, {})));
  EXPECT_FALSE(passes(filters, standard_frame(0x205, {})));
  CanFrame ext;
  ext.flags = kExtended;
  ext.id = 0x185;
  EXPECT_FALSE(passes(filters, ext)) << "a standard filter does not pass an extended frame";
  ext.id = 0x1234567;
  EXPECT_TRUE(passes(filters, ext));
  CanFrame rtr = standard_frame(0x185, {});
  rtr.flags |= kRtr;
  EXPECT_FALSE(passes(filters, rtr));
  CanFrame err;
  err.flags = kError;
  err.id = err::kBusOff;
  EXPECT_TRUE(passes(filters, err)) << "error frames are not filtered";
  EXPECT_TRUE(passes({}, standard_frame(0x7FF, {}))) << "no filters: everything";
}

TEST(ErrorFrame, DecodesClassesControllerBitsAndCounters) {
  CanFrame f;
  f.flags = kError;
  f.len = 8;
  f.id = err::kController | err::kBusOff | err::kCounters;
  f.data[1] = err::kCtrlTxPassive | err::kCtrlRxWarning;
  f.data[6] = 130;
  f.data[7] = 97;
  const BusErrorInfo i = decode_error_frame(f);
  EXPECT_TRUE(i.controller);
  EXPECT_TRUE(i.bus_off);
  EXPECT_TRUE(i.tx_passive);
  EXPECT_TRUE(i.rx_warning);
  EXPECT_FALSE(i.rx_passive);
  EXPECT_FALSE(i.restarted);
  EXPECT_TRUE(i.counters_valid);
  EXPECT_EQ(i.tx_error_count, 130);
  EXPECT_EQ(i.rx_error_count, 97);
  EXPECT_FALSE(decode_error_frame(standard_frame(0x40, {0, 0xFF})).bus_off)
      << "a data frame is not an error frame";
}

TEST(ErrorFrame, MakeAndDecodeRoundTrip) {
  BusErrorInfo in;
  in.controller = true;
  in.rx_passive = true;
  in.tx_warning = true;
  in.restarted = true;
  in.counters_valid = true;
  in.tx_error_count = 7;
  in.rx_error_count = 200;
  const CanFrame f = make_error_frame(in);
  EXPECT_TRUE(f.error());
  EXPECT_EQ(f.len, 8);
  const BusErrorInfo out = decode_error_frame(f);
  EXPECT_TRUE(out.rx_passive && out.tx_warning && out.restarted && out.controller);
  EXPECT_FALSE(out.bus_off || out.tx_passive || out.rx_warning);
  EXPECT_EQ(out.tx_error_count, 7);
  EXPECT_EQ(out.rx_error_count, 200);
}

TEST(ErrorFrame, BusStateTransitions) {
  BusErrorInfo warning, passive, off, restarted, active;
  warning.rx_warning = true;
  passive.tx_passive = true;
  off.bus_off = true;
  restarted.restarted = true;
  active.back_to_active = true;
  EXPECT_EQ(next_bus_state(BusState::kErrorActive, warning), BusState::kErrorWarning);
  EXPECT_EQ(next_bus_state(BusState::kErrorWarning, passive), BusState::kErrorPassive);
  EXPECT_EQ(next_bus_state(BusState::kErrorPassive, warning), BusState::kErrorPassive)
      << "a warning report does not lift error passive";
  EXPECT_EQ(next_bus_state(BusState::kErrorPassive, off), BusState::kBusOff);
  EXPECT_EQ(next_bus_state(BusState::kBusOff, passive), BusState::kBusOff)
      << "only a restart leaves bus-off";
  EXPECT_EQ(next_bus_state(BusState::kBusOff, restarted), BusState::kErrorActive);
  EXPECT_EQ(next_bus_state(BusState::kErrorPassive, active), BusState::kErrorActive);
}

TEST(SendResult, Names) {
  EXPECT_EQ(to_string(SendResult::kOk), "ok");
  EXPECT_EQ(to_string(SendResult::kWouldBlock), "would-block");
  EXPECT_EQ(to_string(SendResult::kNoBuffers), "no-buffers");
  EXPECT_EQ(to_string(SendResult::kDown), "down");
  EXPECT_EQ(to_string(BusState::kBusOff), "bus-off");
}

}  // namespace
}  // namespace rtms::drivers::can
