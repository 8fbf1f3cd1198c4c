#pragma once
// A simulated CiA 402 drive (sim_node.hpp): the drive state machine on the controlwords
// CiA 402 Table 28 defines, cyclic synchronous torque (mode 10) into a load — a one-mass
// plant of its own (the tests), or a DriveLoad (the virtual rig: one joint of the MuJoCo
// arm) — and fault injection (faults with and without EMCY, a drive that stays in fault
// or clears itself, a refused mode, an ignored controlword, warnings by EMCY, a drive in
// operation enabled that ignores the command value or starts following late).
//
// Statusword bit 12 ("drive follows the command value") is set while the drive applies
// the target torque: operation enabled in mode 10.
//
// Its identity (0x1000, 0x1018, 0x1008–0x100A) and rated torque (0x6076) can be set to
// another device's, and it can refuse what real drives refuse: RTR on its TPDO (bit 30,
// 0x06090030), remapping (a fixed mapping, 0x06010002), 0x60C2 or any object
// (abort_sdo_on).
//
// The quick stop (controlword quick stop in operation enabled) acts by 0x605A: 0 coasts
// (torque off at once, the holding brake closes); 1–8 ramp the speed down by the quick-stop
// deceleration 0x6085 (counts/s², the drive's position units; it ships at its maximum,
// which ends the ramp at once and leaves only the torque limit 0x6072) through a speed
// loop of its own (a P loop, Plant::speed_gain_nms, untuned for the load: gravity drags
// it; a PI loop with Plant::speed_integral_s, a drive tuned for it, whose integral starts
// at the torque the drive was making), then 1–4 disable (switch on
// disabled, the brake closes) and 5–8 stay in quick stop active holding zero speed, with statusword
// bit 10 (target reached) once the ramp is over and the motor is within
// Plant::standstill_window_rad_s; other values coast. 0x60FE:1 bit 0 ("set brake") under the bit
// mask 0x60FE:2 bit 0 closes the load's brake while the power stage stays on and its torque keeps
// acting (DriveLoad::command). A drive whose profile computes no ramps in cyclic torque mode
// (set_ramps_in_torque_mode(false): Nanotec's manuals say that in this mode the drive "no longer
// calculates any ramps, but rather only follows the presets") removes the torque at once on a quick
// stop, whatever 0x605A says.
//
// A communication error — the master's heartbeat gone for 0x1016's time, or no RPDO for
// 0x1400:05's — sends the EMCY (0x8130, 0x8250) and acts by 0x6007 as drives ship it (1,
// fault) unless the master writes it: 0 no action (the last torque stays on), 1 fault,
// 2 disable voltage (torque off, the brake closes), 3 quick stop by 0x605A; a vendor's
// negative code acts as 1. The heartbeat's also takes the node to 0x1029:1's NMT state
// (sim_node.hpp). 0x605B and 0x605C are stored. The drive ships RPDO2 and TPDO2 valid
// (TPDO2 = statusword and position on every SYNC, as Elmo's do) until the master switches
// them off. A drive without 0x1400:05 (Elmo, Kollmorgen AKD2G, Trinamic) is
// abort_sdo_on(0x1400, 5, 0x06090011) and define(0x1400, 5, 0, 2) (no deadline).
//
// Built from a drive's EDS (the constructor that takes one; sim_node.hpp says what the
// dictionary then is), it has the vendor's objects and only those, and the model acts on
// what the file gives it:
// - the modes of 0x6502 (bit m−1 for mode m): a write of another mode to 0x6060 is
//   refused with 0x06090030 and 0x6061 keeps showing the mode it had (a drive without
//   0x6502 takes any). Profile torque (4) follows the target torque as cyclic synchronous
//   torque does — applied at the SYNC after the synchronous RPDO brought it — where a real
//   drive in profile torque ramps to it by the torque slope 0x6087 (not modelled);
// - 0x6071/0x6077 of 16 or 32 bits, as the file types them (the torque in ‰ either way);
// - 0x6076 as the file ships it (Elmo's 0: it stays 0 until the master writes it; the
//   plant's torque per ‰ is Plant::rated_torque_nm whatever 0x6076 says);
// - 0x60C2's ranges, 0x1400:05, 0x60FE, 0x6007, 0x605A, 0x6085, 0x6072 only if the file has
//   them: without 0x6007 a communication error faults the drive (the common factory
//   reaction), without 0x605A the quick stop coasts, without 0x6085 it ramps at once,
//   without 0x6072 the torque has no limit but the 16 bits of ‰ (a drive's own limit);
// Entries the file gives no value (Elmo's 0x6502, Copley's 0x6041) keep the model's value,
// or 0; what a given device reports there is set_default()'s (the virtual rig's overrides).
//
// What a real drive does that this one does not: the current loop and its bandwidth
// (the torque it is told is the torque it makes, up to 0x6072), the fault-reaction ramp
// (immediate: 0x605E, 0x6087 and 0x6080 are stored, not acted on), the slow-down ramp
// 0x6084 of options 1 and 5 and the current-limit stops of 3, 4, 7 and 8 (all ramp by
// 0x6085 here), a brake delay of its own (the brake is the load's: the arm's brakes are
// SimArm's; the drive only passes on 0x60FE's "set brake" with its power stage), following-error
// and motor-temperature monitoring, STO wiring, the other modes of operation, and the
// position it reports is the load's exact angle quantised to counts (no encoder noise,
// no interpolation delay).

