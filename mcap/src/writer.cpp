#include "rtms/mcap/writer.hpp"

#include <zlib.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <vector>

#include "compression.hpp"
#include "wire.hpp"

namespace rtms::mcap {
namespace {

using wire::Encoder;
using wire::Op;

// stdio buffer: large enough that a chunk goes to the kernel in a few writes.
constexpr std::size_t kFileBufferBytes = 256 * 1024;
// Ids are uint16 in the format; schema id 0 means "no schema".
constexpr std::size_t kMaxSchemas = std::numeric_limits<std::uint16_t>::max();
constexpr std::size_t kMaxChannels = std::size_t{std::numeric_limits<std::uint16_t>::max()} + 1;
// Strings, bytes, maps and arrays carry a uint32 byte length.
constexpr std::size_t kMaxField = std::numeric_limits<std::uint32_t>::max();

void check_field(std::string_view what, std::size_t bytes) {
  if (bytes > kMaxField) {
    throw std::length_error("mcap: " + std::string(what) + " of " + std::to_string(bytes) +
                            " bytes does not fit a uint32 length");
  }
}

void put_string_map(Encoder& e, const std::map<std::string, std::string>& map) {
  const std::size_t at = e.size();
  e.u32(0);
  for (const auto& [key, value] : map) {
    check_field("map key", key.size());
    check_field("map value", value.size());
    e.str(key);
    e.str(value);
  }
  const std::size_t bytes = e.size() - at - 4;
  check_field("map", bytes);
  e.patch_u32(at, static_cast<std::uint32_t>(bytes));
}

// Appends a whole record (opcode, length, content) to `out`.
void append_record(std::string& out, Op op, std::string_view content) {
  Encoder e(out);
  e.u8(static_cast<std::uint8_t>(op));
  e.u64(content.size());
  e.raw(content);
}

struct ChunkIndexEntry {
  std::uint64_t start_time_ns, end_time_ns;
  std::uint64_t offset, length;
  std::map<std::uint16_t, std::uint64_t> message_index_offsets;
  std::uint64_t message_index_length;
  std::uint64_t compressed_size, uncompressed_size;
};

struct MetadataIndexEntry {
  std::uint64_t offset, length;
  std::string name;
};

}  // namespace

const char* to_string(Compression c) {
  switch (c) {
    case Compression::kZstd:
      return wire::kCompressionZstd.data();
    case Compression::kLz4:
      return wire::kCompressionLz4.data();
    case Compression::kNone:
      break;
  }
  return wire::kCompressionNone.data();
}

std::optional<Compression> compression_from_string(std::string_view s) {
  if (s == "none") return Compression::kNone;
  if (s == "zstd") return Compression::kZstd;
  if (s == "lz4") return Compression::kLz4;
  return std::nullopt;
}

struct Writer::Impl {
  WriterOptions options;
  std::string path;
  std::FILE* file = nullptr;
  std::uint64_t offset = 0;
  // CRC-32 of every byte written since the file start (until the data end), then since the
  // summary start (until the footer's summary_crc field).
  uLong crc = 0;

  // Serialised schema and channel records, kept to repeat them in the summary.
  std::vector<std::string> schema_records;
  std::vector<std::string> channel_records;
  std::vector<std::uint64_t> channel_message_counts;  // by channel id

  // The chunk being filled: its records uncompressed, and per channel the (log time, offset
  // in the records) of each message for the message index.
  std::string chunk;
  std::uint64_t chunk_start_ns = 0, chunk_end_ns = 0;
  bool chunk_has_messages = false;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index;

  std::vector<ChunkIndexEntry> chunk_indexes;
  std::vector<MetadataIndexEntry> metadata_indexes;
  std::uint64_t message_count = 0;
  std::uint64_t start_ns = 0, end_ns = 0;

  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error(path + ": " + what + ": " + std::strerror(errno));
  }

  void require_open(const char* call) const {
    if (file == nullptr) {
      throw std::logic_error(std::string("mcap::Writer::") + call + ": the writer is not open");
    }
  }

  void put(std::string_view bytes) {
    if (bytes.empty()) return;
    errno = 0;
    if (std::fwrite(bytes.data(), 1, bytes.size(), file) != bytes.size()) {
      fail("write failed at offset " + std::to_string(offset));
    }
    crc = crc32_z(crc, reinterpret_cast<const Bytef*>(bytes.data()), bytes.size());
    offset += bytes.size();
  }

