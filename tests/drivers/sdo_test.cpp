// The SDO client's segmented transfers (CiA 301 §7.2.4.3) frame by frame against
// hand-built answers, the abort codes' names, and the client against SimCanopenNode's
// segmented server over the in-process bus on a virtual clock.

#include "rtms/drivers/canopen/sdo.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "rtms/rt/alloc_guard.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/sim/inproc_bus.hpp"
#include "rtms/sim/sim_node.hpp"

namespace rtms::drivers::canopen {
namespace {

using can::standard_frame;

constexpr std::uint8_t kNode = 5;
constexpr std::uint32_t kToServer = 0x605;
constexpr std::uint32_t kToClient = 0x585;

std::vector<std::uint8_t> counting_bytes(std::size_t n) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>(i % 255 + 1);
  return v;
}

std::span<const std::uint8_t> as_bytes(std::string_view s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

/// An upload segment as CiA 301 lays it out, built here by hand: 000 t nnn c, 7 bytes.
CanFrame upload_segment(bool toggle, std::span<const std::uint8_t> bytes, bool last) {
  CanFrame f = standard_frame(kToClient, {0, 0, 0, 0, 0, 0, 0, 0});
  f.data[0] =
      static_cast<std::uint8_t>((toggle ? 0x10 : 0) | ((7 - bytes.size()) << 1) | (last ? 1 : 0));
  std::copy(bytes.begin(), bytes.end(), f.data.begin() + 1);
  return f;
}

CanFrame upload_segment_request(bool toggle) {
  return standard_frame(kToServer,
                        {static_cast<std::uint8_t>(toggle ? 0x70 : 0x60), 0, 0, 0, 0, 0, 0, 0});
}

/// Plays a server uploading `object` (0x1008:00) to `c`: the initiate response (the size
/// indicated when `indicate`), then a segment per request, each request checked byte by
/// byte. Returns the segments' command bytes.
std::vector<std::uint8_t> serve_upload(SdoClient& c, std::span<const std::uint8_t> object,
                                       bool indicate = true) {
  std::vector<std::uint8_t> sent;
  CanFrame init = standard_frame(
      kToClient, {static_cast<std::uint8_t>(indicate ? 0x41 : 0x40), 0x08, 0x10, 0x00, 0, 0, 0, 0});
  if (indicate) put_le(init, 4, object.size(), 4);
  auto request = c.on_frame(init);
  bool toggle = false;
  std::size_t pos = 0;
  for (;;) {
    if (!request) {
      ADD_FAILURE() << "no segment request after " << pos << " bytes";
      break;
    }
    EXPECT_EQ(*request, upload_segment_request(toggle)) << "after " << pos << " bytes";
    const std::size_t k = std::min<std::size_t>(object.size() - pos, 7);
    const bool last = pos + k == object.size();
    const CanFrame seg = upload_segment(toggle, object.subspan(pos, k), last);
    sent.push_back(seg.data[0]);
    request = c.on_frame(seg);
    pos += k;
    toggle = !toggle;
    if (last) {
      EXPECT_FALSE(request) << "nothing to send after the last segment";
      break;
    }
  }
  return sent;
}

// --- Upload, against hand-built answers ------------------------------------------------

TEST(SdoSegmentedUpload, ReadsA20ByteDeviceNameFrameByFrame) {
  SdoClient c(kNode, 1000);
  EXPECT_EQ(c.start_upload(0x1008, 0, 0),
            standard_frame(0x605, {0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0}));
  // Initiate response: scs 2, e = 0, s = 1; 20 bytes indicated.
  auto r = c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x60, 0, 0, 0, 0, 0, 0, 0})) << "ccs 3, t = 0";
  EXPECT_EQ(c.status(), SdoStatus::kBusy);
  r = c.on_frame(standard_frame(0x585, {0x00, 'H', 'P', '3', 'J', '-', '6', ' '}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x70, 0, 0, 0, 0, 0, 0, 0})) << "t = 1";
  r = c.on_frame(standard_frame(0x585, {0x10, 'j', 'o', 'i', 'n', 't', ' ', 'd'}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x60, 0, 0, 0, 0, 0, 0, 0})) << "t = 0 again";
  // The last: t = 0, n = 1 (byte 7 unused), c = 1.
  r = c.on_frame(standard_frame(0x585, {0x03, 'r', 'i', 'v', 'e', ' ', '1', 0xEE}));
  EXPECT_FALSE(r);
  EXPECT_EQ(c.status(), SdoStatus::kDone);
  EXPECT_EQ(c.text(), "HP3J-6 joint drive 1");
  EXPECT_EQ(c.data().size(), 20U) << "the unused byte is not data";
  EXPECT_EQ(c.value(), 0x4A335048U) << "value(): the first 4 bytes, little-endian";
  EXPECT_EQ(c.value_size(), 4);
}

