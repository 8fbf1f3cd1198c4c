// The MCAP writer and reader: round trips through each compression, the index records the
// spec asks for, and the reader's refusal of damaged, truncated and hostile files.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "rtms/mcap/reader.hpp"
#include "rtms/mcap/writer.hpp"

namespace rtms::mcap {
namespace {

namespace fs = std::filesystem;

// A file per test: ctest runs the cases in parallel processes.
fs::path temp_file(const std::string& suffix = "") {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = std::string(info->test_suite_name()) + "_" + info->name() + suffix;
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  const fs::path dir = fs::temp_directory_path() / ("rtms_mcap_test_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return dir / (name + ".mcap");
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void spit(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::uint64_t le(const std::string& s, std::size_t at, std::size_t bytes) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < bytes; ++i) {
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(s[at + i])) << (8 * i);
  }
  return v;
}

// The test's own walk over a file's top-level records (trusting lengths: our files only).
struct RawRecord {
  std::uint8_t op;
  std::size_t offset;
  std::string content;
};

std::vector<RawRecord> walk(const std::string& bytes) {
  std::vector<RawRecord> out;
  std::size_t pos = 8;
  while (pos + 9 <= bytes.size() - 8) {
    const auto op = static_cast<std::uint8_t>(bytes[pos]);
    const auto len = static_cast<std::size_t>(le(bytes, pos + 1, 8));
    out.push_back({op, pos, bytes.substr(pos + 9, len)});
    pos += 9 + len;
  }
  return out;
}

std::vector<RawRecord> of_op(const std::vector<RawRecord>& records, std::uint8_t op) {
  std::vector<RawRecord> out;
  for (const auto& r : records) {
    if (r.op == op) out.push_back(r);
  }
  return out;
}

std::vector<Message> read_all(const fs::path& p) {
  Reader reader(p.string());
  std::vector<Message> out;
  reader.for_each_message([&](const Message& m) { out.push_back(m); });
  return out;
}

std::string expect_throw_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no std::runtime_error";
  return {};
}

// Writes `n` messages round-robin on three channels (two JSON, one raw bytes), with log
// times that step back now and then so start/end are not simply first/last.
std::vector<Message> write_sample(const fs::path& p, WriterOptions options, int n) {
  Writer w(std::move(options));
  w.open(p.string());
  const auto json = w.add_schema("rtms.Cycle", "jsonschema", R"({"type":"object"})");
  const auto raw = w.add_schema("rtms.Raw", "", "");
  const std::uint16_t channels[] = {
      w.add_channel(json, "/rtms/a", "json", {{"unit", "ns"}}),
      w.add_channel(json, "/rtms/b", "json"),
      w.add_channel(raw, "/rtms/raw", "octets"),
  };
  std::vector<Message> sent;
  for (int i = 0; i < n; ++i) {
    Message m{};
    m.channel_id = channels[i % 3];
    m.sequence = static_cast<std::uint32_t>(i);
    const std::uint64_t back_ns = i % 7 == 1 ? 1'500'000 : 0;
    m.log_time_ns = std::uint64_t{1'000'000'000} +
                    std::uint64_t{1'000'000} * static_cast<std::uint64_t>(i) - back_ns;
    m.publish_time_ns = m.log_time_ns - 10;
    if (m.channel_id == channels[2]) {
      m.data = std::string(static_cast<std::size_t>(i % 5), '\0') + "bin" + std::to_string(i);
    } else {
      m.data = R"({"i":)" + std::to_string(i) + R"(,"q_rad":[0.1,0.2,0.3]})";
    }
    w.write(m.channel_id, m.sequence, m.log_time_ns, m.publish_time_ns, m.data);
    sent.push_back(m);
  }
  w.close();
  return sent;
}

void expect_same(const std::vector<Message>& got, const std::vector<Message>& sent) {
  ASSERT_EQ(got.size(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_EQ(got[i].channel_id, sent[i].channel_id) << i;
    EXPECT_EQ(got[i].sequence, sent[i].sequence) << i;
    EXPECT_EQ(got[i].log_time_ns, sent[i].log_time_ns) << i;
    EXPECT_EQ(got[i].publish_time_ns, sent[i].publish_time_ns) << i;
    EXPECT_EQ(got[i].data, sent[i].data) << i;
  }
}

class RoundTrip : public ::testing::TestWithParam<Compression> {};

TEST_P(RoundTrip, EveryMessageComesBackInOrder) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.compression = GetParam();
  options.profile = "rtms-test";
  const auto sent = write_sample(p, options, 500);
  expect_same(read_all(p), sent);

  Reader reader(p.string());
  EXPECT_EQ(reader.profile(), "rtms-test");
  EXPECT_EQ(reader.library(), "rtms");
  const Summary& s = reader.summary();
  ASSERT_EQ(s.schemas.size(), 2U);
  EXPECT_EQ(s.schemas.at(1).name, "rtms.Cycle");
  EXPECT_EQ(s.schemas.at(1).encoding, "jsonschema");
  EXPECT_EQ(s.schemas.at(1).data, R"({"type":"object"})");
  ASSERT_EQ(s.channels.size(), 3U);
  EXPECT_EQ(s.channels.at(0).topic, "/rtms/a");
  EXPECT_EQ(s.channels.at(0).message_encoding, "json");
  EXPECT_EQ(s.channels.at(0).metadata, (std::map<std::string, std::string>{{"unit", "ns"}}));
  EXPECT_EQ(s.channels.at(2).schema_id, 2);
}

TEST_P(RoundTrip, ChunksSayTheirCompression) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.compression = GetParam();
  write_sample(p, options, 30);
  const auto chunks = of_op(walk(slurp(p)), 0x06);
  ASSERT_EQ(chunks.size(), 1U);
  const std::string& c = chunks[0].content;
  const auto name_len = static_cast<std::size_t>(le(c, 28, 4));
  EXPECT_EQ(c.substr(32, name_len), to_string(GetParam()));
  const auto uncompressed = le(c, 16, 8);
  const auto stored = le(c, 32 + name_len, 8);
  if (GetParam() == Compression::kNone) {
    EXPECT_EQ(stored, uncompressed);
  } else {
    EXPECT_LT(stored, uncompressed);  // 30 similar JSON messages compress
  }
}

INSTANTIATE_TEST_SUITE_P(Compressions, RoundTrip,
                         ::testing::Values(Compression::kNone, Compression::kZstd,
                                           Compression::kLz4),
                         [](const ::testing::TestParamInfo<Compression>& param_info) {
                           return std::string(param_info.param == Compression::kNone
                                                  ? "none"
                                                  : to_string(param_info.param));
                         });

TEST(Compression, NamesAreTheSpecsAndTheConfigs) {
  EXPECT_STREQ(to_string(Compression::kNone), "");
  EXPECT_STREQ(to_string(Compression::kZstd), "zstd");
  EXPECT_STREQ(to_string(Compression::kLz4), "lz4");
  EXPECT_EQ(compression_from_string("none"), Compression::kNone);
  EXPECT_EQ(compression_from_string("zstd"), Compression::kZstd);
  EXPECT_EQ(compression_from_string("lz4"), Compression::kLz4);
  EXPECT_EQ(compression_from_string("gzip"), std::nullopt);
  EXPECT_EQ(compression_from_string("ZSTD"), std::nullopt);
}

// Small chunks: many of them, each followed by one message index per channel in it, whose
// entries point at that channel's message records inside the (uncompressed) chunk.
TEST(Chunks, ManySmallChunksEachCarryMessageIndexes) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.compression = Compression::kNone;
  options.chunk_size_bytes = 512;
  const auto sent = write_sample(p, options, 600);
  const std::string bytes = slurp(p);
  const auto records = walk(bytes);

