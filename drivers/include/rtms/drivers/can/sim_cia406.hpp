#pragma once
// A simulated CiA 406 absolute encoder (sim_node.hpp): position value 0x6004 latched at
// SYNC from a source function, alarms 0x6503 with EMCY, warnings 0x6505.
//
// What a real encoder does that this one does not: multi-turn overflow of its own
// counter (the source gives the value), the scaling objects 0x6001/0x6002 acting on the
// value (they are stored, not applied), speed and cam objects, and read noise.

#include <functional>

#include "rtms/drivers/can/cia406.hpp"
#include "rtms/drivers/can/sim_node.hpp"

namespace rtms::drivers::canopen {

/// A CiA 406 absolute encoder: its position comes from a source function (the drive's
/// plant, in the rig) and is latched at SYNC.
class SimCia406Encoder final : public SimCanopenNode {
 public:
  SimCia406Encoder(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node,
                   std::function<std::uint32_t()> source);
  void set_source(std::function<std::uint32_t()> source) { source_ = std::move(source); }
  /// Alarm bits (0x6503); with `emcy`, announced by an EMCY (cleared: its error reset).
  void set_alarms(std::uint16_t bits, bool emcy = true);
  void set_warnings(std::uint16_t bits) { set(canopen::od406::kWarnings, 0, bits); }
  void send_emcy_code(std::uint16_t code) { send_emcy(code, code == 0 ? 0 : 1); }

 protected:
  void on_sync(std::int64_t now_ns) override;

 private:
  std::function<std::uint32_t()> source_;
};

}  // namespace rtms::drivers::canopen