TEST(SdoSegmentedUpload, ObjectsOf0To256BytesAndTheLastSegmentsNField) {
  struct Case {
    std::size_t size;
    std::size_t segments;
    std::uint8_t last_cs;  // t, n = 7 − bytes in it, c = 1
  };
  for (const Case k : {Case{0, 1, 0x0F}, Case{7, 1, 0x01}, Case{14, 2, 0x11}, Case{20, 3, 0x03},
                       Case{256, 37, 0x07}}) {
    SCOPED_TRACE(k.size);
    SdoClient c(kNode, 1000);
    c.start_upload(0x1008, 0, 0);
    const auto object = counting_bytes(k.size);
    const auto sent = serve_upload(c, object);
    ASSERT_EQ(sent.size(), k.segments);
    EXPECT_EQ(sent.back(), k.last_cs);
    EXPECT_EQ(c.status(), SdoStatus::kDone);
    EXPECT_TRUE(std::equal(c.data().begin(), c.data().end(), object.begin(), object.end()));
    EXPECT_EQ(c.value_size(), std::min<std::size_t>(k.size, 4));
    c.reset();
    EXPECT_EQ(c.data().size(), k.size) << "data() outlives reset()";
  }
}

TEST(SdoSegmentedUpload, SizeNotIndicatedTakesWhatTheSegmentsCarry) {
  SdoClient c(kNode, 1000);
  c.start_upload(0x1008, 0, 0);
  const auto object = counting_bytes(17);
  serve_upload(c, object, false);
  EXPECT_EQ(c.status(), SdoStatus::kDone);
  EXPECT_EQ(c.data().size(), 17U);
}

TEST(SdoSegmentedUpload, AToggleNotAlternatedIsAborted) {
  SdoClient c(kNode, 1000);
  c.start_upload(0x1008, 0, 0);
  c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0}));
  ASSERT_TRUE(c.on_frame(standard_frame(0x585, {0x00, 1, 2, 3, 4, 5, 6, 7})));
  // The second segment repeats t = 0.
  const auto r = c.on_frame(standard_frame(0x585, {0x00, 8, 9, 10, 11, 12, 13, 14}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x03, 0x05}));
  EXPECT_EQ(c.status(), SdoStatus::kProtocol);
  EXPECT_EQ(c.abort_code(), sdo::kAbortToggle);
  EXPECT_TRUE(c.data().empty()) << "no partial data";
  EXPECT_FALSE(c.on_frame(standard_frame(0x585, {0x10, 8, 9, 10, 11, 12, 13, 14})))
      << "the transfer is over";
}

TEST(SdoSegmentedUpload, EachAnswerRestartsTheTimeoutAndASilentServerIsAborted) {
  SdoClient c(kNode, 1000);
  c.start_upload(0x1008, 0, 0);
  ASSERT_TRUE(c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0})));
  EXPECT_FALSE(c.poll(900)) << "the next request goes out at 900: its answer is due at 1900";
  EXPECT_FALSE(c.poll(1000)) << "the start's deadline no longer counts";
  ASSERT_TRUE(c.on_frame(standard_frame(0x585, {0x00, 1, 2, 3, 4, 5, 6, 7})));
  EXPECT_FALSE(c.poll(1800));
  EXPECT_FALSE(c.poll(2799));
  const auto abort = c.poll(2800);
  ASSERT_TRUE(abort);
  EXPECT_EQ(*abort, standard_frame(0x605, {0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05}));
  EXPECT_EQ(c.status(), SdoStatus::kTimedOut);
  EXPECT_EQ(c.abort_code(), sdo::kAbortTimeout);
  EXPECT_FALSE(c.poll(4000)) << "the abort goes out once";
}

