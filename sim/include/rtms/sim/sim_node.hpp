#pragma once
// A simulated CANopen device (CiA 301) on a Transport, usually an endpoint of the
// in-process bus: NMT, an SDO server (expedited and segmented), the heartbeat producer and
// consumer, RPDO deadline monitoring, and PDOs laid out from its own object dictionary.
// The CiA 402 drive and the CiA 406 encoder (sim_cia402.hpp, sim_cia406.hpp) build on it;
// they play the rig's side of the bus in the tests (as libfranka's mock server plays the
// robot's) and in the virtual rig (virtual_rig.hpp), where the executive runs against them.
//
// It is strict where the standard is: mapping changes only while a PDO is invalid and
// its count is 0, COB-IDs change only while invalid, PDOs only in operational, segments
// only with the toggle bit alternated. A driver that takes a shortcut fails against it.
//
// The SDO server: numeric objects (define(), 1…4 bytes) go expedited, as on most devices.
// Byte objects (define_bytes(): VISIBLE_STRING, OCTET_STRING, DOMAIN, up to kMaxBytes) are
// uploaded expedited when 1…4 bytes long and segmented otherwise (the size indicated),
// and take downloads either way. A segmented download to a numeric object is refused by
// its length (0x06070012/13) as a real device refuses it; a toggle bit not alternated
// ends the transfer with 0x05030000. One transfer at a time: a new initiate, an abort from
// the client or a reset ends the one in progress. set_expedited_only() plays a device that
// has no segmented transfer at all.
//
// A node built from an Electronic Data Sheet (load_dictionary(), CiA 306; eds.hpp) has
// the vendor's dictionary instead of its own: exactly the objects and sub-indices the file
// lists, each of its data type's size, access and limits, PDO-mappable or not, the PDOs
// it lists with their default COB-IDs (valid or not, $NODEID applied) and mappings. It
// answers as a real device does: an object it lacks 0x06020000, a sub-index 0x06090011, a
// write to a read-only or const entry 0x06010002, a read of a write-only one 0x06010001,
// a length other than the type's 0x06070010/12/13, a value beyond LowLimit/HighLimit
// 0x06090032/31, mapping an entry not PDO-mappable (or of another length) 0x06040041 and
// more than 64 bits 0x06040042. What a file leaves out stays out: no 0x1017, no heartbeat;
// no 0x1400:05, no RPDO deadline; no 0x1016, no heartbeat consumer.
//
// What a real device does that this one does not, so a run against it proves nothing
// about these: block SDO (answered 0x05040001), the server's own SDO timeout (a transfer
// the client leaves open stays open until the next initiate or abort), more than one
// RPDO (a device's RPDO2–4 are objects only: their COB-IDs can be switched off, nothing
// is received on them), TPDO2–4 other than on SYNC (they are sent, as a device ships
// them, while valid), event-driven and RTR-triggered TPDOs, the inhibit and event timers,
// the SYNC window (0x1007), LSS, life guarding (the node's own watch on the master's
// guarding requests: it answers them, and never misses them), the error history (0x1003),
// boot times varying from one boot to the next, and storing parameters (0x1010). From an
// EDS, too: a string's or domain's default text (the reader keeps numbers only: they start
// empty), REAL32/64 and 64-bit entries (left out: the SDO server moves up to 4 bytes a
// number), limits on entries wider than 32 bits, and the vendor's own rules beyond the file
// (a value a device refuses in a state, values within the limits it still refuses).
//
// Threading and memory: one thread steps the node (the bus's). The dictionary is built
// at construction (define, define_bytes: each byte object gets its kMaxBytes of storage
// there); after that step() and the injections allocate nothing: the records of what the
// master did are bounded (kMaxRecords) and stop when full, and a segmented transfer runs
// in a fixed buffer.

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "rtms/drivers/can/transport.hpp"
#include "rtms/drivers/canopen/canopen.hpp"
#include "rtms/drivers/canopen/eds.hpp"
#include "rtms/rt/clock.hpp"

namespace rtms::drivers::canopen {

using can::CanFrame;

/// The vendor id the simulated devices report in 0x1018:01 ("RTM").
inline constexpr std::uint32_t kSimVendorId = 0x0052'544D;

class SimCanopenNode {
 public:
  /// PDOs of the pre-defined connection set per direction (RPDO1–4, TPDO1–4).
  static constexpr std::uint8_t kPdosPerDirection = 4;
  /// Most SDO writes (and, in the drive, controlwords) a node records for inspection.
  static constexpr std::size_t kMaxRecords = 512;
  /// The longest byte object (define_bytes).
  static constexpr std::size_t kMaxBytes = 256;
  SimCanopenNode(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node);
  virtual ~SimCanopenNode() = default;