  std::size_t chunks = 0;
  std::size_t indexed_messages = 0;
  for (std::size_t i = 0; i < records.size(); ++i) {
    if (records[i].op != 0x06) continue;
    ++chunks;
    const std::string& c = records[i].content;
    const auto name_len = static_cast<std::size_t>(le(c, 28, 4));
    const std::string plain = c.substr(32 + name_len + 8);
    std::set<std::uint16_t> channels_in_chunk;
    for (std::size_t at = 0; at < plain.size();) {
      EXPECT_EQ(plain[at], 0x05);
      channels_in_chunk.insert(static_cast<std::uint16_t>(le(plain, at + 9, 2)));
      at += 9 + static_cast<std::size_t>(le(plain, at + 1, 8));
    }
    std::set<std::uint16_t> indexed_channels;
    for (std::size_t j = i + 1; j < records.size() && records[j].op == 0x07; ++j) {
      const std::string& idx = records[j].content;
      const auto channel = static_cast<std::uint16_t>(le(idx, 0, 2));
      indexed_channels.insert(channel);
      const auto n = static_cast<std::size_t>(le(idx, 2, 4)) / 16;
      for (std::size_t k = 0; k < n; ++k) {
        const std::uint64_t log_time = le(idx, 6 + 16 * k, 8);
        const auto at = static_cast<std::size_t>(le(idx, 6 + 16 * k + 8, 8));
        ASSERT_LT(at, plain.size());
        EXPECT_EQ(plain[at], 0x05);
        EXPECT_EQ(le(plain, at + 9, 2), channel);
        EXPECT_EQ(le(plain, at + 9 + 6, 8), log_time);
        ++indexed_messages;
      }
    }
    EXPECT_EQ(indexed_channels, channels_in_chunk) << "chunk at " << records[i].offset;
  }
  EXPECT_GT(chunks, 20U);
  EXPECT_EQ(indexed_messages, sent.size());