TEST(SdoSegmentedUpload, AnObjectLongerThanTheBufferIsAbortedOutOfMemory) {
  SdoClient c(kNode, 1000);
  c.start_upload(0x1008, 0, 0);
  // Indicated: refused at the initiate, before any segment.
  auto r = c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 0x01, 0x01, 0, 0}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x80, 0x08, 0x10, 0x00, 0x05, 0x00, 0x04, 0x05}));
  EXPECT_EQ(c.status(), SdoStatus::kAborted);
  EXPECT_EQ(c.abort_code(), sdo::kAbortOutOfMemory);

  // Not indicated: refused at the segment that would overflow.
  c.start_upload(0x1008, 0, 0);
  r = c.on_frame(standard_frame(0x585, {0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0}));
  bool toggle = false;
  for (int k = 0; k < 36; ++k) {  // 252 bytes
    ASSERT_TRUE(r);
    r = c.on_frame(standard_frame(
        0x585, {static_cast<std::uint8_t>(toggle ? 0x10 : 0x00), 1, 2, 3, 4, 5, 6, 7}));
    toggle = !toggle;
  }
  ASSERT_TRUE(r);
  EXPECT_EQ(c.status(), SdoStatus::kBusy);
  r = c.on_frame(standard_frame(0x585, {0x00, 1, 2, 3, 4, 5, 6, 7}));  // 259 > 256
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, sdo_abort(0x605, 0x1008, 0, sdo::kAbortOutOfMemory));
  EXPECT_EQ(c.status(), SdoStatus::kAborted);
  EXPECT_TRUE(c.data().empty());
}

TEST(SdoSegmentedUpload, ALengthOtherThanIndicatedIsAborted) {
  SdoClient c(kNode, 1000);
  c.start_upload(0x1008, 0, 0);
  c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 10, 0, 0, 0}));
  c.on_frame(standard_frame(0x585, {0x00, 1, 2, 3, 4, 5, 6, 7}));
  // 7 more where 3 were said: too high.
  auto r = c.on_frame(standard_frame(0x585, {0x11, 8, 9, 10, 11, 12, 13, 14}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x80, 0x08, 0x10, 0x00, 0x12, 0x00, 0x07, 0x06}));
  EXPECT_EQ(c.status(), SdoStatus::kProtocol);
  EXPECT_EQ(c.abort_code(), sdo::kAbortLengthTooHigh);

  c.start_upload(0x1008, 0, 0);
  c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0}));
  c.on_frame(standard_frame(0x585, {0x00, 1, 2, 3, 4, 5, 6, 7}));
  // The last segment after 10 of the 20 bytes: too low.
  r = c.on_frame(standard_frame(0x585, {0x19, 8, 9, 10, 0, 0, 0, 0}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x80, 0x08, 0x10, 0x00, 0x13, 0x00, 0x07, 0x06}));
  EXPECT_EQ(c.status(), SdoStatus::kProtocol);
  EXPECT_EQ(c.abort_code(), sdo::kAbortLengthTooLow);
  EXPECT_TRUE(c.data().empty());
}

TEST(SdoSegmentedUpload, AServerAbortOrAWrongSpecifierMidTransferEndsIt) {
  SdoClient c(kNode, 1000);
  c.start_upload(0x1008, 0, 0);
  c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0}));
  // A server's abort mid-transfer: nothing to send back.
  EXPECT_FALSE(c.on_frame(standard_frame(0x585, {0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x06, 0x06})));
  EXPECT_EQ(c.status(), SdoStatus::kAborted);
  EXPECT_EQ(c.abort_code(), 0x06060000U);

  c.start_upload(0x1008, 0, 0);
  c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0}));
  // An initiate response where a segment belongs.
  const auto r = c.on_frame(standard_frame(0x585, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, sdo_abort(0x605, 0x1008, 0, sdo::kAbortCommandSpecifier));
  EXPECT_EQ(c.status(), SdoStatus::kProtocol);
}

TEST(SdoSegmentedUpload, ExpeditedAnswersFillDataToo) {
  SdoClient c(kNode, 1000);
  c.start_upload(0x1009, 0, 0);
  EXPECT_FALSE(c.on_frame(standard_frame(0x585, {0x47, 0x09, 0x10, 0x00, '1', '.', '2', 0xEE})));
  EXPECT_EQ(c.status(), SdoStatus::kDone);
  EXPECT_EQ(c.text(), "1.2") << "3 bytes indicated (n = 1)";
  EXPECT_EQ(c.data().size(), 3U);
  EXPECT_EQ(c.value(), 0x322E31U);
}

