#include "rtms/mcap/reader.hpp"

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "compression.hpp"
#include "wire.hpp"

namespace rtms::mcap {
namespace {

using wire::Op;

std::string hex(std::uint64_t v) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%llx", static_cast<unsigned long long>(v));
  return buf;
}

std::uint32_t crc_of(std::string_view bytes, uLong crc = 0) {
  return static_cast<std::uint32_t>(
      crc32_z(crc, reinterpret_cast<const Bytef*>(bytes.data()), bytes.size()));
}

// Where a byte sits, for error messages: a file offset, or a byte inside a chunk's
// uncompressed records (which have no file offset of their own; the chunk's is given).
struct Where {
  const std::string& path;
  std::uint64_t base;  // file offset of byte 0, or the chunk's file offset when in_chunk
  bool in_chunk = false;

  [[noreturn]] void fail(std::uint64_t at, const std::string& what) const {
    if (in_chunk) {
      throw std::runtime_error(path + ": offset " + std::to_string(base) +
                               ": chunk records, byte " + std::to_string(at) + ": " + what);
    }
    throw std::runtime_error(path + ": offset " + std::to_string(base + at) + ": " + what);
  }
};

// Reads a record's fields, checking each length against the bytes left in the record.
class Cursor {
 public:
  Cursor(std::string_view data, const Where& where, std::uint64_t start)
      : data_(data), where_(where), start_(start) {}

  std::uint16_t u16(const char* field) { return static_cast<std::uint16_t>(fixed(field, 2)); }
  std::uint32_t u32(const char* field) { return static_cast<std::uint32_t>(fixed(field, 4)); }
  std::uint64_t u64(const char* field) { return fixed(field, 8); }
  std::uint8_t u8(const char* field) { return static_cast<std::uint8_t>(fixed(field, 1)); }

  // uint32 length-prefixed (String, Bytes with a 4-byte length, and the body of a map).
  std::string_view prefixed32(const char* field) { return take(field, u32(field)); }
  // uint64 length-prefixed bytes (a chunk's records).
  std::string_view prefixed64(const char* field) { return take(field, u64(field)); }
  std::string_view rest() {
    std::string_view r = data_.substr(pos_);
    pos_ = data_.size();
    return r;
  }

  std::map<std::string, std::string> string_map(const char* field) {
    Cursor body = sub(field);
    std::map<std::string, std::string> out;
    while (!body.done()) {
      std::string key(body.prefixed32(field));
      out[key] = std::string(body.prefixed32(field));
    }
    return out;
  }

  // Map<uint16, uint64>: entries of 2 + 8 bytes.
  std::map<std::uint16_t, std::uint64_t> u16_u64_map(const char* field) {
    Cursor body = sub(field);
    std::map<std::uint16_t, std::uint64_t> out;
    while (!body.done()) {
      const std::uint16_t key = body.u16(field);
      out[key] = body.u64(field);
    }
    return out;
  }

  [[nodiscard]] bool done() const noexcept { return pos_ == data_.size(); }

 private:
  // The body of a uint32 length-prefixed map or array, as a cursor of its own.
  Cursor sub(const char* field) {
    const std::uint32_t bytes = u32(field);
    const std::uint64_t body_start = start_ + pos_;
    return Cursor(take(field, bytes), where_, body_start);
  }
  std::uint64_t fixed(const char* field, std::size_t bytes) {
    need(field, bytes);
    const std::uint64_t v = wire::load_le(data_.data() + pos_, bytes);
    pos_ += bytes;
    return v;
  }
  std::string_view take(const char* field, std::uint64_t bytes) {
    need(field, bytes);
    std::string_view r = data_.substr(pos_, static_cast<std::size_t>(bytes));
    pos_ += static_cast<std::size_t>(bytes);
    return r;
  }
  void need(const char* field, std::uint64_t bytes) const {
    if (bytes > data_.size() - pos_) {
      where_.fail(start_ + pos_, std::string(field) + ": needs " + std::to_string(bytes) +
                                     " bytes, the record has " +
                                     std::to_string(data_.size() - pos_) + " left");
    }
  }

