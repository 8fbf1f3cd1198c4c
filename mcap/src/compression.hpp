#pragma once
// Chunk compression behind the public headers, so they need neither zstd nor lz4.

#include <cstdint>
#include <string>
#include <string_view>

#include "rtms/mcap/writer.hpp"

namespace rtms::mcap::detail {

// Compresses a chunk's records: a zstd frame, or an lz4 *frame* (the spec's "lz4" is the
// frame format, not the raw block format). Throws std::runtime_error if the library fails.
std::string compress(Compression compression, std::string_view records);

// Largest uncompressed chunk the reader accepts, 1 GiB. Writers close chunks at a few MiB
// (ours at 1 MiB by default); the bound keeps a hostile file from decompressing without end.
inline constexpr std::uint64_t kMaxChunkUncompressedBytes = std::uint64_t{1} << 30;

// Decompresses a chunk's records, which must come out exactly `uncompressed_size` bytes
// long. The output grows with what the data really holds, so a size claimed in a hostile file
// reserves nothing. Throws std::runtime_error with the reason (no file or offset: the caller
// knows those).
std::string decompress(std::string_view compression, std::string_view records,
                       std::uint64_t uncompressed_size);

}  // namespace rtms::mcap::detail
