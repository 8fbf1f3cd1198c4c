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
// What a real encoder does that this one does not: 0x6001 acting on the value (the
// source gives counts at the rate it likes; 0x6001 is stored and reported), preset
// values (0x6003), speed and cam objects, and read noise.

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
  void set_source(std::function<std::uint32_t()> source) { source_ = std::move(source); }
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
  std::int64_t next_timer_ns_ = -1;  // −1: the timer is not running
  std::uint64_t timer_tpdos_ = 0;
};

}  // namespace rtms::drivers::canopen
