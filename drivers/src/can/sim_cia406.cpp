#include "rtms/drivers/can/sim_cia406.hpp"

namespace rtms::drivers::canopen {

using namespace canopen;

SimCia406Encoder::SimCia406Encoder(can::Transport& endpoint, const rt::Clock& clock,
                                   std::uint8_t node, std::function<std::uint32_t()> source)
    : SimCanopenNode(endpoint, clock, node), source_(std::move(source)) {
  define(0x1000, 0, 0x0002'0196, 4, false);  // CiA 406 encoder
  define(od406::kMeasuringUnitsPerRevolution, 0, 262144, 4);
  define(od406::kPositionValue, 0, 0, 4, false);
  define(od406::kAlarms, 0, 0, 2, false);
  define(od406::kWarnings, 0, 0, 2, false);
  define(0x1A00, 0, 1, 1);
  define(0x1A00, 1, 0x6004'0020, 4);
}

void SimCia406Encoder::set_alarms(std::uint16_t bits, bool emcy) {
  set(od406::kAlarms, 0, bits);
  if (emcy) send_emcy(bits != 0 ? 0x5000 : emcy::kNoError, bits != 0 ? 0x01 : 0x00);
}

void SimCia406Encoder::on_sync(std::int64_t) {
  if (source_) set(od406::kPositionValue, 0, source_());
}

}  // namespace rtms::drivers::canopen