  /// Takes everything the bus delivered and reacts; produces heartbeats and runs the
  /// monitors. Call once per cycle (or more often), after the master's cycle call; the
  /// virtual rig calls it after every frame. Allocation-free.
  void step();
  /// When the node next needs a step() even if no frame comes (its heartbeat, or the
  /// monitors' next check); INT64_MAX if never.
  [[nodiscard]] std::int64_t next_wake_ns() const noexcept;

  // The object dictionary: (index, sub) → value of `size` bytes.
  void define(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size,
              bool writable = true);
  /// Replaces the whole dictionary by the EDS's (see above; set-up, allocates). An entry's
  /// value after boot is the file's (a DCF's ParameterValue, else DefaultValue, $NODEID
  /// applied); where the file gives none, the value this node had defined for it (the
  /// model's), else 0 — and 0x1018:1/:2 [DeviceInfo]'s VendorNumber/ProductNumber. Entries
  /// of a type wider than 4 bytes, and reals, are left out.
  void load_dictionary(const EdsDevice& eds);
  /// Sets an entry's value and the value it returns to at a reset: what this device
  /// reports where its EDS says nothing (e.g. Elmo's 0x6502). No effect on an entry the
  /// dictionary lacks. Set-up.
  void set_default(std::uint16_t index, std::uint8_t sub, std::uint32_t value);
  /// The entry's size in bytes (0: a byte object, or none).
  [[nodiscard]] std::uint8_t size_of(std::uint16_t index, std::uint8_t sub) const;
  /// RPDOs and TPDOs the dictionary has (by their communication objects 0x14xx, 0x18xx).
  [[nodiscard]] std::uint16_t rpdo_count() const noexcept { return rpdos_; }
  [[nodiscard]] std::uint16_t tpdo_count() const noexcept { return tpdos_; }
  /// A byte object (VISIBLE_STRING, OCTET_STRING, DOMAIN) of up to kMaxBytes, read-only
  /// unless `writable`; its storage is made here (set-up). Throws std::invalid_argument
  /// when longer. get() of it is 0.
  void define_bytes(std::uint16_t index, std::uint8_t sub, std::string_view bytes,
                    bool writable = false);
  /// The bytes of a byte object (empty if (index, sub) is none).
  [[nodiscard]] std::span<const std::uint8_t> bytes(std::uint16_t index, std::uint8_t sub) const;
  [[nodiscard]] std::uint32_t get(std::uint16_t index, std::uint8_t sub) const;
  void set(std::uint16_t index, std::uint8_t sub, std::uint32_t value);
  [[nodiscard]] NmtState nmt_state() const noexcept { return state_; }
  [[nodiscard]] std::uint8_t node() const noexcept { return node_; }

  // Fault injection.
  /// A silent node sends nothing and hears nothing (unplugged, or dead).
  void set_silent(bool silent) noexcept { silent_ = silent; }
  /// Power cycle: the dictionary goes back to its defaults; the boot-up message goes out.
  void reboot();
  /// How long a reset (NMT reset node / communication, reboot) takes before the boot-up
  /// message; the node hears nothing meanwhile. 0 (the default): at once.
  void set_boot_delay_ns(std::int64_t d) noexcept { boot_delay_ns_ = d; }
  /// A device without segmented SDO: it answers a segmented download initiate, and the
  /// upload of a byte object that would go segmented, with 0x05040001 (command specifier
  /// not valid).
  void set_expedited_only(bool only) noexcept { expedited_only_ = only; }
  /// The node answers an SDO initiate to (index, sub) with this abort code.
  void abort_sdo_on(std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
    sdo_aborts_[{index, sub}] = code;
  }
  /// The node answers an SDO download of `value` to (index, sub) with this abort code
  /// (other values are taken): a drive without a mode refuses that mode in 0x6060.
  void abort_sdo_write_of(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                          std::uint32_t code) {
    value_aborts_[{index, sub, value}] = code;
  }
  /// The identity object 0x1018 (read-only; the defaults are rtms's simulated vendor,
  /// product = the profile, revision 1.0, serial = the node id).
  void set_identity(std::uint32_t vendor, std::uint32_t product, std::uint32_t revision,
                    std::uint32_t serial);
  /// The device's kind: 0x1000 (profile `profile`, additional info 2), 0x1018:2 = the
  /// profile, and its name (0x1008) and versions (0x1009/0x100A) as byte objects. Set-up.
  void define_device(std::uint16_t profile, std::string_view name);
  /// A device without RTR: its TPDO COB-ID reports bit 30 set and a write that clears it
  /// is refused with 0x06090030 (as CANopenNode-based devices do).
  void set_no_rtr(bool on);
  /// The device cannot map objects of `index` into a PDO (a remap with one aborts with
  /// 0x06040041, as an encoder without mappable alarms does). 0: every object can be.
  void set_unmappable(std::uint16_t index) noexcept { unmappable_ = index; }
  /// Switches to `state` on its own (e.g. pre-operational mid-run).
  void force_nmt_state(NmtState state);
  /// Heartbeats stop (everything else goes on).
  void set_heartbeat_muted(bool muted) noexcept { heartbeat_muted_ = muted; }
  /// The next `count` TPDOs are not sent.
  void drop_tpdos(int count) noexcept { drop_tpdos_ = count; }
  /// Node guarding: the node stops answering the master's guarding requests.
  void set_guarding_muted(bool muted) noexcept { guarding_muted_ = muted; }
  /// Node guarding: the answers' toggle bit stops alternating (a broken device).
  void set_guard_toggle_stuck(bool stuck) noexcept { guard_toggle_stuck_ = stuck; }