#include <initializer_list>
#include <vector>

#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/sim/sim_node.hpp"

namespace rtms::drivers::canopen {

/// What a drive's power stage moves when it is not the drive's own one-mass plant.
class DriveLoad {
 public:
  /// At each SYNC: the motor torque (N·m) from now until the next SYNC, whether the
  /// power stage is on (operation enabled or quick stop active; off: the holding brake
  /// closes), and whether the master commands the brake closed with it on (0x60FE).
  /// rt-safe.
  virtual void command(double motor_torque_nm, bool powered, bool brake_closed) noexcept = 0;
  /// The motor angle now (rad, motor side). rt-safe.
  [[nodiscard]] virtual double motor_angle_rad() const noexcept = 0;

 protected:
  ~DriveLoad() = default;
};

/// A CiA 402 drive in cyclic synchronous torque mode.
class SimCia402Drive final : public SimCanopenNode {
 public:
  struct Plant {
    double inertia_kgm2 = 2e-4;  ///< motor side
    double damping_nms = 1e-3;   ///< viscous, motor side
    double rated_torque_nm = 0.64;
    double counts_per_rev = 131072.0;
    /// The speed loop that runs the quick-stop ramp: N·m per rad/s, motor side, and its
    /// integral time (s; 0: a P loop, which gravity drags at tau / speed_gain_nms).
    double speed_gain_nms = 0.1;
    double speed_integral_s = 0.0;
    /// Quick stop active reports its standstill (statusword bit 10, target reached)
    /// once the ramp is over and the measured speed is within this window (rad/s, motor).
    double standstill_window_rad_s = 1.0;
  };
  /// The quick-stop deceleration, counts/s².
  static constexpr std::uint16_t kQuickStopDeceleration = od402::kQuickStopDeceleration;
  /// Digital outputs: sub 1 the outputs (bit 0: set brake), sub 2 the bit mask (bit 0
  /// must be set for sub 1's bit 0 to act).
  static constexpr std::uint16_t kDigitalOutputs = od402::kDigitalOutputs;
  /// The drive's own cycle: a quick stop goes on at this tick once no SYNC has come for
  /// kSyncLostNs (longer than any SYNC period rtms runs).
  static constexpr std::int64_t kOwnTickNs = rt::kNsPerMs;
  static constexpr std::int64_t kSyncLostNs = 10 * rt::kNsPerMs;
  SimCia402Drive(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node, Plant plant);
  /// The drive with the dictionary of `eds` (see above). Set-up.
  SimCia402Drive(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node, Plant plant,
                 const EdsDevice& eds);

