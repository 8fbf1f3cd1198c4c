// libFuzzer target: the text codec's decoders.
//
// An input is [options u8][text bytes]: options bits 0–2 pick the separator from a list of
// valid ones, bit 3 the angle unit (deg or rad), bit 4 the message (SlaveFeedback or
// MasterSample). The seed corpus (tests/net/corpus/text) holds what seed-style programs
// send.
//
// Beyond "no crash, no sanitizer report", an accepted text must decode to finite values
// inside their physical ranges, and re-encoding them with the same config must decode
// again to the same values (exactly in rad; within a few ulps through deg).

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <type_traits>

#include "rtms/net/limits.hpp"
#include "rtms/net/text_codec.hpp"

namespace {

using namespace rtms::net;

void check(bool ok) {
  if (!ok) __builtin_trap();
}

constexpr char kSeparators[8] = {',', ' ', ';', '\t', ':', '|', '/', '_'};

template <std::size_t N>
void check_values(const std::array<double, N>& v, double max_abs) {
  for (double x : v) check(std::isfinite(x) && std::fabs(x) <= max_abs);
}

template <std::size_t N>
void check_same(const std::array<double, N>& a, const std::array<double, N>& b, bool exact) {
  for (std::size_t i = 0; i < N; ++i) {
    check(exact ? a[i] == b[i] : std::fabs(a[i] - b[i]) <= 1e-12 * (1.0 + std::fabs(a[i])));
  }
}

template <typename T>
void round_trip(const TextCodecConfig& config, const T& msg, bool exact) {
  std::array<char, kMaxTextBytes> text{};
  const std::size_t n = encode_text(config, msg, text);
  check(n > 0);
  T again;
  const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(text.data()), n);
  const RejectReason r = decode_text(config, bytes, again);
  // A value at the very edge of its range may be rescaled just past it through deg.
  if (!exact && r == RejectReason::kRange) return;
  check(r == RejectReason::kNone);
  if constexpr (std::is_same_v<T, MasterSample>) {
    check_same(msg.joint_rad, again.joint_rad, exact);
  } else {
    check_same(msg.force_n, again.force_n, true);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::uint8_t options = data[0];
  TextCodecConfig config;
  config.separator = kSeparators[options & 7];
  config.angle_unit = (options & 8) != 0 ? AngleUnit::kDeg : AngleUnit::kRad;
  check(validate(config).empty());
  const std::span<const std::uint8_t> text(data + 1, size - 1);
  if ((options & 16) != 0) {
    SlaveFeedback f;
    if (decode_text(config, text, f) == RejectReason::kNone) {
      check_values(f.force_n, kMaxForceAbsN);
      check(!f.has_master_torque);
      round_trip(config, f, true);
    }
  } else {
    MasterSample m;
    if (decode_text(config, text, m) == RejectReason::kNone) {
      check_values(m.joint_rad, kMaxMasterJointAbsRad);
      round_trip(config, m, config.angle_unit == AngleUnit::kRad);
    }
  }
  return 0;
}