  // One chunk index per chunk in the summary, each pointing at its chunk.
  const auto indexes = of_op(records, 0x08);
  ASSERT_EQ(indexes.size(), chunks);
  for (const auto& idx : indexes) {
    const auto chunk_at = static_cast<std::size_t>(le(idx.content, 16, 8));
    ASSERT_LT(chunk_at, bytes.size());
    EXPECT_EQ(bytes[chunk_at], 0x06);
  }
  Reader reader(p.string());
  EXPECT_EQ(reader.summary().chunk_count, chunks);
  expect_same(read_all(p), sent);
}

TEST(Chunks, ZeroChunkSizeClosesAChunkPerMessage) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.chunk_size_bytes = 0;
  write_sample(p, options, 10);
  EXPECT_EQ(Reader(p.string()).summary().chunk_count, 10U);
}

TEST(Summary, CountsTimesAndChunksFromTheStatistics) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.chunk_size_bytes = 1024;
  const auto sent = write_sample(p, options, 301);
  Reader reader(p.string());
  const Summary& s = reader.summary();
  EXPECT_EQ(s.message_count, 301U);
  EXPECT_EQ(s.channel_message_counts,
            (std::map<std::uint16_t, std::uint64_t>{{0, 101}, {1, 100}, {2, 100}}));
  std::uint64_t lo = UINT64_MAX, hi = 0;
  for (const auto& m : sent) {
    lo = std::min(lo, m.log_time_ns);
    hi = std::max(hi, m.log_time_ns);
  }
  EXPECT_EQ(s.message_start_time_ns, lo);
  EXPECT_EQ(s.message_end_time_ns, hi);
  EXPECT_NE(s.message_start_time_ns, sent.front().log_time_ns);  // a stepped-back time
  EXPECT_GT(s.chunk_count, 1U);
  EXPECT_EQ(s.chunk_count, of_op(walk(slurp(p)), 0x06).size());
}

