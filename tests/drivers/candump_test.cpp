// candump log reading and writing: every frame kind, both timestamp precisions, a
// seeded round trip, and the line and column of every kind of malformed input.

#include "rtms/drivers/can/candump.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

namespace rtms::drivers::can {
namespace {

LogRecord parse(std::string_view line) { return parse_candump_line(line, "test.log", 1); }

TEST(Candump, ReadsAStandardFrame) {
  const LogRecord r = parse("(1436509052.249713) can0 123#DEADBEEF");
  EXPECT_EQ(r.t_ns, 1'436'509'052'249'713'000);
  EXPECT_EQ(r.interface, "can0");
  EXPECT_EQ(r.frame, standard_frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF}));
  EXPECT_EQ(r.direction, Direction::kUnknown);
}

TEST(Candump, ReadsNineDecimalsAsNanoseconds) {
  EXPECT_EQ(parse("(1436509052.249713042) vcan0 7FF#").t_ns, 1'436'509'052'249'713'042);
  EXPECT_EQ(parse("(0000000001.000001) can0 000#").t_ns, 1'000'001'000);
}

TEST(Candump, ReadsExtendedRtrFdAndErrorFrames) {
  const LogRecord ext = parse("(1.000000) can1 12345678#00");
  EXPECT_TRUE(ext.frame.extended());
  EXPECT_EQ(ext.frame.id, 0x12345678U);
  EXPECT_EQ(ext.frame.len, 1);
  const LogRecord small_ext = parse("(1.000000) can1 00000123#");
  EXPECT_TRUE(small_ext.frame.extended()) << "8 digits mean extended, whatever the value";
  EXPECT_EQ(small_ext.frame.id, 0x123U);

  const LogRecord rtr = parse("(1.000000) can0 123#R");
  EXPECT_TRUE(rtr.frame.rtr());
  EXPECT_EQ(rtr.frame.len, 0);
  const LogRecord rtr5 = parse("(1.000000) can0 123#R5");
  EXPECT_TRUE(rtr5.frame.rtr());
  EXPECT_EQ(rtr5.frame.len, 5);

  const LogRecord fd = parse("(1.000000) can0 123##1DEADBEEF");
  EXPECT_TRUE(fd.frame.fd());
  EXPECT_TRUE((fd.frame.flags & kBrs) != 0);
  EXPECT_FALSE((fd.frame.flags & kEsi) != 0);
  EXPECT_EQ(fd.frame.len, 4);
  const LogRecord fd_esi = parse("(1.000000) can0 123##6");
  EXPECT_TRUE((fd_esi.frame.flags & kEsi) != 0) << "FDF (4) is accepted and ESI kept";
  EXPECT_FALSE((fd_esi.frame.flags & kBrs) != 0);

  const LogRecord err = parse("(1.000000) can0 20000040#0000000000000000");
  EXPECT_TRUE(err.frame.error());
  EXPECT_EQ(err.frame.id, 0x40U);
  EXPECT_EQ(err.frame.len, 8);
}

TEST(Candump, ReadsSeparatorsDlcSuffixAndDirection) {
  EXPECT_EQ(parse("(1.000000) can0 123#DE.AD.BE.EF").frame,
            standard_frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF}));
  const LogRecord dlc = parse("(1.000000) can0 123#1122334455667788_C");
  EXPECT_EQ(dlc.frame.len, 8);
  EXPECT_EQ(dlc.frame.len8_dlc, 12);
  EXPECT_EQ(parse("(1.000000) can0 123#11 R").direction, Direction::kReceived);
  EXPECT_EQ(parse("(1.000000) can0 123#11 T").direction, Direction::kTransmitted);
  EXPECT_EQ(parse("(1.000000)\tcan0   123#11\r").frame, standard_frame(0x123, {0x11}));
}