  // What the master did, for the tests to check.
  /// The first kMaxRecords SDO writes: (index << 8 | sub, value); for a byte object, the
  /// value is the number of bytes written (its bytes: bytes()).
  [[nodiscard]] const std::vector<std::pair<std::uint32_t, std::uint32_t>>& sdo_writes() const {
    return sdo_writes_;
  }
  [[nodiscard]] int resets_received() const noexcept { return resets_; }
  [[nodiscard]] std::uint64_t syncs_seen() const noexcept { return syncs_; }
  [[nodiscard]] std::uint64_t tpdos_sent() const noexcept { return tpdos_sent_; }
  /// TPDO2–4 sent (the device's factory PDOs the master left valid).
  [[nodiscard]] std::uint64_t other_tpdos_sent() const noexcept { return other_tpdos_sent_; }
  /// Whether (index, sub) is in the dictionary.
  [[nodiscard]] bool has(std::uint16_t index, std::uint8_t sub) const;
  [[nodiscard]] std::uint64_t emcys_sent() const noexcept { return emcys_sent_; }
  /// Guarding requests (remote frames on 0x700 + node) heard, and those answered.
  [[nodiscard]] std::uint64_t guarding_requests() const noexcept { return guarding_requests_; }
  [[nodiscard]] std::uint64_t guarding_answers() const noexcept { return guarding_answers_; }

 protected:
  /// Called on each SYNC while operational, after the RPDO received since the last
  /// SYNC was applied to the dictionary.
  virtual void on_sync(std::int64_t now_ns) = 0;
  /// After an SDO download has been written (a byte object's: `value` is its length).
  virtual void on_written(std::uint16_t index, std::uint8_t sub, std::uint32_t value);
  /// An SDO upload is about to read (index, sub): a chance to refresh the value.
  virtual void on_read(std::uint16_t index, std::uint8_t sub);
  /// Each step, with the time (monitoring).
  virtual void on_step(std::int64_t now_ns);
  /// The heartbeat of the master stopped for longer than 0x1016 says (then the node goes
  /// to the NMT state 0x1029:1 says).
  virtual void on_master_lost();
  /// No RPDO within the deadline of 0x1400:05.
  virtual void on_rpdo_deadline();
  /// A write the dictionary allows: the device's own refusal (its abort code), if any.
  [[nodiscard]] virtual std::optional<std::uint32_t> refuse_write(std::uint16_t index,
                                                                  std::uint8_t sub,
                                                                  std::uint32_t value) const;
  /// When the device itself next needs a step (e.g. a fault reaction that ends on its
  /// own time); INT64_MAX if never.
  [[nodiscard]] virtual std::int64_t wake_hint_ns() const noexcept;

  void send(const CanFrame& f);
  void send_emcy(std::uint16_t code, std::uint8_t error_register);
  /// The TPDO1 payload as 0x1A00 maps it.
  [[nodiscard]] CanFrame build_tpdo1() const;
  /// TPDO n+1's (0x1800 + n, mapped by 0x1A00 + n).
  [[nodiscard]] CanFrame build_tpdo(std::uint8_t n_from_0) const;
  [[nodiscard]] bool tpdo1_valid() const;
  [[nodiscard]] const rt::Clock& clock() const noexcept { return clock_; }

