#include "rtms/net/text_codec.hpp"

#include <charconv>
#include <cmath>
#include <cstring>
#include <system_error>

#include "value_checks.hpp"

namespace rtms::net {

namespace {

bool is_blank(char c) noexcept { return c == ' ' || c == '\t'; }
bool is_terminator(char c) noexcept { return c == '\r' || c == '\n' || c == '\0'; }

/// Parses exactly N numbers separated by `sep` from [begin, end). kNone, kSyntax, or
/// kRange for a number beyond double's range (from_chars' result_out_of_range).
template <std::size_t N>
RejectReason parse_numbers(const char* begin, const char* end, char sep,
                           std::array<double, N>& out) noexcept {
  // Trailing terminators: a C sender may include the string's '\0' or a line end.
  while (end > begin && is_terminator(end[-1])) --end;
  const bool blank_sep = is_blank(sep);
  const char* p = begin;
  for (std::size_t i = 0; i < N; ++i) {
    while (p < end && is_blank(*p)) ++p;
    double v = 0.0;
    const auto [next, ec] = std::from_chars(p, end, v, std::chars_format::general);
    if (ec == std::errc::result_out_of_range) return RejectReason::kRange;
    if (ec != std::errc{} || next == p) return RejectReason::kSyntax;
    p = next;
    out[i] = v;
    const char* after_blanks = p;
    while (after_blanks < end && is_blank(*after_blanks)) ++after_blanks;
    if (i + 1 == N) {
      p = after_blanks;
      break;
    }
    if (blank_sep) {
      // A run of blanks is the separator; there must be at least one.
      if (after_blanks == p || after_blanks == end) return RejectReason::kSyntax;
      p = after_blanks;
    } else {
      if (after_blanks == end || *after_blanks != sep) return RejectReason::kSyntax;
      p = after_blanks + 1;
    }
  }
  return p == end ? RejectReason::kNone : RejectReason::kSyntax;
}

using checks::all_finite;
using checks::all_within;

template <std::size_t N>
std::size_t write_numbers(const std::array<double, N>& v, double scale, char sep,
                          std::span<char> out) noexcept {
  char* p = out.data();
  char* const end = out.data() + out.size();
  for (std::size_t i = 0; i < N; ++i) {
    if (i > 0) {
      if (p == end) return 0;
      *p++ = sep;
    }
    const auto [next, ec] = std::to_chars(p, end, v[i] * scale);
    if (ec != std::errc{}) return 0;
    p = next;
  }
  return static_cast<std::size_t>(p - out.data());
}

double angle_scale_to_text(AngleUnit unit) noexcept {
  return unit == AngleUnit::kDeg ? kRadToDeg : 1.0;
}

}  // namespace

std::vector<std::string> validate(const TextCodecConfig& config) {
  std::vector<std::string> problems;
  const char c = config.separator;
  const auto u = static_cast<unsigned char>(c);
  const bool printable = u >= 0x20 && u < 0x7f;
  const bool in_numbers = (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') ||
                          (c >= 'A' && c <= 'Z') || c == '.' || c == '+' || c == '-';
  if (!(printable || c == '\t') || in_numbers) {
    problems.push_back(
        "text.separator must be one printable character that cannot appear in a number "
        "(not a digit, letter, '.', '+' or '-'), e.g. ',' or ' ', got code " +
        std::to_string(static_cast<int>(u)));
  }
  if (config.angle_unit != AngleUnit::kRad && config.angle_unit != AngleUnit::kDeg) {
    problems.push_back("text.angle_unit must be deg or rad");
  }
  return problems;
}

std::size_t encode_text(const TextCodecConfig& config, const MasterSample& msg,
                        std::span<char> out) noexcept {
  return write_numbers(msg.joint_rad, angle_scale_to_text(config.angle_unit), config.separator,
                       out);
}

std::size_t encode_text(const TextCodecConfig& config, const SlaveFeedback& msg,
                        std::span<char> out) noexcept {
  return write_numbers(msg.force_n, 1.0, config.separator, out);
}

RejectReason decode_text(const TextCodecConfig& config, std::span<const std::uint8_t> in,
                         MasterSample& msg) noexcept {
  if (in.empty() || in.size() > kMaxTextBytes) return RejectReason::kSize;
  const char* text = reinterpret_cast<const char*>(in.data());
  std::array<double, kMasterJoints> v{};
  const RejectReason r = parse_numbers(text, text + in.size(), config.separator, v);
  if (r != RejectReason::kNone) return r;
  if (!all_finite(v)) return RejectReason::kNonFinite;
  if (config.angle_unit == AngleUnit::kDeg) {
    for (double& x : v) x *= kDegToRad;
  }
  if (!all_within(v, kMaxMasterJointAbsRad)) return RejectReason::kRange;
  msg = MasterSample{};
  msg.joint_rad = v;
  return RejectReason::kNone;
}

RejectReason decode_text(const TextCodecConfig& config, std::span<const std::uint8_t> in,
                         SlaveFeedback& msg) noexcept {
  if (in.empty() || in.size() > kMaxTextBytes) return RejectReason::kSize;
  const char* text = reinterpret_cast<const char*>(in.data());
  std::array<double, kForceAxes> v{};
  const RejectReason r = parse_numbers(text, text + in.size(), config.separator, v);
  if (r != RejectReason::kNone) return r;
  if (!all_finite(v)) return RejectReason::kNonFinite;
  if (!all_within(v, kMaxForceAbsN)) return RejectReason::kRange;
  msg = SlaveFeedback{};
  msg.force_n = v;
  return RejectReason::kNone;
}

}  // namespace rtms::net