// A file whose footer points at no summary: the reader scans the data section and finds the
// same summary.
TEST(Summary, WithoutASummarySectionALinearScanGivesTheSame) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.chunk_size_bytes = 700;
  write_sample(p, options, 200);
  const Summary from_index = Reader(p.string()).summary();

  const std::string bytes = slurp(p);
  const auto data_end = of_op(walk(bytes), 0x0F).at(0);
  std::string cut = bytes.substr(0, data_end.offset + 9 + 4);
  cut += '\x02';
  cut += std::string("\x14\0\0\0\0\0\0\0", 8);
  cut += std::string(20, '\0');  // summary_start 0, summary_offset_start 0, no CRC
  cut += bytes.substr(bytes.size() - 8);
  const fs::path q = temp_file("_cut");
  spit(q, cut);
  Reader reader(q.string());
  const Summary& scanned = reader.summary();
  EXPECT_EQ(scanned.message_count, from_index.message_count);
  EXPECT_EQ(scanned.channel_message_counts, from_index.channel_message_counts);
  EXPECT_EQ(scanned.chunk_count, from_index.chunk_count);
  EXPECT_EQ(scanned.message_start_time_ns, from_index.message_start_time_ns);
  EXPECT_EQ(scanned.message_end_time_ns, from_index.message_end_time_ns);
  EXPECT_EQ(scanned.channels.size(), from_index.channels.size());
  EXPECT_EQ(scanned.schemas.size(), from_index.schemas.size());
  EXPECT_EQ(read_all(q).size(), 200U);
}

TEST(Summary, AnEmptyRecordingHasNoMessagesAndZeroTimes) {
  const fs::path p = temp_file();
  {
    Writer w;
    w.open(p.string());
  }  // the destructor closes it
  Reader reader(p.string());
  EXPECT_EQ(reader.summary().message_count, 0U);
  EXPECT_EQ(reader.summary().chunk_count, 0U);
  EXPECT_EQ(reader.summary().message_start_time_ns, 0U);
  EXPECT_EQ(reader.summary().message_end_time_ns, 0U);
  EXPECT_TRUE(read_all(p).empty());
}

TEST(Metadata, RecordsInTheDataSectionAndIndexedInTheSummary) {
  const fs::path p = temp_file();
  Writer w;
  w.open(p.string());
  const auto ch = w.add_channel(0, "/x", "octets");
  w.write(ch, 0, 1, 1, "a");
  w.add_metadata("rtms_session", {{"rig", "hp3j"}, {"operator", "test"}});
  w.add_metadata("empty", {});
  w.close();
  const std::string bytes = slurp(p);
  const auto records = walk(bytes);
  const auto metadata = of_op(records, 0x0C);
  ASSERT_EQ(metadata.size(), 2U);
  const std::string& m = metadata[0].content;
  ASSERT_EQ(le(m, 0, 4), 12U);
  EXPECT_EQ(m.substr(4, 12), "rtms_session");
  // Map: byte length, then key/value strings in key order.
  EXPECT_EQ(le(m, 16, 4), (4U + 8) + (4 + 4) + (4 + 3) + (4 + 4));
  EXPECT_EQ(m.substr(20 + 4, 8), "operator");
  const auto indexes = of_op(records, 0x0D);
  ASSERT_EQ(indexes.size(), 2U);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(le(indexes[i].content, 0, 8), metadata[i].offset);
    EXPECT_EQ(le(indexes[i].content, 8, 8), metadata[i].content.size() + 9);
  }
  EXPECT_EQ(indexes[1].content.substr(20), "empty");
  // The statistics count them: metadata_count sits after message, schema, channel and
  // attachment counts.
  const auto stats = of_op(records, 0x0B).at(0).content;
  EXPECT_EQ(le(stats, 8 + 2 + 4 + 4, 4), 2U);
  EXPECT_EQ(read_all(p).size(), 1U);
}

