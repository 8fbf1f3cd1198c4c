#pragma once
// Test-only CiA 406 absolute encoder on the in-process bus: position value 0x6004
// latched at SYNC from a source function, alarms 0x6503 with EMCY, warnings 0x6505.

#include <functional>

#include "fake_canopen_node.hpp"
#include "rtms/drivers/can/cia406.hpp"

namespace rtms::drivers::testing {

/// A CiA 406 absolute encoder: its position comes from a source function (the drive's
/// plant, in the rig) and is latched at SYNC.
class FakeCia406Encoder final : public FakeCanopenNode {
 public:
  FakeCia406Encoder(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node,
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

}  // namespace rtms::drivers::testing