  std::string_view data_;
  const Where& where_;
  std::uint64_t start_;  // offset of data_[0] relative to where_.base
  std::size_t pos_ = 0;
};

// One record in a buffer: its opcode, its offset (relative to the buffer's Where) and content.
struct RecordView {
  std::uint8_t op;
  std::uint64_t at;
  std::string_view content;
};

// Splits a buffer of records (a chunk's records, the summary section), checking every length.
template <typename F>
void for_each_record(std::string_view buffer, const Where& where, F&& f) {
  std::size_t pos = 0;
  while (pos < buffer.size()) {
    const std::size_t left = buffer.size() - pos;
    if (left < wire::kRecordPrefixBytes) {
      where.fail(pos, "truncated record: " + std::to_string(left) + " bytes left, need " +
                          std::to_string(wire::kRecordPrefixBytes));
    }
    const auto op = static_cast<std::uint8_t>(buffer[pos]);
    const std::uint64_t length = wire::load_le(buffer.data() + pos + 1, 8);
    if (op == 0) {
      where.fail(pos, "opcode 0 is not a record");
    }
    if (length > left - wire::kRecordPrefixBytes) {
      where.fail(pos, "record " + hex(op) + " of " + std::to_string(length) +
                          " bytes runs past the end (" +
                          std::to_string(left - wire::kRecordPrefixBytes) + " bytes left)");
    }
    f(RecordView{op, pos,
                 buffer.substr(pos + wire::kRecordPrefixBytes, static_cast<std::size_t>(length))});
    pos += wire::kRecordPrefixBytes + static_cast<std::size_t>(length);
  }
}

Schema parse_schema(const RecordView& r, const Where& where) {
  Cursor c(r.content, where, r.at + wire::kRecordPrefixBytes);
  Schema s;
  s.id = c.u16("schema id");
  s.name = c.prefixed32("schema name");
  s.encoding = c.prefixed32("schema encoding");
  s.data = c.prefixed32("schema data");
  return s;
}

Channel parse_channel(const RecordView& r, const Where& where) {
  Cursor c(r.content, where, r.at + wire::kRecordPrefixBytes);
  Channel ch;
  ch.id = c.u16("channel id");
  ch.schema_id = c.u16("channel schema_id");
  ch.topic = c.prefixed32("channel topic");
  ch.message_encoding = c.prefixed32("channel message_encoding");
  ch.metadata = c.string_map("channel metadata");
  return ch;
}

struct Statistics {
  std::uint64_t message_count;
  std::uint32_t chunk_count;
  std::uint64_t start_ns, end_ns;
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

Statistics parse_statistics(const RecordView& r, const Where& where) {
  Cursor c(r.content, where, r.at + wire::kRecordPrefixBytes);
  Statistics s;
  s.message_count = c.u64("statistics message_count");
  c.u16("statistics schema_count");
  c.u32("statistics channel_count");
  c.u32("statistics attachment_count");
  c.u32("statistics metadata_count");
  s.chunk_count = c.u32("statistics chunk_count");
  s.start_ns = c.u64("statistics message_start_time");
  s.end_ns = c.u64("statistics message_end_time");
  s.channel_message_counts = c.u16_u64_map("statistics channel_message_counts");
  return s;
}

// Checks that the fields of a summary section record lie within it.
void check_summary_record(const RecordView& r, const Where& where) {
  Cursor c(r.content, where, r.at + wire::kRecordPrefixBytes);
  switch (static_cast<Op>(r.op)) {
    case Op::kSchema:
      parse_schema(r, where);
      break;
    case Op::kChannel:
      parse_channel(r, where);
      break;
    case Op::kStatistics:
      parse_statistics(r, where);
      break;
    case Op::kChunkIndex:
      for (const char* f : {"chunk index message_start_time", "chunk index message_end_time",
                            "chunk index chunk_start_offset", "chunk index chunk_length"}) {
        c.u64(f);
      }
      c.u16_u64_map("chunk index message_index_offsets");
      c.u64("chunk index message_index_length");
      c.prefixed32("chunk index compression");
      c.u64("chunk index compressed_size");
      c.u64("chunk index uncompressed_size");
      break;
    case Op::kMetadataIndex:
      c.u64("metadata index offset");
      c.u64("metadata index length");
      c.prefixed32("metadata index name");
      break;
    case Op::kSummaryOffset:
      c.u8("summary offset group_opcode");
      c.u64("summary offset group_start");
      c.u64("summary offset group_length");
      break;
    default:
      break;
  }
}

// A chunk's records, decompressed and checked against the chunk's CRC (if not zero).
std::string chunk_records(const RecordView& r, const Where& where) {
  Cursor c(r.content, where, r.at + wire::kRecordPrefixBytes);
  c.u64("chunk message_start_time");
  c.u64("chunk message_end_time");
  const std::uint64_t uncompressed_size = c.u64("chunk uncompressed_size");
  const std::uint32_t stored_crc = c.u32("chunk uncompressed_crc");
  const std::string_view compression = c.prefixed32("chunk compression");
  const std::string_view records = c.prefixed64("chunk records");
  std::string plain;
  try {
    plain = detail::decompress(compression, records, uncompressed_size);
  } catch (const std::runtime_error& e) {
    where.fail(r.at, std::string("chunk: ") + e.what());
  }
  if (stored_crc != 0) {
    const std::uint32_t computed = crc_of(plain);
    if (computed != stored_crc) {
      where.fail(r.at, "chunk CRC mismatch: the chunk says " + hex(stored_crc) +
                           ", its records give " + hex(computed));
    }
  }
  return plain;
}

}  // namespace

struct Reader::ScanResult {
  Summary summary{};
};

Reader::Reader(const std::string& path) : path_(path) {
  errno = 0;
  file_.open(path, std::ios::binary);
  if (!file_) {
    throw std::runtime_error(path + ": cannot open for reading: " + std::strerror(errno));
  }
  file_.seekg(0, std::ios::end);
  const std::streamoff size = file_.tellg();
  if (size < 0) {
    throw std::runtime_error(path + ": cannot find the file's size");
  }
  file_size_ = static_cast<std::uint64_t>(size);
  const Where where{path_, 0};
  const std::size_t magic_bytes = wire::magic().size();
  if (file_size_ < magic_bytes) {
    where.fail(
        0, "not an MCAP file: " + std::to_string(file_size_) + " bytes, shorter than the magic");
  }
  std::string head(magic_bytes, '\0');
  file_.seekg(0);
  file_.read(head.data(), static_cast<std::streamsize>(head.size()));
  if (head.compare(0, 5, wire::magic().substr(0, 5)) != 0 ||
      head.compare(6, 2, wire::magic().substr(6, 2)) != 0) {
    where.fail(0, "not an MCAP file (no magic)");
  }
  if (head[5] != wire::magic()[5]) {
    where.fail(5, "MCAP major version '" + std::string(1, head[5]) + "', this reader reads '0'");
  }
  if (file_size_ - magic_bytes < wire::kRecordPrefixBytes) {
    where.fail(magic_bytes, "truncated: no header record after the magic");
  }
  std::string prefix(wire::kRecordPrefixBytes, '\0');
  file_.read(prefix.data(), static_cast<std::streamsize>(prefix.size()));
  if (static_cast<std::uint8_t>(prefix[0]) != static_cast<std::uint8_t>(Op::kHeader)) {
    where.fail(magic_bytes, "the first record is " + hex(static_cast<std::uint8_t>(prefix[0])) +
                                ", not a header (0x1)");
  }
  const std::uint64_t length = wire::load_le(prefix.data() + 1, 8);
  const std::uint64_t left = file_size_ - magic_bytes - wire::kRecordPrefixBytes;
  if (length > left) {
    where.fail(magic_bytes, "header of " + std::to_string(length) +
                                " bytes runs past the end of the file (" + std::to_string(left) +
                                " bytes left)");
  }
  std::string content(static_cast<std::size_t>(length), '\0');
  file_.read(content.data(), static_cast<std::streamsize>(content.size()));
  if (!file_) {
    where.fail(magic_bytes, "read error in the header");
  }
  Cursor c(content, where, magic_bytes + wire::kRecordPrefixBytes);
  profile_ = c.prefixed32("header profile");
  library_ = c.prefixed32("header library");
  data_start_ = magic_bytes + wire::kRecordPrefixBytes + length;
}

namespace {

// Reads [offset, offset + n) of an open file whose size is known; the caller has checked the
// range lies in the file.
std::string read_at(std::ifstream& file, const Where& where, std::uint64_t offset,
                    std::uint64_t n) {
  std::string out(static_cast<std::size_t>(n), '\0');
  file.clear();
  file.seekg(static_cast<std::streamoff>(offset));
  file.read(out.data(), static_cast<std::streamsize>(n));
  if (!file || static_cast<std::uint64_t>(file.gcount()) != n) {
    where.fail(offset, "read error (" + std::to_string(n) + " bytes)");
  }
  return out;
}

// The footer record before the closing magic (spec, "Footer").
struct Footer {
  std::uint64_t at;
  std::uint64_t summary_start;
  std::uint32_t summary_crc;
  std::string prefix;  // opcode, length, summary_start, summary_offset_start: what the CRC covers
};

constexpr std::uint64_t kTailBytes = wire::kFooterRecordBytes + wire::kMagic.size();

// nullopt when the file does not end with the magic (a recording that was never closed).
std::optional<Footer> read_footer(std::ifstream& file, const Where& where, std::uint64_t file_size,
                                  std::uint64_t data_start) {
  if (file_size < data_start + kTailBytes) {
    return std::nullopt;
  }
  const std::uint64_t at = file_size - kTailBytes;
  const std::string end = read_at(file, where, at, kTailBytes);
  if (std::string_view(end).substr(wire::kFooterRecordBytes) != wire::magic()) {
    return std::nullopt;
  }
  if (static_cast<std::uint8_t>(end[0]) != static_cast<std::uint8_t>(Op::kFooter) ||
      wire::load_le(end.data() + 1, 8) != wire::kFooterContentBytes) {
    where.fail(at, "the file ends with the magic but no footer record before it");
  }
  Footer f{at, wire::load_le(end.data() + 9, 8),
           static_cast<std::uint32_t>(wire::load_le(end.data() + 25, 4)),
           end.substr(0, wire::kFooterRecordBytes - 4)};
  if (f.summary_start != 0 && (f.summary_start < data_start || f.summary_start > at)) {
    where.fail(at + wire::kRecordPrefixBytes,
               "footer summary_start " + std::to_string(f.summary_start) +
                   " is outside the file's records [" + std::to_string(data_start) + ", " +
                   std::to_string(at) + "]");
  }
  return f;
}

// `covered` holds the bytes from the summary start (or the footer, with no summary) up to
// the footer; the CRC also covers the footer's own fields before summary_crc.
void check_summary_crc(const Footer& f, std::string_view covered, const Where& where) {
  if (f.summary_crc == 0) return;
  const std::uint32_t computed = crc_of(f.prefix, crc_of(covered));
  if (computed != f.summary_crc) {
    where.fail(f.summary_start != 0 ? f.summary_start : f.at,
               "summary CRC mismatch: footer says " + hex(f.summary_crc) +
                   ", the summary section gives " + hex(computed));
  }
}

}  // namespace

std::optional<Summary> Reader::summary_from_footer() const {
  const Where where{path_, 0};
  const std::optional<Footer> footer = read_footer(file_, where, file_size_, data_start_);
  if (!footer || footer->summary_start == 0) {
    return std::nullopt;  // never closed, or closed with no summary: only a scan can tell
  }
  const std::uint64_t summary_start = footer->summary_start;
  const std::string section = read_at(file_, where, summary_start, footer->at - summary_start);
  check_summary_crc(*footer, section, where);
  Summary s{};
  bool have_statistics = false;
  const Where in_summary{path_, summary_start};
  for_each_record(section, in_summary, [&](const RecordView& r) {
    switch (static_cast<Op>(r.op)) {
      case Op::kSchema: {
        Schema schema = parse_schema(r, in_summary);
        if (schema.id != 0) s.schemas[schema.id] = std::move(schema);
        break;
      }
      case Op::kChannel: {
        Channel ch = parse_channel(r, in_summary);
        s.channels[ch.id] = std::move(ch);
        break;
      }
      case Op::kStatistics: {
        const Statistics st = parse_statistics(r, in_summary);
        s.message_count = st.message_count;
        s.chunk_count = st.chunk_count;
        s.message_start_time_ns = st.start_ns;
        s.message_end_time_ns = st.end_ns;
        s.channel_message_counts = st.channel_message_counts;
        have_statistics = true;
        break;
      }
      default:
        check_summary_record(r, in_summary);
        break;
    }
  });
  if (!have_statistics) {
    return std::nullopt;  // counts and times are only in the messages themselves
  }
  return s;
}

namespace {

/// A scan's summary, tallied from the data section's records (schemas, channels and
/// messages, in the data section or inside a chunk); each message also goes to f, if given.
class Tally {
 public:
  Tally(Summary& s, const std::function<void(const Message&)>* f) : s_(s), f_(f) {}