TEST(Ids, SchemasFromOneChannelsFromZero) {
  const fs::path p = temp_file();
  Writer w;
  w.open(p.string());
  EXPECT_EQ(w.add_schema("A", "jsonschema", "{}"), 1);
  EXPECT_EQ(w.add_schema("B", "jsonschema", "{}"), 2);
  EXPECT_EQ(w.add_channel(1, "/a", "json"), 0);
  EXPECT_EQ(w.add_channel(2, "/b", "json"), 1);
  EXPECT_EQ(w.add_channel(0, "/schemaless", "octets"), 2);  // 0: "no schema" (spec)
  EXPECT_THROW(w.add_channel(3, "/c", "json"), std::invalid_argument);
  EXPECT_THROW(w.write(3, 0, 0, 0, "x"), std::invalid_argument);
  w.write(1, 7, 5, 5, "{}");
  EXPECT_EQ(w.messages_written(), 1U);
  w.close();

  Reader reader(p.string());
  EXPECT_EQ(reader.channel_id("/a"), 0);
  EXPECT_EQ(reader.channel_id("/b"), 1);
  EXPECT_EQ(reader.channel_id("/schemaless"), 2);
  try {
    reader.channel_id("/nope");
    ADD_FAILURE() << "no std::out_of_range";
  } catch (const std::out_of_range& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("/nope"), std::string::npos) << what;
    EXPECT_NE(what.find("/a, /b, /schemaless"), std::string::npos) << what;
  }
  const auto got = read_all(p);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0].channel_id, 1);
  EXPECT_EQ(got[0].sequence, 7U);
}

TEST(WriterErrors, UnwritablePathNamesTheFileAndTheReason) {
  Writer w;
  const std::string path = "/nonexistent-rtms-dir/x.mcap";
  try {
    w.open(path);
    ADD_FAILURE() << "opened " << path;
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("No such file or directory"), std::string::npos) << what;
  }
  EXPECT_FALSE(w.is_open());
  EXPECT_THROW(w.add_schema("A", "", ""), std::logic_error);
  EXPECT_THROW(w.write(0, 0, 0, 0, ""), std::logic_error);
  EXPECT_NO_THROW(w.close());
}

TEST(WriterErrors, AFullDiskThrowsNamingTheFile) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  Writer w;
  w.open("/dev/full");
  const auto ch = w.add_channel(0, "/x", "octets");
  const std::string payload(4096, 'x');
  const std::string what = expect_throw_message([&] {
    for (int i = 0; i < 2000; ++i) w.write(ch, 0, 0, 0, payload);
    w.close();
  });
  EXPECT_NE(what.find("/dev/full"), std::string::npos) << what;
  EXPECT_NE(what.find("No space left on device"), std::string::npos) << what;
}

TEST(Writer, CloseIsIdempotentAndCountsBytes) {
  const fs::path p = temp_file();
  Writer w;
  EXPECT_FALSE(w.is_open());
  w.open(p.string());
  EXPECT_TRUE(w.is_open());
  const auto ch = w.add_channel(0, "/x", "octets");
  w.write(ch, 0, 0, 0, "x");
  w.close();
  EXPECT_FALSE(w.is_open());
  EXPECT_EQ(w.bytes_written(), fs::file_size(p));
  w.close();
  EXPECT_EQ(w.bytes_written(), fs::file_size(p));
  EXPECT_THROW(w.open(p.string()); w.open(p.string()), std::logic_error);
}

// --- damaged files ---------------------------------------------------------------------

TEST(Damage, AFlippedByteInAChunkIsACrcErrorNamingTheChunk) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.compression = Compression::kNone;
  write_sample(p, options, 50);
  std::string bytes = slurp(p);
  const auto chunk = of_op(walk(bytes), 0x06).at(0);
  ASSERT_NO_THROW(read_all(p));  // the twin: intact, it reads

  bytes[chunk.offset + chunk.content.size()] ^= 0x01;  // in the last message's data
  spit(p, bytes);
  const std::string what = expect_throw_message([&] { read_all(p); });
  EXPECT_NE(what.find(p.string() + ": offset " + std::to_string(chunk.offset) + ": chunk CRC"),
            std::string::npos)
      << what;
}

