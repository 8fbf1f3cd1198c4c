#include "compression.hpp"

#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <memory>
#include <stdexcept>

#include "wire.hpp"

namespace rtms::mcap::detail {
namespace {

// First output buffer when decompressing: the usual ratio of telemetry JSON, so most chunks
// decompress without growing the buffer, but never more than the chunk claims.
constexpr std::size_t kInitialOutputPerInputByte = 8;
constexpr std::size_t kMinInitialOutputBytes = 64 * 1024;

std::string zstd_compress(std::string_view in) {
  std::string out(ZSTD_compressBound(in.size()), '\0');
  const std::size_t n =
      ZSTD_compress(out.data(), out.size(), in.data(), in.size(), ZSTD_CLEVEL_DEFAULT);
  if (ZSTD_isError(n) != 0) {
    throw std::runtime_error(std::string("zstd compression failed: ") + ZSTD_getErrorName(n));
  }
  out.resize(n);
  return out;
}

std::string lz4_compress(std::string_view in) {
  std::string out(LZ4F_compressFrameBound(in.size(), nullptr), '\0');
  const std::size_t n = LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), nullptr);
  if (LZ4F_isError(n) != 0) {
    throw std::runtime_error(std::string("lz4 compression failed: ") + LZ4F_getErrorName(n));
  }
  out.resize(n);
  return out;
}

// Grows `out` (never past `limit`) when the decompressor has filled it.
void grow(std::string& out, std::size_t limit) {
  out.resize(std::min(limit, std::max(out.size() * 2, kMinInitialOutputBytes)));
}

// One step of a streaming decompressor: consumes from in[*in_pos], writes to out[*out_pos],
// returns 0 once a frame is complete or a positive hint if it needs more input; throws on
// corrupt data.
template <typename Step>
std::string decompress_stream(std::string_view name, std::string_view in,
                              std::uint64_t uncompressed_size, Step step) {
  // One byte past the claimed size, so output beyond the claim is seen, not cut off.
  const std::size_t limit = static_cast<std::size_t>(uncompressed_size) + 1;
  std::string out;
  out.resize(
      std::min(limit, std::max(kMinInitialOutputBytes, in.size() * kInitialOutputPerInputByte)));
  std::size_t in_pos = 0;
  std::size_t out_pos = 0;
  for (;;) {
    const std::size_t in_before = in_pos;
    const std::size_t out_before = out_pos;
    const std::size_t hint = step(in, in_pos, out, out_pos);
    if (out_pos > uncompressed_size) {
      throw std::runtime_error(std::string(name) + " data decompresses to more than the " +
                               std::to_string(uncompressed_size) + " bytes the chunk claims");
    }
    if (hint == 0 && in_pos == in.size()) {
      break;
    }
    if (out_pos == out.size()) {
      grow(out, limit);
      continue;
    }
    if (in_pos == in.size()) {
      throw std::runtime_error(std::string(name) + " data ends inside a frame");
    }
    if (in_pos == in_before && out_pos == out_before) {
      throw std::runtime_error(std::string(name) + " decompression makes no progress");
    }
  }
  if (out_pos != uncompressed_size) {
    throw std::runtime_error(std::string(name) + " data decompresses to " +
                             std::to_string(out_pos) + " bytes, the chunk claims " +
                             std::to_string(uncompressed_size));
  }
  out.resize(out_pos);
  return out;
}

std::string zstd_decompress(std::string_view in, std::uint64_t uncompressed_size) {
  std::unique_ptr<ZSTD_DStream, decltype(&ZSTD_freeDStream)> stream(ZSTD_createDStream(),
                                                                    &ZSTD_freeDStream);
  if (!stream) {
    throw std::runtime_error("zstd: cannot create a decompression stream");
  }
  return decompress_stream(
      "zstd", in, uncompressed_size,
      [&](std::string_view src, std::size_t& src_pos, std::string& dst,
          std::size_t& dst_pos) -> std::size_t {
        ZSTD_inBuffer ib{src.data(), src.size(), src_pos};
        ZSTD_outBuffer ob{dst.data(), dst.size(), dst_pos};
        const std::size_t r = ZSTD_decompressStream(stream.get(), &ob, &ib);
        if (ZSTD_isError(r) != 0) {
          throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(r));
        }
        src_pos = ib.pos;
        dst_pos = ob.pos;
        return r;
      });
}

std::string lz4_decompress(std::string_view in, std::uint64_t uncompressed_size) {
  LZ4F_dctx* raw = nullptr;
  const std::size_t created = LZ4F_createDecompressionContext(&raw, LZ4F_VERSION);
  std::unique_ptr<LZ4F_dctx, decltype(&LZ4F_freeDecompressionContext)> ctx(
      raw, &LZ4F_freeDecompressionContext);
  if (LZ4F_isError(created) != 0) {
    throw std::runtime_error(std::string("lz4: ") + LZ4F_getErrorName(created));
  }
  return decompress_stream(
      "lz4", in, uncompressed_size,
      [&](std::string_view src, std::size_t& src_pos, std::string& dst,
          std::size_t& dst_pos) -> std::size_t {
        std::size_t dst_n = dst.size() - dst_pos;
        std::size_t src_n = src.size() - src_pos;
        const std::size_t r = LZ4F_decompress(ctx.get(), dst.data() + dst_pos, &dst_n,
                                              src.data() + src_pos, &src_n, nullptr);
        if (LZ4F_isError(r) != 0) {
          throw std::runtime_error(std::string("lz4: ") + LZ4F_getErrorName(r));
        }
        src_pos += src_n;
        dst_pos += dst_n;
        return r;
      });
}

}  // namespace

std::string compress(Compression compression, std::string_view records) {
  switch (compression) {
    case Compression::kZstd:
      return zstd_compress(records);
    case Compression::kLz4:
      return lz4_compress(records);
    case Compression::kNone:
      break;
  }
  return std::string(records);
}

std::string decompress(std::string_view compression, std::string_view records,
                       std::uint64_t uncompressed_size) {
  if (uncompressed_size > kMaxChunkUncompressedBytes) {
    throw std::runtime_error("chunk claims " + std::to_string(uncompressed_size) +
                             " uncompressed bytes, more than the " +
                             std::to_string(kMaxChunkUncompressedBytes) + " this reader accepts");
  }
  if (compression == wire::kCompressionNone) {
    if (records.size() != uncompressed_size) {
      throw std::runtime_error("uncompressed chunk holds " + std::to_string(records.size()) +
                               " bytes, it claims " + std::to_string(uncompressed_size));
    }
    return std::string(records);
  }
  if (compression == wire::kCompressionZstd) {
    return zstd_decompress(records, uncompressed_size);
  }
  if (compression == wire::kCompressionLz4) {
    return lz4_decompress(records, uncompressed_size);
  }
  throw std::runtime_error("unknown chunk compression '" + std::string(compression) +
                           "' (this reader knows '', 'zstd' and 'lz4')");
}

}  // namespace rtms::mcap::detail
