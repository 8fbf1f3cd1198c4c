#pragma once
// Reads MCAP files (major version 0) as rtms's Writer writes them, and any other writer's
// that keeps to the spec: chunked or not, compressed with zstd or lz4 or not, with or without
// a summary section. Every length in the file is checked against what holds it before it is
// used, so a truncated or hostile file gives an error naming the byte offset, never a crash.
//
// Not rt-safe: allocates and reads files.

#include <cstdint>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>

namespace rtms::mcap {

struct Schema {
  std::uint16_t id;
  std::string name, encoding, data;
};

struct Channel {
  std::uint16_t id, schema_id;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
};

struct Message {
  std::uint16_t channel_id;
  std::uint32_t sequence;
  std::uint64_t log_time_ns, publish_time_ns;
  std::string data;
};

struct Summary {
  std::map<std::uint16_t, Schema> schemas;
  std::map<std::uint16_t, Channel> channels;
  std::uint64_t message_count;
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
  std::uint64_t chunk_count;
  std::uint64_t message_start_time_ns, message_end_time_ns;  // 0 and 0 with no messages
};

class Reader {
 public:
  // Opens the file and checks the leading magic and the header record. Throws
  // std::runtime_error "file: offset N: what is wrong".
  explicit Reader(const std::string& path);

  // From the summary section (found through the footer) when the file has one with a
  // statistics record, else by reading the whole data section. Read on the first call; throws
  // std::runtime_error like the constructor.
  const Summary& summary() const;

  // Reads every message in file order, decompressing chunks and checking every CRC that is
  // not zero (data section, chunks, summary), and the summary section's records and the
  // footer; calls f for each message. Throws std::runtime_error naming the file and the byte
  // offset on a bad record, a bad CRC, a truncated file or an unknown compression.
  void for_each_message(const std::function<void(const Message&)>& f);

  // Throws std::out_of_range naming the topic and listing the file's topics.
  std::uint16_t channel_id(std::string_view topic) const;

  [[nodiscard]] const std::string& profile() const noexcept { return profile_; }
  [[nodiscard]] const std::string& library() const noexcept { return library_; }

 private:
  struct ScanResult;
  ScanResult scan(const std::function<void(const Message&)>* f) const;
  std::optional<Summary> summary_from_footer() const;

  std::string path_;
  mutable std::ifstream file_;
  std::uint64_t file_size_ = 0;
  std::uint64_t data_start_ = 0;  // the first byte after the header record
  std::string profile_, library_;
  mutable std::optional<Summary> summary_;
};

}  // namespace rtms::mcap