  [[nodiscard]] canopen::DriveState drive_state() const noexcept { return state_; }
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }
  [[nodiscard]] std::int16_t applied_permille() const noexcept { return applied_permille_; }
  /// Drives `load` instead of the one-mass plant (set-up; the load outlives the drive).
  void attach_load(DriveLoad* load) noexcept { load_ = load; }
  [[nodiscard]] double motor_angle_rad() const noexcept {
    return load_ != nullptr ? load_->motor_angle_rad() : theta_rad_;
  }
  /// Puts the one-mass plant at `theta` (no effect on an attached load).
  void set_motor_angle_rad(double theta) noexcept { theta_rad_ = theta; }
  [[nodiscard]] std::uint16_t controlword() const;
  /// Every controlword the drive acted on, in order, without repeats.
  [[nodiscard]] const std::vector<std::uint16_t>& controlword_history() const {
    return cw_history_;
  }

  /// A fault: fault reaction, then fault; with `emcy`, an EMCY with `code` first.
  void inject_fault(std::uint16_t code, bool emcy = true);
  /// A reset edge does not clear the fault.
  void set_stay_in_fault(bool on) noexcept { stay_in_fault_ = on; }
  /// The drive leaves fault by itself after `syncs` SYNCs (0: never).
  void set_auto_clear_fault(int syncs) noexcept { auto_clear_after_ = syncs; }
  /// 0x6061 never shows mode 10.
  void set_refuse_mode(bool on) noexcept { refuse_mode_ = on; }
  /// 0x6061 shows the new mode only after this many reads.
  void set_mode_delay_reads(int n) noexcept { mode_delay_reads_ = n; }
  /// The drive ignores controlwords (stuck in its state).
  void set_ignore_controlword(bool on) noexcept { ignore_cw_ = on; }
  /// The drive refuses remapping (its mapping objects are read-only, writes abort with
  /// 0x06010002) and sends and takes these mappings instead.
  void set_fixed_mapping(std::initializer_list<std::uint32_t> rpdo_words,
                         std::initializer_list<std::uint32_t> tpdo_words);
  /// 0x1000, e.g. another profile (0x00020196 is an encoder's).
  void set_device_type(std::uint32_t v) { define(0x1000, 0, v, 4, false); }
  /// An EMCY that reports a warning: the drive goes on as it is (register 0, or only
  /// non-generic bits, e.g. 0x08 temperature; the generic bit set for a drive that sets
  /// it for warnings too).
  void send_warning_emcy(std::uint16_t code, std::uint8_t error_register = 0) {
    send_emcy(code, error_register);
  }
  /// An EMCY that reports an error (the generic bit set) without the drive changing its
  /// state: what the master makes of the EMCY alone (inject_fault also faults the drive).
  void send_error_emcy(std::uint16_t code, std::uint8_t error_register = 0x01) {
    send_emcy(code, error_register);
  }
  /// Reports operation enabled but ignores the command value: bit 12 clear, no torque.
  void set_ignore_command_value(bool on) noexcept { ignore_command_value_ = on; }
  /// Follows the command value (bit 12, torque) only from the (n+1)-th SYNC in operation
  /// enabled: a drive that takes n cycles to start following.
  void set_follow_delay_syncs(int n) noexcept { follow_delay_syncs_ = n; }
  [[nodiscard]] bool following() const noexcept { return following_; }
  /// Leaves operation enabled by itself (e.g. safe torque off), without a fault.
  void drop_out_of_operation() noexcept { state_ = canopen::DriveState::kSwitchOnDisabled; }
  /// false: the drive's profile computes no ramp in cyclic torque mode, so its quick stop
  /// takes the torque off at once (what Nanotec's drives do).
  void set_ramps_in_torque_mode(bool on) noexcept { ramps_in_torque_mode_ = on; }
  /// When the drive first reacted to a communication error (0x6007; −1: never), and how
  /// many times it did.
  [[nodiscard]] std::int64_t comm_error_ns() const noexcept { return comm_error_ns_; }
  [[nodiscard]] int comm_errors() const noexcept { return comm_errors_; }
  /// The state the first communication error's reaction put the drive in (kUnknown: none).
  [[nodiscard]] canopen::DriveState comm_error_reaction() const noexcept {
    return comm_error_reaction_;
  }
  /// The motor speed the drive measures (rad/s): its angle's change over the last SYNC.
  [[nodiscard]] double measured_speed_rad_s() const noexcept { return speed_rad_s_; }
  /// The master commands the holding brake closed (0x60FE:1 bit 0 under 0x60FE:2 bit 0).
  [[nodiscard]] bool brake_commanded() const;
  /// In quick stop active, the ramp over and the motor within the standstill window.
  [[nodiscard]] bool quick_stop_at_standstill() const noexcept { return qs_standstill_; }

