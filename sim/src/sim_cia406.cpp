#include "rtms/sim/sim_cia406.hpp"

#include <cmath>
#include <limits>

namespace rtms::drivers::canopen {

using namespace canopen;

SimCia406Encoder::SimCia406Encoder(can::Transport& endpoint, const rt::Clock& clock,
                                   std::uint8_t node, std::function<std::uint32_t()> source)
    : SimCanopenNode(endpoint, clock, node), source_(std::move(source)) {
  define_device(406, "rtms simulated CiA 406 absolute encoder");
  // Operating parameters: counting clockwise, scaling on (0x6001/0x6002's units); the
  // native resolution 2^18 steps over 2^14 turns, the full 32 bits as 0x6002 says.
  define(od406::kOperatingParameters, 0, od406::kScalingBit, 2);
  define(od406::kSingleturnResolution, 0, 262144, 4, false);
  define(od406::kRevolutions, 0, 16384, 2, false);
  define(od406::kMeasuringUnitsPerRevolution, 0, 262144, 4);
  // 0 stands for the full 32 bits (the value cannot hold 2^32).
  define(od406::kTotalMeasuringRange, 0, 0, 4);
  define(od406::kPositionValue, 0, 0, 4, false);
  define(od406::kAlarms, 0, 0, 2, false);
  define(od406::kWarnings, 0, 0, 2, false);
  define(0x1A00, 0, 1, 1);
  define(0x1A00, 1, 0x6004'0020, 4);
  define(od406::kCyclicTimer, 0, 10, 2);
  define(0x1801, 1, cob::kTpdo2 + node, 4);
  define(0x1801, 2, 1, 1);
  define(0x1A01, 0, 1, 1);
  define(0x1A01, 1, 0x6004'0020, 4);
}

SimCia406Encoder::SimCia406Encoder(can::Transport& endpoint, const rt::Clock& clock,
                                   std::uint8_t node, std::function<double()> turns,
                                   const EdsDevice& eds)
    : SimCia406Encoder(endpoint, clock, node, std::function<std::uint32_t()>{}) {
  turns_ = std::move(turns);
  load_dictionary(eds);
}

std::uint32_t SimCia406Encoder::counts_at(double turns) const {
  using od406::kOperatingParameters, od406::kSingleturnResolution, od406::kRevolutions;
  const std::uint32_t op = get(kOperatingParameters, 0);
  const bool scaling = has(kOperatingParameters, 0) ? (op & od406::kScalingBit) != 0
                                                    : has(od406::kMeasuringUnitsPerRevolution, 0);
  double per_rev = 0.0;
  double range = 0.0;  // 0: the full 32 bits
  if (scaling || !has(kSingleturnResolution, 0) || get(kSingleturnResolution, 0) == 0) {
    per_rev = get(od406::kMeasuringUnitsPerRevolution, 0);
    range = get(od406::kTotalMeasuringRange, 0);
  } else {
    per_rev = get(kSingleturnResolution, 0);
    range = per_rev * get(kRevolutions, 0);
  }
  constexpr double kTwoPow32 = 4294967296.0;
  if (range <= 0.0 || range > kTwoPow32) range = kTwoPow32;
  const double direction = (op & od406::kCodeSequenceBit) != 0 ? -1.0 : 1.0;
  double c = std::fmod(std::round(direction * turns * per_rev), range);
  if (c < 0) c += range;
  return static_cast<std::uint32_t>(c);
}

std::int64_t SimCia406Encoder::timer_ns() const {
  if (nmt_state() != NmtState::kOperational || !tpdo1_valid()) return 0;
  return static_cast<std::int64_t>(get(od406::kCyclicTimer, 0)) * rt::kNsPerMs;
}

void SimCia406Encoder::on_step(std::int64_t now_ns) {
  const std::int64_t period = timer_ns();
  if (period == 0) {
    next_timer_ns_ = -1;
    return;
  }
  if (next_timer_ns_ < 0) next_timer_ns_ = now_ns + period;
  if (now_ns < next_timer_ns_) return;
  ++timer_tpdos_;
  send(build_tpdo1());
  next_timer_ns_ = now_ns + period;
}

std::int64_t SimCia406Encoder::wake_hint_ns() const noexcept {
  return next_timer_ns_ >= 0 ? next_timer_ns_ : std::numeric_limits<std::int64_t>::max();
}

void SimCia406Encoder::set_fixed_mapping(std::initializer_list<std::uint32_t> tpdo_words) {
  define(0x1A00, 0, static_cast<std::uint32_t>(tpdo_words.size()), 1, false);
  std::uint8_t sub = 1;
  for (const std::uint32_t w : tpdo_words) define(0x1A00, sub++, w, 4, false);
  for (; sub <= 8; ++sub) define(0x1A00, sub, 0, 4, false);
}

void SimCia406Encoder::set_alarms(std::uint16_t bits, bool emcy) {
  set(od406::kAlarms, 0, bits);
  if (emcy) send_emcy(bits != 0 ? 0x5000 : emcy::kNoError, bits != 0 ? 0x01 : 0x00);
}

void SimCia406Encoder::on_sync(std::int64_t) {
  if (turns_) {
    set(od406::kPositionValue, 0, counts_at(turns_()));
    return;
  }
  if (!source_) return;
  // The encoder's counter wraps at its total measuring range; the code sequence set
  // counts the other way round within it, as counts_at does.
  const std::uint64_t range = get(od406::kTotalMeasuringRange, 0) == 0
                                  ? std::uint64_t{1} << 32
                                  : get(od406::kTotalMeasuringRange, 0);
  std::uint64_t v = source_() % range;
  if ((get(od406::kOperatingParameters, 0) & od406::kCodeSequenceBit) != 0 && v != 0) v = range - v;
  set(od406::kPositionValue, 0, static_cast<std::uint32_t>(v));
}

}  // namespace rtms::drivers::canopen
