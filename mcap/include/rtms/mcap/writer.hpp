#pragma once
// Writes MCAP files (the published MCAP format, major version 0): messages in chunks, each
// chunk followed by its message indexes, then a summary section (schemas, channels,
// statistics, chunk and metadata indexes) and its summary offsets, so a reader can list the
// file from its end without reading the messages.
//
// Not rt-safe: the writer allocates and does file I/O. It is meant for one non-rt thread that
// drains the rt thread's rings; one Writer is not to be shared between threads.

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace rtms::mcap {

enum class Compression { kNone, kZstd, kLz4 };

// The chunk record's compression string: "" (none), "zstd", "lz4".
const char* to_string(Compression);
// Parses a configuration value: "none", "zstd" or "lz4"; anything else is nullopt.
std::optional<Compression> compression_from_string(std::string_view);

struct WriterOptions {
  std::string profile;           // header profile, "" by default
  std::string library = "rtms";  // header library string
  Compression compression = Compression::kZstd;
  // Uncompressed bytes of records in a chunk before it is closed; 0 closes a chunk after
  // every message.
  std::size_t chunk_size_bytes = 1 << 20;
};

class Writer {
 public:
  explicit Writer(WriterOptions options = {});
  ~Writer();  // closes if open; an error on that close is swallowed (call close() to see it)
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Creates (truncates) the file and writes the magic and the header. Throws
  // std::runtime_error naming the file and the system's reason; std::logic_error if open.
  void open(const std::string& path);
  // Returns the schema id, from 1. Throws std::logic_error if not open.
  std::uint16_t add_schema(const std::string& name, const std::string& encoding,
                           std::string_view data);
  // Returns the channel id, from 0. schema_id 0 means "no schema" (spec); any other id must
  // come from add_schema, else std::invalid_argument.
  std::uint16_t add_channel(std::uint16_t schema_id, const std::string& topic,
                            const std::string& message_encoding,
                            const std::map<std::string, std::string>& metadata = {});
  // Throws std::invalid_argument on a channel id add_channel did not return.
  void write(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time_ns,
             std::uint64_t publish_time_ns, std::string_view data);
  void add_metadata(const std::string& name, const std::map<std::string, std::string>& entries);
  // Writes the last chunk, the data end (with the data section CRC), the summary section, the
  // summary offsets, the footer (with the summary CRC) and the magic, then closes the file.
  // Idempotent. Throws std::runtime_error naming the file on a write error (disk full); the
  // file is closed either way.
  void close();

  [[nodiscard]] std::uint64_t messages_written() const noexcept;
  // Bytes handed to the file so far (the chunk being filled is not counted until it closes).
  [[nodiscard]] std::uint64_t bytes_written() const noexcept;
  [[nodiscard]] bool is_open() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rtms::mcap