  void chunk() { ++s_.chunk_count; }

  void record(const RecordView& r, const Where& w) {
    switch (static_cast<Op>(r.op)) {
      case Op::kSchema: {
        Schema schema = parse_schema(r, w);
        if (schema.id != 0) s_.schemas[schema.id] = std::move(schema);
        break;
      }
      case Op::kChannel: {
        Channel ch = parse_channel(r, w);
        s_.channel_message_counts.try_emplace(ch.id, 0);
        s_.channels[ch.id] = std::move(ch);
        break;
      }
      case Op::kMessage:
        message(r, w);
        break;
      default:
        break;  // other records (and private ones) carry no messages
    }
  }

 private:
  // A message counts for its channel and widens the time range; its channel must come first.
  void message(const RecordView& r, const Where& w) {
    Cursor c(r.content, w, r.at + wire::kRecordPrefixBytes);
    Message m;
    m.channel_id = c.u16("message channel_id");
    m.sequence = c.u32("message sequence");
    m.log_time_ns = c.u64("message log_time");
    m.publish_time_ns = c.u64("message publish_time");
    if (s_.channels.count(m.channel_id) == 0) {
      w.fail(r.at, "message on channel " + std::to_string(m.channel_id) +
                       ", which no channel record before it defines");
    }
    m.data = c.rest();
    ++s_.message_count;
    ++s_.channel_message_counts[m.channel_id];
    if (!any_message_) {
      s_.message_start_time_ns = s_.message_end_time_ns = m.log_time_ns;
      any_message_ = true;
    } else {
      s_.message_start_time_ns = std::min(s_.message_start_time_ns, m.log_time_ns);
      s_.message_end_time_ns = std::max(s_.message_end_time_ns, m.log_time_ns);
    }
    if (f_ != nullptr) (*f_)(m);
  }