TEST(Damage, AFlippedByteInACompressedChunkIsAnError) {
  for (const Compression c : {Compression::kZstd, Compression::kLz4}) {
    const fs::path p = temp_file(to_string(c));
    WriterOptions options;
    options.compression = c;
    write_sample(p, options, 50);
    std::string bytes = slurp(p);
    const auto chunk = of_op(walk(bytes), 0x06).at(0);
    bytes[chunk.offset + chunk.content.size() / 2] ^= 0x40;
    spit(p, bytes);
    const std::string what = expect_throw_message([&] { read_all(p); });
    EXPECT_NE(what.find(": offset " + std::to_string(chunk.offset) + ": chunk"), std::string::npos)
        << what;
  }
}

TEST(Damage, AFlippedByteOutsideChunksIsADataSectionCrcError) {
  const fs::path p = temp_file();
  write_sample(p, {}, 10);
  std::string bytes = slurp(p);
  const auto records = walk(bytes);
  const auto schema = of_op(records, 0x03).at(0);
  bytes[schema.offset + 9 + schema.content.size() - 2] ^= 0x01;  // in the schema's data
  spit(p, bytes);
  const std::string what = expect_throw_message([&] { read_all(p); });
  EXPECT_NE(what.find("data section CRC mismatch"), std::string::npos) << what;
  EXPECT_NE(what.find("offset " + std::to_string(of_op(records, 0x0F).at(0).offset)),
            std::string::npos)
      << what;
}

TEST(Damage, AFlippedByteInTheSummaryIsASummaryCrcError) {
  const fs::path p = temp_file();
  write_sample(p, {}, 10);
  std::string bytes = slurp(p);
  const auto records = walk(bytes);
  const auto summary_channel = of_op(records, 0x04).back();  // the summary's copy
  bytes[summary_channel.offset + 9 + 8 + 1] ^= 0x01;         // in its topic
  spit(p, bytes);
  Reader reader(p.string());
  const std::string what = expect_throw_message([&] { (void)reader.summary(); });
  EXPECT_NE(what.find("summary CRC mismatch"), std::string::npos) << what;
  const std::string full = expect_throw_message([&] { read_all(p); });
  EXPECT_NE(full.find("summary CRC mismatch"), std::string::npos) << full;
}

TEST(Damage, AnUnknownCompressionIsNamed) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.compression = Compression::kLz4;
  write_sample(p, options, 10);
  std::string bytes = slurp(p);
  const auto chunk = of_op(walk(bytes), 0x06).at(0);
  ASSERT_EQ(bytes.substr(chunk.offset + 9 + 32, 3), "lz4");
  bytes[chunk.offset + 9 + 34] = 'X';
  spit(p, bytes);
  const std::string what = expect_throw_message([&] { read_all(p); });
  EXPECT_NE(what.find("offset " + std::to_string(chunk.offset) +
                      ": chunk: unknown chunk compression 'lzX'"),
            std::string::npos)
      << what;
}

// Every prefix of a valid file is refused: by the constructor or by the full read, with an
// error, never a crash (the sanitizer build runs this too).
TEST(Damage, EveryTruncationIsAnError) {
  const fs::path p = temp_file();
  WriterOptions options;
  options.chunk_size_bytes = 300;
  write_sample(p, options, 40);
  const std::string bytes = slurp(p);
  const fs::path q = temp_file("_cut");
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    spit(q, bytes.substr(0, n));
    bool threw = false;
    try {
      Reader reader(q.string());
      reader.for_each_message([](const Message&) {});
    } catch (const std::runtime_error& e) {
      threw = true;
      EXPECT_NE(std::string(e.what()).find(q.string() + ": offset "), std::string::npos)
          << e.what();
    }
    EXPECT_TRUE(threw) << "a file cut to " << n << " of " << bytes.size() << " bytes read";
  }
}