  void put_record(Op op, std::string_view content) {
    std::string record;
    record.reserve(wire::kRecordPrefixBytes + content.size());
    append_record(record, op, content);
    put(record);
  }

  void flush_chunk() {
    if (chunk.empty()) return;
    const uLong records_crc =
        crc32_z(crc32_z(0, nullptr, 0), reinterpret_cast<const Bytef*>(chunk.data()), chunk.size());
    const std::string compressed = detail::compress(options.compression, chunk);

    std::string content;
    Encoder e(content);
    e.u64(chunk_start_ns);
    e.u64(chunk_end_ns);
    e.u64(chunk.size());
    e.u32(static_cast<std::uint32_t>(records_crc));
    e.str(to_string(options.compression));
    e.u64(compressed.size());
    e.raw(compressed);

    ChunkIndexEntry entry{};
    entry.start_time_ns = chunk_start_ns;
    entry.end_time_ns = chunk_end_ns;
    entry.offset = offset;
    put_record(Op::kChunk, content);
    entry.length = offset - entry.offset;

    // Message indexes right after their chunk, one per channel with messages in it (spec,
    // "Message Index").
    const std::uint64_t index_start = offset;
    for (const auto& [channel_id, entries] : chunk_index) {
      std::string index;
      Encoder ie(index);
      ie.u16(channel_id);
      const std::size_t array_bytes = entries.size() * 16;
      check_field("message index", array_bytes);
      ie.u32(static_cast<std::uint32_t>(array_bytes));
      for (const auto& [log_time_ns, record_offset] : entries) {
        ie.u64(log_time_ns);
        ie.u64(record_offset);
      }
      entry.message_index_offsets[channel_id] = offset;
      put_record(Op::kMessageIndex, index);
    }
    entry.message_index_length = offset - index_start;
    entry.compressed_size = compressed.size();
    entry.uncompressed_size = chunk.size();
    chunk_indexes.push_back(std::move(entry));

    chunk.clear();
    chunk_index.clear();
    chunk_has_messages = false;
    chunk_start_ns = chunk_end_ns = 0;
  }

  // The summary offsets: one record per group, where it starts and how long it is.
  using SummaryGroups = std::vector<std::tuple<Op, std::uint64_t, std::uint64_t>>;

  // Writes one group of summary records and remembers where it is for the summary offsets.
  void put_group(Op op, const std::vector<std::string>& contents, SummaryGroups& groups) {
    if (contents.empty()) return;
    const std::uint64_t start = offset;
    for (const auto& c : contents) put_record(op, c);
    groups.emplace_back(op, start, offset - start);
  }

  // The data end closes the data section with the CRC of every byte before it.
  void put_data_end() {
    std::string data_end;
    Encoder(data_end).u32(static_cast<std::uint32_t>(crc));
    put_record(Op::kDataEnd, data_end);
  }

  // The counts and time range a reader takes from the summary instead of a full scan.
  [[nodiscard]] std::string statistics_record() const {
    std::string stats;
    Encoder se(stats);
    se.u64(message_count);
    se.u16(static_cast<std::uint16_t>(schema_records.size()));
    se.u32(static_cast<std::uint32_t>(channel_records.size()));
    se.u32(0);  // attachments: this writer writes none
    se.u32(static_cast<std::uint32_t>(metadata_indexes.size()));
    se.u32(static_cast<std::uint32_t>(chunk_indexes.size()));
    se.u64(start_ns);
    se.u64(end_ns);
    se.u32(static_cast<std::uint32_t>(channel_message_counts.size() * (2 + 8)));
    for (std::size_t id = 0; id < channel_message_counts.size(); ++id) {
      se.u16(static_cast<std::uint16_t>(id));
      se.u64(channel_message_counts[id]);
    }
    return stats;
  }

  // One chunk index per chunk: where it and its message indexes are, so a reader can seek.
  [[nodiscard]] std::vector<std::string> chunk_index_records() const {
    std::vector<std::string> records;
    for (const auto& c : chunk_indexes) {
      std::string r;
      Encoder e(r);
      e.u64(c.start_time_ns);
      e.u64(c.end_time_ns);
      e.u64(c.offset);
      e.u64(c.length);
      e.u32(static_cast<std::uint32_t>(c.message_index_offsets.size() * (2 + 8)));
      for (const auto& [channel_id, at] : c.message_index_offsets) {
        e.u16(channel_id);
        e.u64(at);
      }
      e.u64(c.message_index_length);
      e.str(to_string(options.compression));
      e.u64(c.compressed_size);
      e.u64(c.uncompressed_size);
      records.push_back(std::move(r));
    }
    return records;
  }

