// Key files (formats, permissions, clear errors) and the MAC: the precomputed-state
// HMAC must produce crypto_auth's tags exactly, and verify must refuse any change.

#include "rtms/net/auth.hpp"

#include <gtest/gtest.h>
#include <sodium.h>

#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "net_test_support.hpp"

namespace rtms::net {
namespace {

using test::TempDir;

std::string load_error(const std::string& path) {
  try {
    (void)load_key_file(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

std::string hex(const std::array<std::uint8_t, kKeyBytes>& k) {
  static const char* digits = "0123456789abcdef";
  std::string s;
  for (std::uint8_t b : k) {
    s += digits[b >> 4];
    s += digits[b & 15];
  }
  return s;
}

TEST(KeyFile, RawAndHexFormsGiveTheSameKey) {
  TempDir dir;
  const auto bytes = test::key_bytes();
  const Key raw = load_key_file(dir.write("raw.key", bytes));
  EXPECT_EQ(raw.bytes(), bytes);
  EXPECT_EQ(load_key_file(dir.write("hex.key", hex(bytes))).bytes(), bytes);
  EXPECT_EQ(load_key_file(dir.write("hexnl.key", hex(bytes) + "\n")).bytes(), bytes);
  std::string upper = hex(bytes);
  for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  EXPECT_EQ(load_key_file(dir.write("HEX.key", upper + "\r\n")).bytes(), bytes);
  // Group-readable is the operator's choice (e.g. a group for the rtms service).
  EXPECT_EQ(load_key_file(dir.write("group.key", bytes, 0640)).bytes(), bytes);
}

TEST(KeyFile, WorldReadableOrWritableIsRefusedWithTheFix) {
  TempDir dir;
  const std::string path = dir.write("open.key", test::key_bytes(), 0644);
  const std::string e = load_error(path);
  EXPECT_NE(e.find("readable by every user"), std::string::npos) << e;
  EXPECT_NE(e.find("0644"), std::string::npos) << e;
  EXPECT_NE(e.find("chmod 600 '" + path + "'"), std::string::npos) << e;
  const std::string w = load_error(dir.write("w.key", test::key_bytes(), 0602));
  EXPECT_NE(w.find("writable by every user"), std::string::npos) << w;
}

TEST(KeyFile, WrongLengthNonHexZeroMissingAndDirectoryAreRefused) {
  TempDir dir;
  const auto bytes = test::key_bytes();
  const std::vector<std::uint8_t> short_key(bytes.begin(), bytes.begin() + 31);
  EXPECT_NE(load_error(dir.write("short.key", short_key)).find("holds 31 bytes"),
            std::string::npos);
  std::vector<std::uint8_t> long_key(200, 0x41);
  EXPECT_NE(load_error(dir.write("long.key", long_key)).find("more than 70"), std::string::npos);
  std::string not_hex = hex(bytes);
  not_hex[10] = 'g';
  EXPECT_NE(load_error(dir.write("nothex.key", not_hex)).find("not all hex"), std::string::npos);
  EXPECT_NE(load_error(dir.write("zero.key", std::array<std::uint8_t, 32>{})).find("all zeros"),
            std::string::npos);
  EXPECT_NE(load_error(dir.path() + "/missing.key").find("cannot be opened"), std::string::npos);
  EXPECT_NE(load_error(dir.path()).find("not a regular file"), std::string::npos);
}

TEST(Authenticator, TagsAreExactlyCryptoAuths) {
  const Key key(test::key_bytes());
  const Authenticator auth(key);
  std::mt19937 rng(7);
  for (std::size_t len : {0u, 1u, 88u, 127u, 128u, 168u, 300u}) {
    std::vector<std::uint8_t> data(len);
    for (auto& b : data) b = static_cast<std::uint8_t>(rng());
    std::array<std::uint8_t, kTagBytes> ours{};
    std::array<std::uint8_t, crypto_auth_BYTES> theirs{};
    auth.sign(data, ours);
    crypto_auth(theirs.data(), data.data(), data.size(), key.bytes().data());
    EXPECT_EQ(ours, theirs) << len;
    EXPECT_TRUE(auth.verify(data, ours));
    // Twice: the keyed state must not be consumed by the first call.
    auth.sign(data, ours);
    EXPECT_EQ(ours, theirs) << len;
  }
}

TEST(Authenticator, VerifyRefusesAnyChangedByteAndAnotherKey) {
  const Authenticator auth{Key(test::key_bytes())};
  const Authenticator other{Key(test::key_bytes(3))};
  std::vector<std::uint8_t> data(88, 0x5A);
  std::array<std::uint8_t, kTagBytes> tag{};
  auth.sign(data, tag);
  for (std::size_t i = 0; i < data.size(); ++i) {
    data[i] ^= 1;
    EXPECT_FALSE(auth.verify(data, tag)) << i;
    data[i] ^= 1;
  }
  for (std::size_t i = 0; i < tag.size(); ++i) {
    tag[i] ^= 0x80;
    EXPECT_FALSE(auth.verify(data, tag)) << i;
    tag[i] ^= 0x80;
  }
  EXPECT_TRUE(auth.verify(data, tag));
  EXPECT_FALSE(other.verify(data, tag));
}

TEST(SessionId, IsNeverZeroAndDiffersBetweenDraws) {
  const std::uint64_t a = random_session_id();
  const std::uint64_t b = random_session_id();
  EXPECT_NE(a, 0u);
  EXPECT_NE(b, 0u);
  EXPECT_NE(a, b);  // 2^-64 chance of a false failure
}

}  // namespace
}  // namespace rtms::net