// Random bytes, random bytes after a valid start, and valid files with random bytes changed:
// each either reads or throws std::runtime_error (seeded, so a failure repeats).
TEST(Damage, HostileBytesNeverCrash) {
  std::mt19937_64 rng(20240611);
  const fs::path p = temp_file();
  write_sample(p, {}, 60);
  const std::string valid = slurp(p);
  const fs::path q = temp_file("_hostile");
  const auto try_read = [&](const std::string& bytes) {
    spit(q, bytes);
    try {
      Reader reader(q.string());
      (void)reader.summary();
      reader.for_each_message([](const Message&) {});
      (void)reader.channel_id("/rtms/a");
    } catch (const std::runtime_error&) {
    } catch (const std::out_of_range&) {
    }
  };
  std::uniform_int_distribution<int> byte(0, 255);
  for (int i = 0; i < 300; ++i) {
    std::string junk(static_cast<std::size_t>(rng() % 4096), '\0');
    for (char& c : junk) c = static_cast<char>(byte(rng));
    try_read(junk);
    try_read(valid.substr(0, 8 + 9 + 4) + junk);
    std::string mutated = valid;
    for (int k = 0; k < 1 + i % 4; ++k) {
      mutated[rng() % mutated.size()] = static_cast<char>(byte(rng));
    }
    try_read(mutated);
  }
  EXPECT_EQ(expect_throw_message([&] {
              Reader(q.string() + ".missing");
            }).find(q.string() + ".missing: cannot open"),
            0U);
}

// Lengths chosen to overflow: a record claiming 2^64-1 bytes, a chunk claiming 1 TiB.
TEST(Damage, HugeClaimedLengthsAreRefusedNotAllocated) {
  const fs::path p = temp_file();
  std::string start = std::string("\x89MCAP0\r\n", 8);
  start += '\x01';
  start += std::string("\x08\0\0\0\0\0\0\0", 8);
  start += std::string(8, '\0');  // empty profile, empty library
  {
    std::string bytes = start + '\x06' + std::string(8, '\xff');
    spit(p, bytes);
    const std::string what = expect_throw_message([&] { read_all(p); });
    EXPECT_NE(what.find("offset 25: record 0x6 of 18446744073709551615 bytes runs past"),
              std::string::npos)
        << what;
  }
  {
    std::string chunk;
    chunk += std::string(16, '\0');                                      // start, end times
    chunk += std::string("\0\0\0\0\0\x01\0\0", 8);                       // uncompressed: 1 TiB
    chunk += std::string(4, '\0');                                       // no CRC
    chunk += std::string("\x04\0\0\0zstd", 8);                           // compression
    chunk += std::string("\x04\0\0\0\0\0\0\0", 8) + "\x28\xb5\x2f\xfd";  // a zstd magic only
    std::string len(8, '\0');
    len[0] = static_cast<char>(chunk.size());
    spit(p, start + '\x06' + len + chunk);
    const std::string what = expect_throw_message([&] { read_all(p); });
    EXPECT_NE(what.find("offset 25: chunk: chunk claims 1099511627776 uncompressed bytes"),
              std::string::npos)
        << what;
  }
  {
    // A string length of 2^32-1 inside a header of 8 bytes.
    std::string bytes = std::string("\x89MCAP0\r\n", 8) + '\x01' +
                        std::string("\x08\0\0\0\0\0\0\0", 8) + std::string(4, '\xff') +
                        std::string(4, '\0');
    spit(p, bytes);
    const std::string what = expect_throw_message([&] { Reader r(p.string()); });
    EXPECT_NE(what.find("offset 21: header profile: needs 4294967295 bytes"), std::string::npos)
        << what;
  }
}

}  // namespace
}  // namespace rtms::mcap