  // One metadata index per metadata record: its place and name.
  [[nodiscard]] std::vector<std::string> metadata_index_records() const {
    std::vector<std::string> records;
    for (const auto& m : metadata_indexes) {
      std::string r;
      Encoder e(r);
      e.u64(m.offset);
      e.u64(m.length);
      e.str(m.name);
      records.push_back(std::move(r));
    }
    return records;
  }

  void put_summary_offsets(const SummaryGroups& groups) {
    for (const auto& [op, start, length] : groups) {
      std::string r;
      Encoder e(r);
      e.u8(static_cast<std::uint8_t>(op));
      e.u64(start);
      e.u64(length);
      put_record(Op::kSummaryOffset, r);
    }
  }

  // The footer, then the closing magic. The summary CRC covers the footer up to and
  // including summary_offset_start.
  void put_footer(std::uint64_t summary_start, std::uint64_t summary_offset_start) {
    std::string footer;
    Encoder fe(footer);
    fe.u8(static_cast<std::uint8_t>(Op::kFooter));
    fe.u64(wire::kFooterContentBytes);
    fe.u64(summary_start);
    fe.u64(summary_offset_start);
    put(footer);
    std::string footer_crc;
    Encoder(footer_crc).u32(static_cast<std::uint32_t>(crc));
    put(footer_crc);
    put(wire::magic());
  }

  // The rest of the file after the last chunk: the data end, the summary section (schemas,
  // channels, statistics, the indexes, the summary offsets), the footer and the magic.
  void finish() {
    flush_chunk();
    put_data_end();
    const std::uint64_t summary_start = offset;
    crc = crc32_z(0, nullptr, 0);
    SummaryGroups groups;
    put_group(Op::kSchema, schema_records, groups);
    put_group(Op::kChannel, channel_records, groups);
    put_group(Op::kStatistics, {statistics_record()}, groups);
    put_group(Op::kChunkIndex, chunk_index_records(), groups);
    put_group(Op::kMetadataIndex, metadata_index_records(), groups);
    const std::uint64_t summary_offset_start = offset;
    put_summary_offsets(groups);
    put_footer(summary_start, summary_offset_start);
  }
};

Writer::Writer(WriterOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
}

Writer::~Writer() {
  try {
    close();
  } catch (...) {
    // A destructor must not throw; a caller who wants the error calls close() first.
  }
}

void Writer::open(const std::string& path) {
  Impl& w = *impl_;
  if (w.file != nullptr) {
    throw std::logic_error("mcap::Writer::open(" + path + "): already open on " + w.path);
  }
  check_field("profile", w.options.profile.size());
  check_field("library", w.options.library.size());
  const WriterOptions options = w.options;
  w = Impl{};
  w.options = options;
  w.path = path;
  errno = 0;
  w.file = std::fopen(path.c_str(), "wb");
  if (w.file == nullptr) {
    w.fail("cannot open for writing");
  }
  std::setvbuf(w.file, nullptr, _IOFBF, kFileBufferBytes);
  w.crc = crc32_z(0, nullptr, 0);
  try {
    w.put(wire::magic());
    std::string header;
    Encoder e(header);
    e.str(w.options.profile);
    e.str(w.options.library);
    w.put_record(Op::kHeader, header);
  } catch (...) {
    std::fclose(w.file);
    w.file = nullptr;
    throw;
  }
}

std::uint16_t Writer::add_schema(const std::string& name, const std::string& encoding,
                                 std::string_view data) {
  Impl& w = *impl_;
  w.require_open("add_schema");
  if (w.schema_records.size() >= kMaxSchemas) {
    throw std::length_error("mcap: add_schema(" + name + "): all 65535 schema ids are used");
  }
  check_field("schema name", name.size());
  check_field("schema encoding", encoding.size());
  check_field("schema data", data.size());
  const auto id = static_cast<std::uint16_t>(w.schema_records.size() + 1);
  std::string content;
  Encoder e(content);
  e.u16(id);
  e.str(name);
  e.str(encoding);
  e.str(data);
  // In the data section, outside chunks: it precedes every chunk that can refer to it.
  w.put_record(Op::kSchema, content);
  w.schema_records.push_back(std::move(content));
  return id;
}

