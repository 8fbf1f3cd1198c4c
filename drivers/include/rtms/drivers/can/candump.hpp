#pragma once
// candump log files (can-utils' `candump -l` format), read and written:
//
//   (1436509052.249713) can0 123#DEADBEEF        standard data frame
//   (1436509052.249713) can0 12345678#00         extended (8 hex digits)
//   (1436509052.249713) can0 123#R  /  123#R5    remote request (length 0 / 5)
//   (1436509052.249713) can0 123##1DEADBEEF      CAN FD; the digit after ## is the flag
//                                                nibble (1 BRS, 2 ESI, 4 FDF)
//   (1436509052.249713) can0 20000040#0000000000000000   error frame (CAN_ERR_FLAG set)
//   (1436509052.249713) can0 123#1122334455667788_C      8 bytes sent with DLC 12
//
// Data bytes may be separated by '.', as can-utils accepts. The reader takes timestamps
// with 6 (µs) or 9 (ns) decimals; the writer writes 6, because Debian 12's canplayer
// (can-utils 2020.11) reads the fraction as microseconds. An optional trailing " R" or
// " T" (receive / transmit, newer can-utils) is kept; blank lines and lines starting
// with '#' are skipped. Malformed input is rejected with its line and column.
//
// Reading and the std::string formatters are set-up or non-rt code; format_frame() into
// a caller's buffer allocates nothing, for a recorder's writer thread.

#include <cstdint>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "rtms/drivers/can/frame.hpp"

namespace rtms::drivers::can {

/// A malformed candump line. what() is "source:line:column: message".
class CandumpError : public std::runtime_error {
 public:
  CandumpError(const std::string& source, std::size_t line, std::size_t column,
               const std::string& message);
  [[nodiscard]] std::size_t line() const noexcept { return line_; }
  [[nodiscard]] std::size_t column() const noexcept { return column_; }

 private:
  std::size_t line_;
  std::size_t column_;
};

enum class Direction : std::uint8_t { kUnknown, kReceived, kTransmitted };

struct LogRecord {
  std::int64_t t_ns = 0;  ///< the log's time axis (candump: wall clock; rtms: monotonic)
  std::string interface;
  CanFrame frame;
  Direction direction = Direction::kUnknown;
};

/// Parses one line. Throws CandumpError naming `source`, `line_no` and the column.
LogRecord parse_candump_line(std::string_view text, const std::string& source, std::size_t line_no);
/// Every record of a log, in file order.
std::vector<LogRecord> read_candump(std::istream& in, const std::string& source);
/// Throws std::runtime_error if the file cannot be opened.
std::vector<LogRecord> read_candump_file(const std::string& path);

/// Longest frame text: 8-digit id, "##", flag nibble, 64 bytes as hex.
inline constexpr std::size_t kMaxFrameText = 8 + 2 + 1 + 2 * kMaxFdLen;
/// Writes the frame part ("123#DEADBEEF") into `buf` (at least kMaxFrameText + 1
/// bytes, NUL-terminated) and returns its length. rt-safe.
std::size_t format_frame(const CanFrame& f, char* buf) noexcept;
std::string format_frame(const CanFrame& f);
/// "(1436509052.249713) can0 123#DEADBEEF" (no newline); the time truncated to µs.
std::string format_candump_line(std::int64_t t_ns, std::string_view interface, const CanFrame& f);

/// Appends lines to a stream.
class CandumpWriter {
 public:
  CandumpWriter(std::ostream& out, std::string interface)
      : out_(out), interface_(std::move(interface)) {}
  void write(std::int64_t t_ns, const CanFrame& f);
  [[nodiscard]] std::uint64_t lines() const noexcept { return lines_; }

 private:
  std::ostream& out_;
  std::string interface_;
  std::uint64_t lines_ = 0;
};

}  // namespace rtms::drivers::can
