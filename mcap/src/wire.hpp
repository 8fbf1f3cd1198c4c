#pragma once
// The MCAP wire format as both the writer and the reader see it: opcodes, the magic, and
// little-endian encoding of the spec's field types (MCAP specification, "Serialization").
// One place, so the writer and the reader cannot disagree on a number.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace rtms::mcap::wire {

// Leading and trailing magic: 0x89 "MCAP" then the major version '0', "\r\n" (spec, "Magic").
inline constexpr std::array<char, 8> kMagic = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr std::string_view magic() { return {kMagic.data(), kMagic.size()}; }

// Record opcodes (spec, "Records").
enum class Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// Every record starts with its opcode (1 byte) and its content length (uint64).
inline constexpr std::size_t kRecordPrefixBytes = 1 + 8;
// Footer content: summary_start (8), summary_offset_start (8), summary_crc (4).
inline constexpr std::size_t kFooterContentBytes = 8 + 8 + 4;
inline constexpr std::size_t kFooterRecordBytes = kRecordPrefixBytes + kFooterContentBytes;
// Message record content before its data: channel_id (2), sequence (4), log_time (8),
// publish_time (8).
inline constexpr std::size_t kMessageFixedBytes = 2 + 4 + 8 + 8;
// Chunk compression strings (spec registry, "Compression formats"); "" is uncompressed.
inline constexpr std::string_view kCompressionNone = "";
inline constexpr std::string_view kCompressionZstd = "zstd";
inline constexpr std::string_view kCompressionLz4 = "lz4";

// Appends little-endian fields to a record's content.
class Encoder {
 public:
  explicit Encoder(std::string& out) : out_(out) {}
  void u8(std::uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void u16(std::uint16_t v) { put(v, 2); }
  void u32(std::uint32_t v) { put(v, 4); }
  void u64(std::uint64_t v) { put(v, 8); }
  // String and length-prefixed bytes: uint32 length, then the bytes. The caller has checked
  // that the length fits in 32 bits.
  void str(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size()));
    out_.append(s);
  }
  void raw(std::string_view s) { out_.append(s); }
  [[nodiscard]] std::size_t size() const noexcept { return out_.size(); }
  // Overwrites a uint32 written earlier at byte `at` (for a map or array's byte length, known
  // only once its entries are written).
  void patch_u32(std::size_t at, std::uint32_t v) {
    for (std::size_t i = 0; i < 4; ++i) {
      out_[at + i] = static_cast<char>((v >> (8 * i)) & 0xFFu);
    }
  }

 private:
  void put(std::uint64_t v, std::size_t bytes) {
    for (std::size_t i = 0; i < bytes; ++i) {
      out_.push_back(static_cast<char>((v >> (8 * i)) & 0xFFu));
    }
  }
  std::string& out_;
};

inline std::uint64_t load_le(const char* p, std::size_t bytes) noexcept {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < bytes; ++i) {
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  }
  return v;
}

}  // namespace rtms::mcap::wire