TEST(SdoSegmentedUpload, TextStopsAtTheFirstNul) {
  SdoClient c(kNode, 1000);
  c.start_upload(0x1008, 0, 0);
  const std::string_view padded("drive\0\0\0\0\0", 10);
  serve_upload(c, as_bytes(padded));
  EXPECT_EQ(c.data().size(), 10U);
  EXPECT_EQ(c.text(), "drive");
  c.start_upload(0x1008, 0, 0);
  serve_upload(c, as_bytes("no terminator"));
  EXPECT_EQ(c.text(), "no terminator");
  c.start_upload(0x1008, 0, 0);
  EXPECT_EQ(c.text(), "") << "no text while a transfer runs";
}

// --- Download, against hand-built answers -----------------------------------------------

TEST(SdoSegmentedDownload, FramesOf5_7_8And20BytesByteByByte) {
  // Per size: the initiate (ccs 1, e = 0, s = 1, the size in bytes 4…7), then each
  // segment (000 t nnn c) with the server's answer (scs 1, the same t) before the next.
  struct Case {
    std::size_t size;
    std::vector<CanFrame> segments;
  };
  const std::vector<Case> cases = {
      {5, {standard_frame(0x605, {0x05, 1, 2, 3, 4, 5, 0, 0})}},  // n = 2, c
      {7, {standard_frame(0x605, {0x01, 1, 2, 3, 4, 5, 6, 7})}},  // n = 0, c
      {8,
       {standard_frame(0x605, {0x00, 1, 2, 3, 4, 5, 6, 7}),
        standard_frame(0x605, {0x1D, 8, 0, 0, 0, 0, 0, 0})}},  // t, n = 6, c
      {20,
       {standard_frame(0x605, {0x00, 1, 2, 3, 4, 5, 6, 7}),
        standard_frame(0x605, {0x10, 8, 9, 10, 11, 12, 13, 14}),
        standard_frame(0x605, {0x03, 15, 16, 17, 18, 19, 20, 0})}},  // n = 1, c
  };
  for (const Case& k : cases) {
    SCOPED_TRACE(k.size);
    SdoClient c(kNode, 1000);
    const auto bytes = counting_bytes(k.size);
    EXPECT_EQ(c.start_download(0x2100, 1, bytes, 0),
              standard_frame(0x605,
                             {0x21, 0x00, 0x21, 0x01, static_cast<std::uint8_t>(k.size), 0, 0, 0}));
    auto r = c.on_frame(standard_frame(0x585, {0x60, 0x00, 0x21, 0x01, 0, 0, 0, 0}));
    for (std::size_t s = 0; s < k.segments.size(); ++s) {
      ASSERT_TRUE(r) << "segment " << s;
      EXPECT_EQ(*r, k.segments[s]) << "segment " << s;
      EXPECT_EQ(c.status(), SdoStatus::kBusy);
      const auto t = static_cast<std::uint8_t>(s % 2 == 0 ? 0x20 : 0x30);
      r = c.on_frame(standard_frame(0x585, {t, 0, 0, 0, 0, 0, 0, 0}));
    }
    EXPECT_FALSE(r);
    EXPECT_EQ(c.status(), SdoStatus::kDone);
    EXPECT_TRUE(c.data().empty()) << "a download reads nothing";
  }
}

TEST(SdoSegmentedDownload, UpToFourBytesGoExpeditedAndNoneGoesAsOneEmptySegment) {
  SdoClient c(kNode, 1000);
  const std::array<std::uint8_t, 4> four{0x20, 0x00, 0x64, 0x60};
  EXPECT_EQ(c.start_download(0x1A00, 2, four, 0),
            standard_frame(0x605, {0x23, 0x00, 0x1A, 0x02, 0x20, 0x00, 0x64, 0x60}));
  EXPECT_FALSE(c.on_frame(standard_frame(0x585, {0x60, 0x00, 0x1A, 0x02, 0, 0, 0, 0})));
  EXPECT_EQ(c.status(), SdoStatus::kDone);
  const std::array<std::uint8_t, 1> one{10};
  EXPECT_EQ(c.start_download(0x6060, 0, one, 0),
            standard_frame(0x605, {0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0}));

  EXPECT_EQ(c.start_download(0x2100, 1, std::span<const std::uint8_t>{}, 0),
            standard_frame(0x605, {0x21, 0x00, 0x21, 0x01, 0, 0, 0, 0}));
  const auto r = c.on_frame(standard_frame(0x585, {0x60, 0x00, 0x21, 0x01, 0, 0, 0, 0}));
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x0F, 0, 0, 0, 0, 0, 0, 0})) << "n = 7, c";
  EXPECT_FALSE(c.on_frame(standard_frame(0x585, {0x20, 0, 0, 0, 0, 0, 0, 0})));
  EXPECT_EQ(c.status(), SdoStatus::kDone);
}