 private:
  struct ByteObject {
    std::array<std::uint8_t, kMaxBytes> data{};
    std::array<std::uint8_t, kMaxBytes> initial{};
    std::size_t len = 0;
    std::size_t initial_len = 0;
  };
  struct Entry {
    std::uint32_t value = 0;
    std::uint8_t size = 4;  ///< numeric objects; 0 for a byte object
    bool writable = true;
    std::uint32_t initial = 0;
    std::unique_ptr<ByteObject> bytes;  ///< a byte object's storage (define_bytes)
    bool readable = true;               ///< false: write-only (an EDS's "wo")
    bool mappable = true;               ///< an EDS's PDOMapping (every entry, without one)
    bool is_signed = false;
    std::optional<std::int64_t> low, high;  ///< an EDS's LowLimit, HighLimit
  };
  /// The segmented SDO transfer in progress (one at a time, as CiA 301 has it per server).
  struct SdoTransfer {
    enum class Kind : std::uint8_t { kNone, kUpload, kDownload };
    Kind kind = Kind::kNone;
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    bool toggle = false;          ///< of the next segment expected
    bool size_indicated = false;  ///< download: the client said how long
    std::size_t size = 0;         ///< upload: the object's length; download: the size said
    std::size_t capacity = 0;     ///< download: most bytes the object takes
    std::size_t pos = 0;          ///< bytes sent or received so far
    std::array<std::uint8_t, kMaxBytes> buf{};
  };
  void handle(const can::TimedFrame& f);
  void handle_sdo(const CanFrame& f);
  void sdo_download_initiate(const CanFrame& f, std::uint16_t index, std::uint8_t sub);
  void sdo_download_segment(const CanFrame& f);
  void sdo_upload_initiate(std::uint16_t index, std::uint8_t sub);
  void sdo_upload_segment(const CanFrame& f);
  /// Writes a download's bytes into (index, sub); the abort code if refused.
  std::optional<std::uint32_t> sdo_commit(std::uint16_t index, std::uint8_t sub,
                                          std::span<const std::uint8_t> bytes);
  std::optional<std::uint32_t> check_object(std::uint16_t index, std::uint8_t sub) const;
  void sdo_send_abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code);
  void handle_nmt(const CanFrame& f);
  /// Node guarding (CiA 301): a remote request on 0x700 + node is answered with the NMT
  /// state and the toggle bit, which alternates from 0 after each reset communication.
  [[nodiscard]] bool is_guarding_request(const CanFrame& f) const noexcept;
  void answer_guarding();
  void reset_communication();
  void finish_boot();
  void enter(NmtState s);
  /// After the master's heartbeat ran out: the NMT state 0x1029:1 says.
  void apply_error_behaviour();
  std::optional<std::uint32_t> check_write(std::uint16_t index, std::uint8_t sub,
                                           std::uint32_t value, std::uint8_t size) const;
  std::optional<std::uint32_t> check_mapping(std::uint16_t index, std::uint8_t sub,
                                             std::uint32_t value) const;
  /// The number of the PDOs a dictionary has from `comm` (0x1400, 0x1800) on.
  [[nodiscard]] std::uint16_t count_pdos(std::uint16_t comm) const;
  void apply_rpdo1(const CanFrame& f);

  can::Transport& ep_;
  const rt::Clock& clock_;
  std::uint8_t node_;
  std::map<std::pair<std::uint16_t, std::uint8_t>, Entry> od_;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> sdo_aborts_;
  std::map<std::tuple<std::uint16_t, std::uint8_t, std::uint32_t>, std::uint32_t> value_aborts_;
  NmtState state_ = NmtState::kPreOperational;
  SdoTransfer sdo_transfer_;
  bool expedited_only_ = false;
  bool silent_ = false;
  bool no_rtr_ = false;
  std::uint16_t unmappable_ = 0;
  std::uint16_t rpdos_ = kPdosPerDirection;
  std::uint16_t tpdos_ = kPdosPerDirection;
  bool booting_ = false;
  std::int64_t boot_delay_ns_ = 0;
  std::int64_t boot_at_ns_ = 0;
  bool heartbeat_muted_ = false;
  int drop_tpdos_ = 0;
  bool guarding_muted_ = false;
  bool guard_toggle_stuck_ = false;
  std::uint8_t guard_toggle_ = 0;  // bit 7 of the next guarding answer
  std::uint64_t guarding_requests_ = 0;
  std::uint64_t guarding_answers_ = 0;
  std::optional<CanFrame> pending_rpdo_;
  std::int64_t next_heartbeat_ns_ = 0;
  std::int64_t last_master_hb_ns_ = -1;
  bool master_lost_ = false;
  std::int64_t last_rpdo_ns_ = -1;
  bool rpdo_deadline_hit_ = false;
  int resets_ = 0;
  std::uint64_t syncs_ = 0;
  std::uint64_t tpdos_sent_ = 0;
  std::uint64_t other_tpdos_sent_ = 0;
  std::uint64_t emcys_sent_ = 0;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> sdo_writes_;
};

}  // namespace rtms::drivers::canopen