TEST(Candump, WritesSixDecimalsAndCanUtilsSpelling) {
  EXPECT_EQ(
      format_candump_line(1'436'509'052'249'713'999, "can0", standard_frame(0x123, {0xDE, 0xAD})),
      "(1436509052.249713) can0 123#DEAD")
      << "truncated to µs: Debian 12's canplayer reads the fraction as µs";
  EXPECT_EQ(format_candump_line(5'000'001'000, "can0", standard_frame(0x7, {})),
            "(0000000005.000001) can0 007#");
  CanFrame ext;
  ext.flags = kExtended;
  ext.id = 0xABC;
  ext.len = 1;
  ext.data[0] = 0x0F;
  EXPECT_EQ(format_frame(ext), "00000ABC#0F");
  CanFrame rtr = standard_frame(0x100, {});
  rtr.flags |= kRtr;
  EXPECT_EQ(format_frame(rtr), "100#R");
  rtr.len = 3;
  EXPECT_EQ(format_frame(rtr), "100#R3");
  CanFrame fd;
  fd.flags = kFd | kBrs | kEsi;
  fd.id = 0x321;
  fd.len = 2;
  fd.data[0] = 0xAB;
  fd.data[1] = 0xCD;
  EXPECT_EQ(format_frame(fd), "321##3ABCD");
  CanFrame err;
  err.flags = kError;
  err.id = 0x104;
  err.len = 8;
  err.data[1] = 0x20;
  EXPECT_EQ(format_frame(err), "20000104#0020000000000000");
}

CanFrame random_frame(std::mt19937& rng) {
  std::uniform_int_distribution<int> kind(0, 4);
  std::uniform_int_distribution<std::uint32_t> any;
  std::uniform_int_distribution<int> byte(0, 255);
  CanFrame f;
  switch (kind(rng)) {
    case 0:
      f.id = any(rng) & kStandardIdMask;
      f.len = static_cast<std::uint8_t>(any(rng) % 9);
      break;
    case 1:
      f.flags = kExtended;
      f.id = any(rng) & kExtendedIdMask;
      f.len = static_cast<std::uint8_t>(any(rng) % 9);
      break;
    case 2:
      f.flags = kRtr | ((any(rng) & 1) ? kExtended : 0);
      f.id = any(rng) & (f.extended() ? kExtendedIdMask : kStandardIdMask);
      f.len = static_cast<std::uint8_t>(any(rng) % 9);
      return f;
    case 3: {
      static constexpr std::uint8_t kLens[] = {0, 1, 5, 8, 12, 16, 20, 24, 32, 48, 64};
      f.flags = kFd | ((any(rng) & 1) ? kBrs : 0) | ((any(rng) & 2) ? kEsi : 0);
      f.id = any(rng) & kStandardIdMask;
      f.len = kLens[any(rng) % std::size(kLens)];
      break;
    }
    default:
      f.flags = kError;
      f.id = any(rng) & 0x3FF;
      f.len = 8;
      break;
  }
  for (std::size_t i = 0; i < f.len; ++i) f.data[i] = static_cast<std::uint8_t>(byte(rng));
  return f;
}

TEST(Candump, RandomFramesRoundTripExactly) {
  std::mt19937 rng(406);
  std::uniform_int_distribution<std::int64_t> us(0, 9'000'000'000'000'000);  // to 2255
  for (int k = 0; k < 20'000; ++k) {
    const CanFrame f = random_frame(rng);
    const std::int64_t t_ns = us(rng) * 1000;
    const std::string line = format_candump_line(t_ns, "can0", f);
    const LogRecord r = parse_candump_line(line, "roundtrip", 1);
    ASSERT_EQ(r.frame, f) << line;
    ASSERT_EQ(r.t_ns, t_ns) << line;
    ASSERT_EQ(format_candump_line(r.t_ns, r.interface, r.frame), line);
  }
}

TEST(Candump, ReaderSkipsBlankAndCommentLinesAndCountsLines) {
  std::istringstream in(
      "# recorded on the rig\n"
      "(1.000000) can0 701#05\n"
      "\n"
      "(1.000100) can0 181#2702\n");
  const auto records = read_candump(in, "rig.log");
  ASSERT_EQ(records.size(), 2U);
  EXPECT_EQ(records[1].frame.id, 0x181U);
  std::istringstream bad("(1.000000) can0 701#05\n\n(1.00010) can0 181#27\n");
  try {
    read_candump(bad, "rig.log");
    FAIL();
  } catch (const CandumpError& e) {
    EXPECT_EQ(e.line(), 3U) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind("rig.log:3:4:", 0), 0U) << e.what();
  }
}

struct Malformed {
  const char* line;
  std::size_t column;
  const char* says;
};

// Test names show the line, not the struct's bytes.
void PrintTo(const Malformed& m, std::ostream* os) { *os << '"' << m.line << '"'; }

class CandumpMalformed : public ::testing::TestWithParam<Malformed> {};

TEST_P(CandumpMalformed, IsRejectedWithItsColumn) {
  const Malformed m = GetParam();
  try {
    parse_candump_line(m.line, "bad.log", 7);
    FAIL() << "accepted: " << m.line;
  } catch (const CandumpError& e) {
    EXPECT_EQ(e.line(), 7U);
    EXPECT_EQ(e.column(), m.column) << e.what();
    EXPECT_NE(std::string(e.what()).find(m.says), std::string::npos) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Lines, CandumpMalformed,
    ::testing::Values(
        Malformed{"1436509052.249713) can0 123#00", 1, "expected '('"},
        Malformed{"(.249713) can0 123#00", 2, "seconds"},
        Malformed{"(99999999999.249713) can0 123#00", 12, "too many digits"},
        Malformed{"(9999999999.249713) can0 123#00", 2, "after the year 2262"},
        Malformed{"(1436509052,249713) can0 123#00", 12, "expected '.'"},
        Malformed{"(1436509052.2497) can0 123#00", 13, "4 digits; expected 6"},
        Malformed{"(1436509052.249713 can0 123#00", 19, "expected ')'"},
        Malformed{"(1436509052.249713)can0 123#00", 20, "space after the timestamp"},
        Malformed{"(1436509052.249713) can0", 25, "frame after the interface"},
        Malformed{"(1.000000) averyveryverylongname 123#00", 12, "15 characters"},
        Malformed{"(1.000000) can0 12#00", 17, "3 or 8 hex digits"},
        Malformed{"(1.000000) can0 12G#00", 17, "3 or 8 hex digits"},
        Malformed{"(1.000000) can0 800#00", 17, "at most 7FF"},
        Malformed{"(1.000000) can0 9FFFFFFF#00", 17, "at most 1FFFFFFF"},
        Malformed{"(1.000000) can0 60000000#00", 17, "bits above the error flag"},
        Malformed{"(1.000000) can0 123#DEA", 24, "second hex digit"},
        Malformed{"(1.000000) can0 123#DEXX", 23, "expected a hex digit"},
        Malformed{"(1.000000) can0 123#112233445566778899", 37, "more than 8 data bytes"},
        Malformed{"(1.000000) can0 123#R9", 22, "0…8"},
        Malformed{"(1.000000) can0 123##", 22, "flag nibble"},
        Malformed{"(1.000000) can0 123##0112233445566778899", 23, "not a CAN FD length"},
        Malformed{"(1.000000) can0 123#1122_C", 25, "exactly 8 data bytes"},
        Malformed{"(1.000000) can0 123#1122334455667788_3", 38, "9…F"},
        Malformed{"(1.000000) can0 20000040#R", 26, "error frame cannot be a remote"},
        Malformed{"(1.000000) can0 123#11 X", 24, "only a direction"},
        Malformed{"(1.000000) can0 123#11 R extra", 24, "only a direction"}));

TEST(Candump, FileErrorsNameTheFile) {
  EXPECT_THROW(read_candump_file("/nonexistent/rig.log"), std::runtime_error);
  try {
    read_candump_file("/nonexistent/rig.log");
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/rig.log"), std::string::npos);
  }
  const std::string path = ::testing::TempDir() + "/candump_writer.log";
  {
    std::ofstream out(path);
    CandumpWriter w(out, "can0");
    w.write(1'000'000'000, standard_frame(0x80, {}));
    w.write(1'000'200'000, standard_frame(0x181, {0x37, 0x02}));
    EXPECT_EQ(w.lines(), 2U);
  }
  const auto records = read_candump_file(path);
  ASSERT_EQ(records.size(), 2U);
  EXPECT_EQ(records[1].t_ns, 1'000'200'000);
  EXPECT_EQ(records[1].frame, standard_frame(0x181, {0x37, 0x02}));
}

TEST(Candump, DebianCanUtilsReadsWhatRtmsWrites) {
  // can-utils' own parser (log2long shares it with canplayer) on the writer's output,
  // where can-utils is installed (tools/debian-packages.txt lists it; no other test
  // needs it).
  if (!std::filesystem::exists("/usr/bin/log2long")) GTEST_SKIP() << "can-utils is not installed";
  const std::string path = ::testing::TempDir() + "/rtms_for_log2long.log";
  {
    std::ofstream out(path);
    CandumpWriter w(out, "can0");
    w.write(1'436'509'052'249'713'000, standard_frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF}));
    CanFrame ext;
    ext.flags = kExtended;
    ext.id = 0x12345678;
    ext.len = 1;
    w.write(1'436'509'052'249'714'000, ext);
    CanFrame rtr = standard_frame(0x123, {});
    rtr.flags |= kRtr;
    rtr.len = 5;
    w.write(1'436'509'052'249'715'000, rtr);
    CanFrame fd;
    fd.flags = kFd | kBrs;
    fd.id = 0x123;
    fd.len = 4;
    fd.data = {0xDE, 0xAD, 0xBE, 0xEF};
    w.write(1'436'509'052'249'716'000, fd);
    CanFrame err;
    err.flags = kError;
    err.id = 0x40;
    err.len = 8;
    w.write(1'436'509'052'249'717'000, err);
  }
  FILE* p = popen(("/usr/bin/log2long < " + path).c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p) != nullptr) out += buf;
  ASSERT_EQ(pclose(p), 0) << out;
  EXPECT_NE(out.find("(1436509052.249713)  can0       123   [4]  DE AD BE EF"), std::string::npos)
      << out;
  EXPECT_NE(out.find("12345678   [1]  00"), std::string::npos) << out;
  EXPECT_NE(out.find("123   [5]  remote request"), std::string::npos) << out;
  EXPECT_NE(out.find("123  [04]  DE AD BE EF"), std::string::npos) << "an FD frame: " << out;
  EXPECT_NE(out.find("20000040   [8]  00 00 00 00 00 00 00 00   ERRORFRAME"), std::string::npos)
      << out;
}

}  // namespace
}  // namespace rtms::drivers::can