 protected:
  void on_sync(std::int64_t now_ns) override;
  void on_written(std::uint16_t index, std::uint8_t sub, std::uint32_t value) override;
  void on_read(std::uint16_t index, std::uint8_t sub) override;
  void on_master_lost() override;
  void on_rpdo_deadline() override;
  void on_step(std::int64_t now_ns) override;
  [[nodiscard]] std::int64_t wake_hint_ns() const noexcept override;
  [[nodiscard]] std::optional<std::uint32_t> refuse_write(std::uint16_t index, std::uint8_t sub,
                                                          std::uint32_t value) const override;

 private:
  /// The target torque (‰), 16 or 32 bits as the dictionary has it.
  [[nodiscard]] int target_permille() const;
  /// 0x6072, or no limit but the ‰'s 16 bits where the drive has none.
  [[nodiscard]] int max_torque_permille() const;
  /// Whether 0x6502 offers `mode` (a drive without 0x6502 takes any).
  [[nodiscard]] bool mode_supported(std::int8_t mode) const;
  /// One step of the drive at a SYNC, or at its own tick once SYNCs stopped.
  void tick(std::int64_t now_ns);
  void run_state_machine(std::uint16_t cw);
  void publish();
  void begin_quick_stop();
  /// 0x6007's reaction to a communication error whose EMCY code is `code`.
  void on_comm_error(std::uint16_t code);
  /// One SYNC of the quick-stop ramp: the torque (‰) that follows it.
  [[nodiscard]] std::int16_t quick_stop_permille(double dt_s);
  [[nodiscard]] std::int16_t quick_stop_option() const;

  Plant plant_;
  DriveLoad* load_ = nullptr;
  canopen::DriveState state_ = canopen::DriveState::kSwitchOnDisabled;
  std::uint16_t prev_cw_ = 0;
  std::vector<std::uint16_t> cw_history_;
  bool stay_in_fault_ = false;
  int auto_clear_after_ = 0;
  int syncs_in_fault_ = 0;
  bool refuse_mode_ = false;
  int mode_delay_reads_ = 0;
  int mode_reads_ = 0;
  bool ignore_cw_ = false;
  bool ignore_command_value_ = false;
  int follow_delay_syncs_ = 0;
  int syncs_enabled_ = 0;  // SYNCs in operation enabled, in a row
  bool following_ = false;
  std::int16_t applied_permille_ = 0;
  double theta_rad_ = 0.0;
  double omega_rad_s_ = 0.0;
  std::int64_t last_sync_ns_ = -1;  // the last step of the drive, by SYNC or its own tick
  std::int64_t bus_sync_ns_ = -1;   // the last SYNC from the bus
  bool ramps_in_torque_mode_ = true;
  double last_angle_rad_ = 0.0;
  double speed_rad_s_ = 0.0;
  double ramp_speed_rad_s_ = 0.0;  // the quick-stop ramp's reference
  std::int64_t comm_error_ns_ = -1;
  int comm_errors_ = 0;
  int reported_at_reset_ = -1;  // resets_received() at the last error reported unpowered
  canopen::DriveState comm_error_reaction_ = canopen::DriveState::kUnknown;
  double speed_error_integral_rad_ = 0.0;
  bool qs_standstill_ = false;  // statusword bit 10 in quick stop active
};

}  // namespace rtms::drivers::canopen
