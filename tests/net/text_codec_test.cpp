// The seed-compatible text codec: what a C master program sends is read, in deg or rad,
// with any separator; everything else is refused under the right reason.

#include "rtms/net/text_codec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <span>
#include <string>

namespace rtms::net {
namespace {

std::span<const std::uint8_t> bytes(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

RejectReason master(const std::string& s, MasterSample& m, TextCodecConfig c = {}) {
  return decode_text(c, bytes(s), m);
}

TEST(TextCodec, ReadsWhatASeedStyleMasterSends) {
  MasterSample m;
  TextCodecConfig deg{',', AngleUnit::kDeg};
  // sprintf("%f,%f,...") with the string's terminator included.
  const std::string sent("10.000000,-20.500000,30.000000,0.000000,90.000000,-150.000000\0", 63);
  ASSERT_EQ(master(sent, m, deg), RejectReason::kNone);
  EXPECT_NEAR(m.joint_rad[0], 10.0 * kDegToRad, 1e-15);
  EXPECT_NEAR(m.joint_rad[1], -20.5 * kDegToRad, 1e-15);
  EXPECT_NEAR(m.joint_rad[5], -150.0 * kDegToRad, 1e-15);
  EXPECT_EQ(m.buttons, 0);
  EXPECT_EQ(m.state, PeerState::kUnknown);
  // Blanks around numbers, a line end, exponents.
  ASSERT_EQ(master(" 0.1 , -2e-1,3E-1,\t0.4,0.5 ,0.6\r\n", m), RejectReason::kNone);
  EXPECT_EQ(m.joint_rad[0], 0.1);
  EXPECT_EQ(m.joint_rad[1], -0.2);
  EXPECT_EQ(m.joint_rad[2], 0.3);
  EXPECT_EQ(m.joint_rad[5], 0.6);
}

TEST(TextCodec, SeparatorIsConfigurableIncludingBlanks) {
  MasterSample m;
  EXPECT_EQ(master("1;2;3;4;5;6", m, {';', AngleUnit::kRad}), RejectReason::kNone);
  EXPECT_EQ(m.joint_rad[3], 4.0);
  EXPECT_EQ(master("1 2  3\t4 5 6\n", m, {' ', AngleUnit::kRad}), RejectReason::kNone);
  EXPECT_EQ(m.joint_rad[5], 6.0);
  EXPECT_EQ(master("1,2,3,4,5,6", m, {';', AngleUnit::kRad}), RejectReason::kSyntax);
  EXPECT_EQ(master("123456", m, {' ', AngleUnit::kRad}), RejectReason::kSyntax);
}

TEST(TextCodec, MalformedTextIsASyntaxError) {
  MasterSample m;
  for (const char* s : {"1,2,3,4,5", "1,2,3,4,5,6,7", "1,2,,4,5,6", "1,2,3,4,5,6,", ",1,2,3,4,5,6",
                        "+1,2,3,4,5,6", "0x1,2,3,4,5,6", "1,2,3,4,5,abc", "1;2;3;4;5;6",
                        "1,2,3,4,5,6 x", "1.5.2,2,3,4,5,6", "1,2,3,4,5,6\n7", "   "}) {
    EXPECT_EQ(master(s, m), RejectReason::kSyntax) << s;
  }
  // A decimal comma is a separator here: seven fields.
  EXPECT_EQ(master("1,5,2,3,4,5,6", m), RejectReason::kSyntax);
}

TEST(TextCodec, SizeNonFiniteAndRangeAreRefused) {
  MasterSample m;
  EXPECT_EQ(master("", m), RejectReason::kSize);
  EXPECT_EQ(master(std::string(kMaxTextBytes + 1, '1'), m), RejectReason::kSize);
  EXPECT_EQ(master("nan,0,0,0,0,0", m), RejectReason::kNonFinite);
  EXPECT_EQ(master("0,inf,0,0,0,0", m), RejectReason::kNonFinite);
  EXPECT_EQ(master("0,0,-infinity,0,0,0", m), RejectReason::kNonFinite);
  EXPECT_EQ(master("0,0,0,1e999,0,0", m), RejectReason::kRange);
  EXPECT_EQ(master("0,0,0,0,0,6.3", m), RejectReason::kRange);  // > 2π rad
  EXPECT_EQ(master("0,0,0,0,0,6.28", m), RejectReason::kNone);
  EXPECT_EQ(master("0,0,0,0,0,361", m, {',', AngleUnit::kDeg}), RejectReason::kRange);
  EXPECT_EQ(master("0,0,0,0,0,359", m, {',', AngleUnit::kDeg}), RejectReason::kNone);

  SlaveFeedback f;
  EXPECT_EQ(decode_text({}, bytes("1.5,-0.25,3.3"), f), RejectReason::kNone);
  EXPECT_EQ(f.force_n[1], -0.25);
  EXPECT_FALSE(f.has_master_torque);
  EXPECT_EQ(decode_text({}, bytes("1.5,-0.25"), f), RejectReason::kSyntax);
  EXPECT_EQ(decode_text({}, bytes("1.5,-0.25,10.5"), f), RejectReason::kRange);
  EXPECT_EQ(decode_text({}, bytes("1.5,nan,1"), f), RejectReason::kNonFinite);
}

TEST(TextCodec, EncodeDecodeRoundTripsInBothUnits) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> angle(-3.0, 3.0);
  char buf[kMaxTextBytes];
  for (AngleUnit unit : {AngleUnit::kRad, AngleUnit::kDeg}) {
    const TextCodecConfig c{' ', unit};
    for (int k = 0; k < 2000; ++k) {
      MasterSample m;
      for (double& a : m.joint_rad) a = angle(rng);
      const std::size_t n = encode_text(c, m, buf);
      ASSERT_GT(n, 0u);
      MasterSample got;
      ASSERT_EQ(decode_text(c, {reinterpret_cast<const std::uint8_t*>(buf), n}, got),
                RejectReason::kNone)
          << std::string(buf, n);
      for (std::size_t i = 0; i < kMasterJoints; ++i) {
        // rad: shortest round-trip digits are exact; deg: one scaling each way.
        if (unit == AngleUnit::kRad) {
          EXPECT_EQ(got.joint_rad[i], m.joint_rad[i]);
        } else {
          EXPECT_NEAR(got.joint_rad[i], m.joint_rad[i], 1e-14);
        }
      }
    }
  }
  SlaveFeedback f;
  f.force_n = {1.25, -3.3, 0.0};
  const std::size_t n = encode_text({}, f, buf);
  EXPECT_EQ(std::string(buf, n), "1.25,-3.3,0");
  char tiny[4];
  EXPECT_EQ(encode_text({}, f, tiny), 0u);
}

TEST(TextCodec, ConfigRefusesSeparatorsThatCanBeInANumber) {
  EXPECT_TRUE(validate(TextCodecConfig{',', AngleUnit::kRad}).empty());
  EXPECT_TRUE(validate(TextCodecConfig{'\t', AngleUnit::kDeg}).empty());
  for (char c : {'1', '.', '-', '+', 'e', 'n', '\0', '\n'}) {
    EXPECT_EQ(validate(TextCodecConfig{c, AngleUnit::kRad}).size(), 1u) << int(c);
  }
}

}  // namespace
}  // namespace rtms::net