  Summary& s_;
  const std::function<void(const Message&)>* f_;
  bool any_message_ = false;
};

/// A record's prefix (opcode and length) read from the file at pos, checked to be a record
/// whose content lies inside the file.
struct RecordPrefix {
  std::string bytes;
  std::uint8_t op;
  std::uint64_t length;
};

RecordPrefix read_record_prefix(std::ifstream& file, const Where& where, std::uint64_t file_size,
                                std::uint64_t pos) {
  if (file_size - pos < wire::kRecordPrefixBytes) {
    where.fail(pos, file_size == pos
                        ? "file ends with no data end or footer (truncated?)"
                        : "truncated record: " + std::to_string(file_size - pos) +
                              " bytes left, need " + std::to_string(wire::kRecordPrefixBytes));
  }
  RecordPrefix p{read_at(file, where, pos, wire::kRecordPrefixBytes), 0, 0};
  p.op = static_cast<std::uint8_t>(p.bytes[0]);
  p.length = wire::load_le(p.bytes.data() + 1, 8);
  const std::uint64_t left = file_size - pos - wire::kRecordPrefixBytes;
  if (p.op == 0) {
    where.fail(pos, "opcode 0 is not a record");
  }
  if (p.length > left) {
    where.fail(pos, "record " + hex(p.op) + " of " + std::to_string(p.length) +
                        " bytes runs past the end of the file (" + std::to_string(left) +
                        " bytes left)");
  }
  return p;
}

/// Where the data section ended: just past its data end record, or (a file with none, as
/// the spec's diagrams show) at the footer.
struct DataSectionEnd {
  std::uint64_t data_end = 0;
  std::uint64_t footer_at = 0;
};

/// Walks the data section record by record from data_start, tallying each (a chunk's
/// records decompressed), up to the data end record, whose CRC must match the bytes
/// before it, or the footer.
DataSectionEnd walk_data_section(std::ifstream& file, const Where& where, std::uint64_t file_size,
                                 std::uint64_t data_start, Tally& tally) {
  uLong crc = crc_of(read_at(file, where, 0, data_start));
  for (std::uint64_t pos = data_start;;) {
    const RecordPrefix p = read_record_prefix(file, where, file_size, pos);
    if (p.op == static_cast<std::uint8_t>(Op::kFooter)) return {0, pos};
    const std::string content = read_at(file, where, pos + wire::kRecordPrefixBytes, p.length);
    if (p.op == static_cast<std::uint8_t>(Op::kDataEnd)) {
      Cursor c(content, where, pos + wire::kRecordPrefixBytes);
      const std::uint32_t stored = c.u32("data end data_section_crc");
      if (stored != 0 && stored != static_cast<std::uint32_t>(crc)) {
        where.fail(pos, "data section CRC mismatch: data end says " + hex(stored) + ", bytes [0, " +
                            std::to_string(pos) + ") give " + hex(crc));
      }
      return {pos + wire::kRecordPrefixBytes + p.length, 0};
    }
    crc = crc_of(content, crc_of(p.bytes, crc));
    const RecordView r{p.op, pos, content};
    if (p.op == static_cast<std::uint8_t>(Op::kChunk)) {
      tally.chunk();
      const std::string plain = chunk_records(r, where);
      const Where in_chunk{where.path, pos, true};
      for_each_record(plain, in_chunk,
                      [&](const RecordView& inner) { tally.record(inner, in_chunk); });
    } else {
      tally.record(r, where);
    }
    pos += wire::kRecordPrefixBytes + p.length;
  }
}

/// The rest of the file after the data section: a footer and the closing magic where the
/// data section says, the summary CRC, then every record between the data end and the
/// footer.
void check_after_data_section(std::ifstream& file, const Where& where, std::uint64_t file_size,
                              std::uint64_t data_start, const DataSectionEnd& end) {
  const std::optional<Footer> footer = read_footer(file, where, file_size, data_start);
  const std::uint64_t section_start = end.data_end != 0 ? end.data_end : end.footer_at;
  if (!footer || footer->at < section_start || (end.data_end == 0 && footer->at != end.footer_at)) {
    where.fail(section_start, "no footer and closing magic at the end of the file (truncated?)");
  }
  if (footer->summary_start != 0 && footer->summary_start < section_start) {
    where.fail(footer->at + wire::kRecordPrefixBytes, "footer summary_start " +
                                                          std::to_string(footer->summary_start) +
                                                          " is before the data end");
  }
  const std::string section = read_at(file, where, section_start, footer->at - section_start);
  const std::uint64_t crc_from = footer->summary_start != 0 ? footer->summary_start : footer->at;
  check_summary_crc(*footer, std::string_view(section).substr(crc_from - section_start), where);
  const Where in_summary{where.path, section_start};
  for_each_record(section, in_summary,
                  [&](const RecordView& r) { check_summary_record(r, in_summary); });
}

}  // namespace

Reader::ScanResult Reader::scan(const std::function<void(const Message&)>* f) const {
  const Where where{path_, 0};
  ScanResult result;
  Tally tally(result.summary, f);
  const DataSectionEnd end = walk_data_section(file_, where, file_size_, data_start_, tally);
  if (f == nullptr) {
    return result;  // a summary needs only the data section
  }
  check_after_data_section(file_, where, file_size_, data_start_, end);
  return result;
}

const Summary& Reader::summary() const {
  if (!summary_) {
    summary_ = summary_from_footer();
    if (!summary_) summary_ = scan(nullptr).summary;
  }
  return *summary_;
}

void Reader::for_each_message(const std::function<void(const Message&)>& f) { scan(&f); }

std::uint16_t Reader::channel_id(std::string_view topic) const {
  const Summary& s = summary();
  std::string topics;
  for (const auto& [id, ch] : s.channels) {
    if (ch.topic == topic) return id;
    topics += (topics.empty() ? "" : ", ") + ch.topic;
  }
  throw std::out_of_range(path_ + ": no channel on topic '" + std::string(topic) +
                          "'; the file's topics: " + (topics.empty() ? "(none)" : topics));
}

}  // namespace rtms::mcap