TEST(SdoSegmentedDownload, AWrongToggleInTheAnswerIsAborted) {
  SdoClient c(kNode, 1000);
  const auto bytes = counting_bytes(20);
  c.start_download(0x2100, 1, bytes, 0);
  ASSERT_TRUE(c.on_frame(standard_frame(0x585, {0x60, 0x00, 0x21, 0x01, 0, 0, 0, 0})));
  ASSERT_TRUE(c.on_frame(standard_frame(0x585, {0x20, 0, 0, 0, 0, 0, 0, 0})));
  const auto r = c.on_frame(standard_frame(0x585, {0x20, 0, 0, 0, 0, 0, 0, 0}));  // t = 0 again
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, standard_frame(0x605, {0x80, 0x00, 0x21, 0x01, 0x00, 0x00, 0x03, 0x05}));
  EXPECT_EQ(c.status(), SdoStatus::kProtocol);
  EXPECT_EQ(c.abort_code(), sdo::kAbortToggle);
}

TEST(SdoSegmentedDownload, ASilentServerMidTransferIsAborted) {
  SdoClient c(kNode, 1000);
  const auto bytes = counting_bytes(20);
  c.start_download(0x2100, 1, bytes, 0);
  ASSERT_TRUE(c.on_frame(standard_frame(0x585, {0x60, 0x00, 0x21, 0x01, 0, 0, 0, 0})));
  EXPECT_FALSE(c.poll(700));
  EXPECT_FALSE(c.poll(1699));
  const auto abort = c.poll(1700);
  ASSERT_TRUE(abort);
  EXPECT_EQ(*abort, sdo_abort(0x605, 0x2100, 1, sdo::kAbortTimeout));
  EXPECT_EQ(c.status(), SdoStatus::kTimedOut);
}

TEST(SdoSegmentedDownload, MoreThanTheBufferDoesNotStart) {
  SdoClient c(kNode, 1000);
  const auto bytes = counting_bytes(SdoClient::kMaxData + 1);
  const CanFrame f = c.start_download(0x2100, 1, bytes, 0);
  EXPECT_EQ(c.status(), SdoStatus::kProtocol);
  EXPECT_EQ(c.abort_code(), sdo::kAbortOutOfMemory);
  EXPECT_EQ(f, sdo_abort(0x605, 0x2100, 1, sdo::kAbortOutOfMemory)) << "harmless if sent";
  EXPECT_FALSE(c.poll(5000)) << "nothing runs";
  const auto fits = counting_bytes(SdoClient::kMaxData);
  c.start_download(0x2100, 1, fits, 0);
  EXPECT_EQ(c.status(), SdoStatus::kBusy);
}

// --- Abort codes ----------------------------------------------------------------------