std::uint16_t Writer::add_channel(std::uint16_t schema_id, const std::string& topic,
                                  const std::string& message_encoding,
                                  const std::map<std::string, std::string>& metadata) {
  Impl& w = *impl_;
  w.require_open("add_channel");
  if (schema_id > w.schema_records.size()) {
    throw std::invalid_argument("mcap: add_channel(" + topic + "): unknown schema id " +
                                std::to_string(schema_id) + " (" +
                                std::to_string(w.schema_records.size()) + " schemas added)");
  }
  if (w.channel_records.size() >= kMaxChannels) {
    throw std::length_error("mcap: add_channel(" + topic + "): all 65536 channel ids are used");
  }
  check_field("topic", topic.size());
  check_field("message encoding", message_encoding.size());
  const auto id = static_cast<std::uint16_t>(w.channel_records.size());
  std::string content;
  Encoder e(content);
  e.u16(id);
  e.u16(schema_id);
  e.str(topic);
  e.str(message_encoding);
  put_string_map(e, metadata);
  w.put_record(Op::kChannel, content);
  w.channel_records.push_back(std::move(content));
  w.channel_message_counts.push_back(0);
  return id;
}

void Writer::write(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time_ns,
                   std::uint64_t publish_time_ns, std::string_view data) {
  Impl& w = *impl_;
  w.require_open("write");
  if (channel_id >= w.channel_records.size()) {
    throw std::invalid_argument("mcap: write: unknown channel id " + std::to_string(channel_id) +
                                " (" + std::to_string(w.channel_records.size()) +
                                " channels added)");
  }
  const std::uint64_t at = w.chunk.size();
  Encoder e(w.chunk);
  e.u8(static_cast<std::uint8_t>(Op::kMessage));
  e.u64(wire::kMessageFixedBytes + data.size());
  e.u16(channel_id);
  e.u32(sequence);
  e.u64(log_time_ns);
  e.u64(publish_time_ns);
  e.raw(data);
  w.chunk_index[channel_id].emplace_back(log_time_ns, at);

  if (!w.chunk_has_messages) {
    w.chunk_start_ns = w.chunk_end_ns = log_time_ns;
    w.chunk_has_messages = true;
  } else {
    w.chunk_start_ns = std::min(w.chunk_start_ns, log_time_ns);
    w.chunk_end_ns = std::max(w.chunk_end_ns, log_time_ns);
  }
  if (w.message_count == 0) {
    w.start_ns = w.end_ns = log_time_ns;
  } else {
    w.start_ns = std::min(w.start_ns, log_time_ns);
    w.end_ns = std::max(w.end_ns, log_time_ns);
  }
  ++w.message_count;
  ++w.channel_message_counts[channel_id];

  if (w.chunk.size() >= w.options.chunk_size_bytes) {
    w.flush_chunk();
  }
}

void Writer::add_metadata(const std::string& name,
                          const std::map<std::string, std::string>& entries) {
  Impl& w = *impl_;
  w.require_open("add_metadata");
  check_field("metadata name", name.size());
  std::string content;
  Encoder e(content);
  e.str(name);
  put_string_map(e, entries);
  // Metadata is a data section record; the spec does not allow it inside a chunk.
  const std::uint64_t at = w.offset;
  w.put_record(Op::kMetadata, content);
  w.metadata_indexes.push_back({at, w.offset - at, name});
}

void Writer::close() {
  Impl& w = *impl_;
  if (w.file == nullptr) return;
  std::FILE* file = w.file;
  try {
    w.finish();
  } catch (...) {
    w.file = nullptr;
    std::fclose(file);
    throw;
  }
  w.file = nullptr;
  errno = 0;
  const bool flushed = std::fflush(file) == 0;
  const int flush_errno = errno;
  const bool closed = std::fclose(file) == 0;
  if (!flushed || !closed) {
    if (!flushed) errno = flush_errno;
    w.fail("write failed while closing");
  }
}

std::uint64_t Writer::messages_written() const noexcept { return impl_->message_count; }
std::uint64_t Writer::bytes_written() const noexcept { return impl_->offset; }
bool Writer::is_open() const noexcept { return impl_->file != nullptr; }

}  // namespace rtms::mcap
