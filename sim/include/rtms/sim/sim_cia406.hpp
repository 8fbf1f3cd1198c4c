#pragma once
// A simulated CiA 406 absolute encoder (sim_node.hpp): position value 0x6004 latched at
// SYNC from a source function, alarms 0x6503 with EMCY, warnings 0x6505.
//
// Like the drive, its identity can be another device's, and it can refuse remapping (a
// fixed mapping) or mapping its alarms (set_unmappable).
//
// The position wraps at the total measuring range 0x6002 (0: the full 32 bits), as a
// multi-turn counter does; set it (set()) to model an encoder of 2^20 counts in all.
//
// As encoders ship: TPDO2 (the position) valid on every SYNC, as BEI's does, and the
// cyclic timer 0x6200 at 10 ms, which sends TPDO1 on a timer of its own too while
// operational — both until the master switches them off (timer_tpdos_sent counts the
// timer's).
//
// Built from an encoder's EDS (the constructor that takes one; sim_node.hpp says what the
// dictionary then is), its source gives the shaft's position in revolutions and the
// encoder counts it as its operating parameters 0x6000 say: bit 2 (scaling) set, 0x6001
// units per revolution over the range 0x6002; clear, its native resolution 0x6501 over
// 0x6501 · 0x6502 (0x6502 = 0: the full 32 bits); bit 0 (code sequence) set counts down
// as the shaft turns up. An encoder without 0x6000 scales when it has 0x6001 (and a
// resolution of 0 falls back to 0x6001). What the file leaves out stays out: without
// 0x6200 no cyclic timer, without 0x1017 no heartbeat (then only node guarding, 0x100C/
// 0x100D, if the file has them), without TPDO2 no TPDO2.
//
// Built without an EDS it has the same objects a CiA 406 encoder's start-up uses: 0x6000
// = scaling on, counting up (0x0004), 0x6001 = 0x6501 = 2^18 steps, 0x6502 = 2^14 turns
// and 0x6002 = 0 (the full 32 bits = 0x6501 · 0x6502), so scaling on and off count alike
// until 0x6001 or 0x6002 is written; its source gives the counts, and bit 0 of 0x6000
// reverses them within the range, as from an EDS.
//
// What a real encoder does that this one does not: 0x6001/0x6002 acting on the value when
// built without an EDS (the source gives counts at the rate it likes; 0x6001 is stored and
// reported), preset values (0x6003, stored only), speed and cam objects, 0x6000's
// commissioning diagnostics (bit 1) and measuring-direction bits, and read noise.

#include <functional>
#include <initializer_list>

#include "rtms/drivers/canopen/cia406.hpp"
#include "rtms/sim/sim_node.hpp"

namespace rtms::drivers::canopen {

/// A CiA 406 absolute encoder: its position comes from a source function (the drive's
/// plant, in the rig) and is latched at SYNC.
class SimCia406Encoder final : public SimCanopenNode {
 public:
  SimCia406Encoder(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node,
                   std::function<std::uint32_t()> source);
  /// The encoder with the dictionary of `eds`; `turns` gives the shaft's position in
  /// revolutions (see above). Set-up.
  SimCia406Encoder(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node,
                   std::function<double()> turns, const EdsDevice& eds);
  void set_source(std::function<std::uint32_t()> source) { source_ = std::move(source); }
  /// What an encoder built from an EDS reports at `turns` revolutions, by 0x6000 (above).
  [[nodiscard]] std::uint32_t counts_at(double turns) const;
  /// Alarm bits (0x6503); with `emcy`, announced by an EMCY (cleared: its error reset).
  void set_alarms(std::uint16_t bits, bool emcy = true);
  void set_warnings(std::uint16_t bits) { set(canopen::od406::kWarnings, 0, bits); }
  /// An error EMCY (the generic bit set; code 0: the error reset, register 0).
  void send_emcy_code(std::uint16_t code) { send_emcy(code, code == 0 ? 0 : 1); }
  /// A warning EMCY: register 0, or only non-generic bits (or the generic bit, for an
  /// encoder that sets it for warnings too); the encoder goes on as it is.
  void send_warning_emcy(std::uint16_t code, std::uint8_t error_register = 0) {
    send_emcy(code, error_register);
  }
  /// Any EMCY, e.g. an error reset that leaves other errors active (register 0x01).
  void send_emcy_frame(std::uint16_t code, std::uint8_t error_register) {
    send_emcy(code, error_register);
  }
  /// The encoder refuses remapping and sends this mapping (e.g. {0x60040020}).
  void set_fixed_mapping(std::initializer_list<std::uint32_t> tpdo_words);
  void set_device_type(std::uint32_t v) { define(0x1000, 0, v, 4, false); }
  /// TPDO1s the cyclic timer 0x6200 sent.
  [[nodiscard]] std::uint64_t timer_tpdos_sent() const noexcept { return timer_tpdos_; }

 protected:
  void on_sync(std::int64_t now_ns) override;
  void on_step(std::int64_t now_ns) override;
  [[nodiscard]] std::int64_t wake_hint_ns() const noexcept override;

 private:
  /// The cyclic timer's period (0: off, or not operational).
  [[nodiscard]] std::int64_t timer_ns() const;

  std::function<std::uint32_t()> source_;
  std::function<double()> turns_;
  std::int64_t next_timer_ns_ = -1;  // −1: the timer is not running
  std::uint64_t timer_tpdos_ = 0;
};

}  // namespace rtms::drivers::canopen