TEST(SdoAbort, EveryCodeOfCia301Table22HasItsName) {
  const std::vector<std::pair<std::uint32_t, std::string_view>> table = {
      {0x0503'0000, "toggle bit not alternated"},
      {0x0504'0000, "SDO protocol timed out"},
      {0x0504'0001, "client/server command specifier not valid or unknown"},
      {0x0504'0002, "invalid block size (block mode only)"},
      {0x0504'0003, "invalid sequence number (block mode only)"},
      {0x0504'0004, "CRC error (block mode only)"},
      {0x0504'0005, "out of memory"},
      {0x0601'0000, "unsupported access to an object"},
      {0x0601'0001, "attempt to read a write-only object"},
      {0x0601'0002, "attempt to write a read-only object"},
      {0x0602'0000, "object does not exist in the object dictionary"},
      {0x0604'0041, "object cannot be mapped to the PDO"},
      {0x0604'0042,
       "the number and length of the objects to be mapped would exceed the PDO length"},
      {0x0604'0043, "general parameter incompatibility reason"},
      {0x0604'0047, "general internal incompatibility in the device"},
      {0x0606'0000, "access failed due to a hardware error"},
      {0x0607'0010, "data type does not match, length of service parameter does not match"},
      {0x0607'0012, "data type does not match, length of service parameter too high"},
      {0x0607'0013, "data type does not match, length of service parameter too low"},
      {0x0609'0011, "sub-index does not exist"},
      {0x0609'0030, "invalid value for parameter"},
      {0x0609'0031, "value of parameter written too high"},
      {0x0609'0032, "value of parameter written too low"},
      {0x0609'0036, "maximum value is less than minimum value"},
      {0x060A'0023, "resource not available: SDO connection"},
      {0x0800'0000, "general error"},
      {0x0800'0020, "data cannot be transferred or stored to the application"},
      {0x0800'0021,
       "data cannot be transferred or stored to the application because of local control"},
      {0x0800'0022,
       "data cannot be transferred or stored to the application because of the present device "
       "state"},
      {0x0800'0023,
       "object dictionary dynamic generation fails or no object dictionary is present"},
      {0x0800'0024, "no data available"},
  };
  EXPECT_EQ(table.size(), 31U);
  for (const auto& [code, name] : table) EXPECT_EQ(sdo_abort_text(code), name) << std::hex << code;
  for (const std::uint32_t unknown : {0U, 0x0503'0001U, 0x0604'0044U, 0x1234'5678U})
    EXPECT_EQ(sdo_abort_text(unknown), "unknown abort code") << std::hex << unknown;
}

TEST(SdoAbort, MessageCarriesTheCodeInHexAndItsName) {
  EXPECT_EQ(sdo_abort_message(0x0602'0000),
            "0x06020000 (object does not exist in the object dictionary)");
  EXPECT_EQ(sdo_abort_message(0x060A'0023), "0x060A0023 (resource not available: SDO connection)");
  EXPECT_EQ(sdo_abort_message(0x1234'ABCD), "0x1234ABCD (unknown abort code)");
  EXPECT_EQ(sdo_abort_message(0), "0x00000000 (unknown abort code)");
}

// --- Against SimCanopenNode's server, over the in-process bus ----------------------------

constexpr std::string_view kDeviceName = "HP3J-6 joint drive (simulated), rev 2";

class SdoTestNode final : public SimCanopenNode {
 public:
  SdoTestNode(can::Transport& ep, const rt::Clock& clock, std::uint8_t node)
      : SimCanopenNode(ep, clock, node) {
    define(0x6001, 0, 262144, 4);
    define_bytes(0x1008, 0, kDeviceName);
    define_bytes(0x1009, 0, "1.2");
    define_bytes(0x100A, 0, "4.17");
    define_bytes(0x2100, 0, "initial domain", true);
  }

 protected:
  void on_sync(std::int64_t) override {}
};

struct SdoServerTest : ::testing::Test {
  rt::VirtualClock clock{0};
  can::InProcessBus wire{clock};
  can::InProcessEndpoint& master = wire.add_endpoint("can0");
  can::InProcessEndpoint& device = wire.add_endpoint("device");
  SdoTestNode node{device, clock, kNode};
  SdoClient client{kNode, 10 * rt::kNsPerMs};
  int cycles = 0;

  /// Runs a transfer as NodeStartup does, one 1 ms cycle per request: the client's
  /// request and poll, the node's answer 200 µs later, the answer into on_frame, whose
  /// reply goes out at the next cycle. Allocation-free.
  SdoStatus run(const CanFrame& first, int max_cycles = 100) {
    std::optional<CanFrame> out = first;
    cycles = 0;
    for (; cycles < max_cycles; ++cycles) {
      if (out) master.send(*out);
      out.reset();
      if (const auto abort = client.poll(clock.now_ns())) master.send(*abort);
      if (client.status() != SdoStatus::kBusy) break;
      clock.advance_ns(200 * rt::kNsPerUs);
      node.step();
      clock.advance_ns(800 * rt::kNsPerUs);
      can::TimedFrame f;
      while (master.receive(f))
        if (const auto reply = client.on_frame(f.frame)) out = reply;
    }
    node.step();  // the node hears a last abort
    return client.status();
  }
  SdoStatus upload(std::uint16_t index, std::uint8_t sub) {
    return run(client.start_upload(index, sub, clock.now_ns()));
  }
  SdoStatus download(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> b) {
    return run(client.start_download(index, sub, b, clock.now_ns()));
  }
};

TEST_F(SdoServerTest, ReadsTheDeviceNameAndVersions) {
  ASSERT_EQ(upload(0x1008, 0), SdoStatus::kDone) << sdo_abort_message(client.abort_code());
  EXPECT_EQ(client.text(), kDeviceName);
  EXPECT_EQ(cycles, 7) << "initiate + 6 segments of 37 bytes, one per cycle";
  ASSERT_EQ(upload(0x1009, 0), SdoStatus::kDone);
  EXPECT_EQ(client.text(), "1.2") << "3 bytes: expedited";
  EXPECT_EQ(cycles, 1);
  ASSERT_EQ(upload(0x100A, 0), SdoStatus::kDone);
  EXPECT_EQ(client.text(), "4.17");
  ASSERT_EQ(upload(0x6001, 0), SdoStatus::kDone);
  EXPECT_EQ(client.value(), 262144U) << "numeric objects as before";
}

TEST_F(SdoServerTest, WritesAndReadsBackA30ByteDomain) {
  const auto domain = counting_bytes(30);
  ASSERT_EQ(download(0x2100, 0, domain), SdoStatus::kDone)
      << sdo_abort_message(client.abort_code());
  EXPECT_EQ(cycles, 6) << "initiate + 5 segments";
  const auto stored = node.bytes(0x2100, 0);
  EXPECT_TRUE(std::equal(stored.begin(), stored.end(), domain.begin(), domain.end()));
  ASSERT_FALSE(node.sdo_writes().empty());
  EXPECT_EQ(node.sdo_writes().back(), std::make_pair(0x210000U, 30U)) << "(object, length)";
  ASSERT_EQ(upload(0x2100, 0), SdoStatus::kDone);
  EXPECT_TRUE(std::equal(client.data().begin(), client.data().end(), domain.begin(), domain.end()));

  // Shorter, expedited, and empty: the object takes each length.
  ASSERT_EQ(download(0x2100, 0, as_bytes("abc")), SdoStatus::kDone);
  ASSERT_EQ(upload(0x2100, 0), SdoStatus::kDone);
  EXPECT_EQ(client.text(), "abc");
  ASSERT_EQ(download(0x2100, 0, std::span<const std::uint8_t>{}), SdoStatus::kDone);
  EXPECT_TRUE(node.bytes(0x2100, 0).empty());
  ASSERT_EQ(upload(0x2100, 0), SdoStatus::kDone);
  EXPECT_TRUE(client.data().empty());

  node.reboot();
  ASSERT_EQ(upload(0x2100, 0), SdoStatus::kDone);
  EXPECT_EQ(client.text(), "initial domain") << "a power cycle restores the default";
}

TEST_F(SdoServerTest, RefusesWhatARealDeviceRefuses) {
  const auto eight = counting_bytes(8);
  EXPECT_EQ(download(0x6001, 0, eight), SdoStatus::kAborted);
  EXPECT_EQ(client.abort_code(), sdo::kAbortLengthTooHigh) << "segmented into a 4-byte object";
  EXPECT_EQ(cycles, 1) << "refused at the initiate, by the size indicated";
  EXPECT_EQ(node.get(0x6001, 0), 262144U);
  EXPECT_EQ(download(0x1008, 0, eight), SdoStatus::kAborted);
  EXPECT_EQ(client.abort_code(), sdo::kAbortReadOnly);
  EXPECT_EQ(download(0x2200, 0, eight), SdoStatus::kAborted);
  EXPECT_EQ(client.abort_code(), sdo::kAbortNoObject);
  EXPECT_EQ(download(0x2100, 0, counting_bytes(SimCanopenNode::kMaxBytes)), SdoStatus::kDone);
  EXPECT_EQ(upload(0x2100, 0), SdoStatus::kDone);
  EXPECT_EQ(client.data().size(), SimCanopenNode::kMaxBytes);
  EXPECT_EQ(cycles, 38) << "initiate + 37 segments";
}

TEST_F(SdoServerTest, AnExpeditedOnlyDeviceAbortsWithCommandSpecifier) {
  node.set_expedited_only(true);
  EXPECT_EQ(upload(0x1008, 0), SdoStatus::kAborted);
  EXPECT_EQ(client.abort_code(), sdo::kAbortCommandSpecifier);
  EXPECT_EQ(sdo_abort_message(client.abort_code()),
            "0x05040001 (client/server command specifier not valid or unknown)");
  EXPECT_EQ(download(0x2100, 0, counting_bytes(30)), SdoStatus::kAborted);
  EXPECT_EQ(client.abort_code(), sdo::kAbortCommandSpecifier);
  EXPECT_EQ(upload(0x1009, 0), SdoStatus::kDone) << "3 bytes go expedited";
  EXPECT_EQ(upload(0x6001, 0), SdoStatus::kDone);
  node.set_expedited_only(false);
  EXPECT_EQ(upload(0x1008, 0), SdoStatus::kDone);
}

TEST_F(SdoServerTest, TheServerAbortsAToggleNotAlternated) {
  can::TimedFrame f;
  // Download: initiate of 20 bytes, a first segment with t = 1.
  master.send(sdo_segmented_download_request(kNode, 0x2100, 0, 20));
  node.step();
  ASSERT_TRUE(master.receive(f));
  EXPECT_EQ(f.frame, standard_frame(0x585, {0x60, 0x00, 0x21, 0x00, 0, 0, 0, 0}));
  master.send(standard_frame(0x605, {0x10, 1, 2, 3, 4, 5, 6, 7}));
  node.step();
  ASSERT_TRUE(master.receive(f));
  EXPECT_EQ(f.frame, standard_frame(0x585, {0x80, 0x00, 0x21, 0x00, 0x00, 0x00, 0x03, 0x05}));
  EXPECT_EQ(node.bytes(0x2100, 0).size(), 14U) << "unchanged";
  master.send(standard_frame(0x605, {0x00, 1, 2, 3, 4, 5, 6, 7}));
  node.step();
  ASSERT_TRUE(master.receive(f));
  EXPECT_EQ(f.frame, sdo_abort(0x585, 0x2100, 0, sdo::kAbortCommandSpecifier))
      << "the transfer is over: a segment now is out of place";

  // Upload: the device name's initiate, then two segment requests with t = 0.
  master.send(sdo_upload_request(kNode, 0x1008, 0));
  node.step();
  ASSERT_TRUE(master.receive(f));
  EXPECT_EQ(f.frame,
            standard_frame(0x585, {0x41, 0x08, 0x10, 0x00,
                                   static_cast<std::uint8_t>(kDeviceName.size()), 0, 0, 0}));
  master.send(upload_segment_request(false));
  node.step();
  ASSERT_TRUE(master.receive(f));
  EXPECT_EQ(f.frame, standard_frame(0x585, {0x00, 'H', 'P', '3', 'J', '-', '6', ' '}));
  master.send(upload_segment_request(false));
  node.step();
  ASSERT_TRUE(master.receive(f));
  EXPECT_EQ(f.frame, standard_frame(0x585, {0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x03, 0x05}));
}

TEST_F(SdoServerTest, SegmentedTransfersAllocateNothing) {
  const auto domain = counting_bytes(30);
  rt::AllocGuard guard;
  guard.arm();
  const SdoStatus name = upload(0x1008, 0);
  const SdoStatus write = download(0x2100, 0, domain);
  const SdoStatus read = upload(0x2100, 0);
  node.set_expedited_only(true);
  const SdoStatus refused = upload(0x1008, 0);
  guard.disarm();
  EXPECT_TRUE(rt::AllocGuard::hooks_active());
  EXPECT_EQ(guard.counts().allocations(), 0U);
  EXPECT_EQ(name, SdoStatus::kDone);
  EXPECT_EQ(write, SdoStatus::kDone);
  EXPECT_EQ(read, SdoStatus::kDone);
  EXPECT_EQ(refused, SdoStatus::kAborted);
}

TEST(SdoServer, DefineBytesRefusesMoreThanItsStorage) {
  rt::VirtualClock clock{0};
  can::InProcessBus wire{clock};
  SdoTestNode node{wire.add_endpoint("device"), clock, kNode};
  EXPECT_THROW(node.define_bytes(0x2101, 0, std::string(SimCanopenNode::kMaxBytes + 1, 'x')),
               std::invalid_argument);
  EXPECT_NO_THROW(node.define_bytes(0x2101, 0, std::string(SimCanopenNode::kMaxBytes, 'x')));
}

}  // namespace
}  // namespace rtms::drivers::canopen
