#pragma once
// CANopen (CiA 301) master pieces: the predefined connection set, NMT, SYNC, heartbeat
// producer and consumer, and EMCY decoding. Pure functions and small value types; every
// one is rt-safe (no allocation, no system call) and knows nothing of transports.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

#include "rtms/drivers/can/frame.hpp"
#include "rtms/drivers/driver_log.hpp"

namespace rtms::drivers::canopen {

using can::CanFrame;

/// Node ids 1…127; 0 addresses every node in NMT commands.
inline constexpr std::uint8_t kMaxNodeId = 127;

/// COB-IDs of the predefined connection set (CiA 301 §7.3.5). Device-side names:
/// a TPDO is what a device transmits, an RPDO what it receives.
namespace cob {
inline constexpr std::uint32_t kNmt = 0x000;
inline constexpr std::uint32_t kSync = 0x080;
inline constexpr std::uint32_t kEmcy = 0x080;  ///< + node id
inline constexpr std::uint32_t kTpdo1 = 0x180;
inline constexpr std::uint32_t kRpdo1 = 0x200;
inline constexpr std::uint32_t kTpdo2 = 0x280;
inline constexpr std::uint32_t kRpdo2 = 0x300;
inline constexpr std::uint32_t kTpdo3 = 0x380;
inline constexpr std::uint32_t kRpdo3 = 0x400;
inline constexpr std::uint32_t kTpdo4 = 0x480;
inline constexpr std::uint32_t kRpdo4 = 0x500;
inline constexpr std::uint32_t kSdoTx = 0x580;  ///< server (device) → client (master)
inline constexpr std::uint32_t kSdoRx = 0x600;  ///< client → server
inline constexpr std::uint32_t kHeartbeat = 0x700;
/// Bit 31 of a PDO COB-ID object (0x1400/0x1800 sub 1): the PDO is not valid.
inline constexpr std::uint32_t kPdoInvalid = 0x8000'0000;
/// Bit 30 of a TPDO COB-ID: no RTR allowed on this PDO. Devices without RTR report it
/// set and refuse it cleared (0x06090030); the start-up keeps what the device reports.
inline constexpr std::uint32_t kPdoNoRtr = 0x4000'0000;
}  // namespace cob

[[nodiscard]] constexpr std::uint8_t node_of(std::uint32_t cob_id) noexcept {
  return static_cast<std::uint8_t>(cob_id & 0x7F);
}
[[nodiscard]] constexpr std::uint32_t function_of(std::uint32_t cob_id) noexcept {
  return cob_id & 0x780;
}
/// Whether a master with node id `master_id` sends frames with this identifier: NMT,
/// SYNC, RPDOs, SDO requests and its own heartbeat. (Replay uses it to tell the
/// master's frames in a log from the devices'.)
[[nodiscard]] bool sent_by_master(const CanFrame& f, std::uint8_t master_id) noexcept;

// --- NMT ---------------------------------------------------------------------------------

enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};
/// The NMT state a heartbeat reports.
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};
std::string_view to_string(NmtState s) noexcept;

[[nodiscard]] CanFrame nmt_frame(NmtCommand command, std::uint8_t node) noexcept;
[[nodiscard]] CanFrame heartbeat_frame(std::uint8_t node, NmtState state) noexcept;
/// The state a heartbeat (or boot-up) frame of any node reports; empty for anything else.
[[nodiscard]] std::optional<NmtState> decode_heartbeat(const CanFrame& f) noexcept;

// --- SYNC --------------------------------------------------------------------------------

/// The SYNC producer. With a counter overflow value of 2…240 (object 0x1019) every SYNC
/// carries a counter 1…overflow; 0 sends SYNC without data.
class SyncProducer {
 public:
  explicit SyncProducer(std::uint8_t counter_overflow = 0) noexcept
      : overflow_(counter_overflow >= 2 && counter_overflow <= 240 ? counter_overflow : 0) {}
  /// The next SYNC frame (advances the counter). rt-safe.
  CanFrame next() noexcept;
  [[nodiscard]] std::uint8_t counter_overflow() const noexcept { return overflow_; }

 private:
  std::uint8_t overflow_;
  std::uint8_t counter_ = 0;
};

// --- Heartbeat ---------------------------------------------------------------------------

/// Produces the master's heartbeat every period (CiA 301 0x1017 on the master side) so
/// the devices' heartbeat consumers (0x1016) see the master alive.
class HeartbeatProducer {
 public:
  HeartbeatProducer(std::uint8_t node, std::int64_t period_ns) noexcept
      : node_(node), period_ns_(period_ns) {}
  /// A heartbeat to send now, if one is due (period 0: never). rt-safe.
  std::optional<CanFrame> poll(std::int64_t now_ns) noexcept;

 private:
  std::uint8_t node_;
  std::int64_t period_ns_;
  std::int64_t next_ns_ = 0;
  bool started_ = false;
};

/// Watches one node's heartbeat: the last state and when it came, by the frames' own
/// receive stamps, so a late drain (an overrun) does not look like a silent node.
class HeartbeatConsumer {
 public:
  enum class Verdict : std::uint8_t { kAlive, kExpired, kNotStarted };

  /// Starts (or restarts) watching at `now_ns` with `timeout_ns` (0: never expires).
  void start(std::int64_t now_ns, std::int64_t timeout_ns) noexcept;
  void stop() noexcept { started_ = false; }
  void on_heartbeat(NmtState s, std::int64_t t_ns) noexcept;
  /// kExpired once no heartbeat came for longer than the timeout. rt-safe.
  [[nodiscard]] Verdict check(std::int64_t now_ns) const noexcept;
  [[nodiscard]] std::optional<NmtState> state() const noexcept { return state_; }
  [[nodiscard]] std::int64_t last_ns() const noexcept { return last_ns_; }
  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }

 private:
  bool started_ = false;
  std::int64_t timeout_ns_ = 0;
  std::int64_t last_ns_ = 0;
  std::optional<NmtState> state_;
  std::uint64_t count_ = 0;
};

/// Node guarding, the master's side (CiA 301 7.2.8.3.2.1), for a node that produces no
/// heartbeat: every guard time the master sends a remote request on 0x700 + node
/// (guarding_request) and the node answers with one byte, its NMT state in bits 0–6 and a
/// toggle bit 7 that alternates, 0 in the first answer after a reset communication. An
/// answer whose toggle repeats the last one (a lost or a doubled answer) is not valid;
/// no valid answer within the node's life time (guard time × life time factor) is the
/// same fault as a lost heartbeat. rt-safe throughout.
class NodeGuard {
 public:
  enum class Verdict : std::uint8_t { kAlive, kExpired, kNotStarted };

  /// Starts guarding at `now_ns`: the first request is due at once, then one every
  /// `guard_ns`; the life time counts from now.
  void start(std::int64_t now_ns, std::int64_t guard_ns, std::uint32_t life_time_factor) noexcept;
  void stop() noexcept { started_ = false; }
  [[nodiscard]] bool started() const noexcept { return started_; }
  /// The node reset its communication (sent a boot-up): its next answer's toggle is 0.
  void on_reset() noexcept { expected_toggle_ = 0; }
  [[nodiscard]] bool request_due(std::int64_t now_ns) const noexcept {
    return started_ && now_ns >= next_request_ns_;
  }
  /// The request went out at `now_ns`: the next is due one guard time later (after a
  /// stall, one request, not a burst).
  void on_request_sent(std::int64_t now_ns) noexcept;
  /// An answer (0x700 + node, one byte, not a boot-up): its state when the toggle
  /// alternated, else nothing (counted in toggle_errors(); the next answer is expected
  /// to alternate from this one's).
  std::optional<NmtState> on_answer(const CanFrame& f, std::int64_t t_ns) noexcept;
  /// kExpired once no valid answer came within the life time.
  [[nodiscard]] Verdict check(std::int64_t now_ns) const noexcept;
  [[nodiscard]] std::int64_t life_time_ns() const noexcept { return life_ns_; }
  [[nodiscard]] std::uint64_t requests() const noexcept { return requests_; }
  [[nodiscard]] std::uint64_t answers() const noexcept { return answers_; }
  [[nodiscard]] std::uint64_t toggle_errors() const noexcept { return toggle_errors_; }

 private:
  bool started_ = false;
  std::int64_t guard_ns_ = 0;
  std::int64_t life_ns_ = 0;
  std::int64_t next_request_ns_ = 0;
  std::int64_t last_valid_ns_ = 0;
  std::uint8_t expected_toggle_ = 0;
  std::uint64_t requests_ = 0;
  std::uint64_t answers_ = 0;
  std::uint64_t toggle_errors_ = 0;
};
/// The guarding request to `node`: a remote frame on 0x700 + node asking for its one byte.
[[nodiscard]] CanFrame guarding_request(std::uint8_t node) noexcept;
/// Bit 7 of a guarding answer.
inline constexpr std::uint8_t kGuardToggle = 0x80;

// --- EMCY --------------------------------------------------------------------------------

struct Emcy {
  std::uint16_t error_code = 0;     ///< 0x0000: error reset / no error
  std::uint8_t error_register = 0;  ///< object 0x1001
  std::array<std::uint8_t, 5> manufacturer{};
};
/// An EMCY frame (0x080 + node, at least 3 bytes; CiA 301 sends 8) decoded; empty for
/// frames that are not EMCY (SYNC shares function code 0x080 with node id 0).
[[nodiscard]] std::optional<Emcy> decode_emcy(const CanFrame& f) noexcept;
[[nodiscard]] CanFrame emcy_frame(std::uint8_t node, const Emcy& e) noexcept;
/// The name of a common code (checked against CiA 301 and the drive manuals of
/// docs/can-canopen.md, "EMCY: warnings and errors"), else its error-code class of CiA 301
/// Table 21 / CiA 402 (e.g. "current", "voltage", "device specific"). rt-safe (a static
/// string).
[[nodiscard]] std::string_view emcy_description(std::uint16_t code) noexcept;

/// The bits of the error register (0x1001, an EMCY's byte 2; CiA 301 §7.2.7.1). Bit 0 is
/// mandatory and "shall be signaled at any error situation"; the others are optional.
namespace error_register {
inline constexpr std::uint8_t kGeneric = 0x01;
inline constexpr std::uint8_t kCurrent = 0x02;
inline constexpr std::uint8_t kVoltage = 0x04;
inline constexpr std::uint8_t kTemperature = 0x08;
inline constexpr std::uint8_t kCommunication = 0x10;  ///< overrun, error state
inline constexpr std::uint8_t kDeviceProfile = 0x20;
inline constexpr std::uint8_t kReserved = 0x40;
inline constexpr std::uint8_t kManufacturer = 0x80;
}  // namespace error_register

/// What an EMCY means to the master (classify_emcy).
enum class EmcyClass : std::uint8_t {
  kReset,    ///< code 0x0000: error reset or no error
  kWarning,  ///< counted and logged; nothing latches, the device keeps running
  kError,    ///< the device reports an error: the drivers' fault rules apply
};
std::string_view to_string(EmcyClass c) noexcept;

/// The rule both drivers apply (docs/can-canopen.md, "EMCY: warnings and errors"), in
/// this order:
/// 1. code 0x0000 is an error reset, whatever the register says;
/// 2. a code in `warnings` (the config's emcy_warnings) is a warning, whatever the
///    register says — drives that set the generic bit for every EMCY, warnings too
///    (FAULHABER: bit 0 "is set if one of the error bits 1 to 7 is set", its 0x43F0
///    temperature warning sets bits 0 and 1; Lenze's 0x8100 communication warning comes
///    with 0x11), are told apart by their code only;
/// 3. the generic error bit (bit 0) set: an error — CiA 301 makes bit 0 mandatory and
///    set in any error situation;
/// 4. otherwise (a non-zero code with bit 0 clear, the other bits as they are): a
///    warning — the device says no error is active.
/// A drive that faults without a matching EMCY is still caught by its statusword's fault
/// bit, an encoder by its alarms (0x6503). rt-safe.
[[nodiscard]] EmcyClass classify_emcy(const Emcy& e,
                                      std::span<const std::uint16_t> warnings) noexcept;

/// Appends "EMCY <class> 0x4210 (excess temperature device), error register 0x09
/// (generic, temperature)" to a log line. rt-safe (no allocation).
void describe_emcy(LogLine& line, const Emcy& e, EmcyClass c) noexcept;

/// EMCY error codes rtms uses for faults it detects itself (CiA 301 §7.2.7.1).
namespace emcy {
inline constexpr std::uint16_t kNoError = 0x0000;
inline constexpr std::uint16_t kGeneric = 0x1000;
inline constexpr std::uint16_t kCommunication = 0x8100;
inline constexpr std::uint16_t kCanOverrun = 0x8110;
inline constexpr std::uint16_t kErrorPassive = 0x8120;
inline constexpr std::uint16_t kHeartbeat = 0x8130;  ///< life guard / heartbeat error
inline constexpr std::uint16_t kBusOffRecovered = 0x8140;
inline constexpr std::uint16_t kProtocol = 0x8200;
inline constexpr std::uint16_t kPdoLength = 0x8210;
inline constexpr std::uint16_t kRpdoTimeout = 0x8250;
inline constexpr std::uint16_t kDeviceSpecific = 0xFF00;
// Codes in the manufacturer-specific range for faults only the master sees.
inline constexpr std::uint16_t kMasterStartupFailed = 0xFF10;  ///< a start-up step failed
inline constexpr std::uint16_t kMasterEnableTimeout =
    0xFF11;  ///< a drive did not follow 0x06/0x07/0x0F
inline constexpr std::uint16_t kMasterLeftOperation = 0xFF12;  ///< a drive left operation enabled
/// A drive in operation enabled that does not follow the command value (statusword bit 12
/// clear in cyclic synchronous torque for follow_fault_cycles cycles).
inline constexpr std::uint16_t kMasterNotFollowing = 0xFF13;
}  // namespace emcy

// --- Little-endian packing (CANopen data is little-endian) ---------------------------------

inline void put_le(CanFrame& f, std::size_t at, std::uint64_t value, std::size_t bytes) noexcept {
  for (std::size_t i = 0; i < bytes && at + i < f.data.size(); ++i)
    f.data[at + i] = static_cast<std::uint8_t>(value >> (8 * i));
}
[[nodiscard]] inline std::uint64_t get_le(const CanFrame& f, std::size_t at,
                                          std::size_t bytes) noexcept {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < bytes && at + i < f.data.size(); ++i)
    v |= static_cast<std::uint64_t>(f.data[at + i]) << (8 * i);
  return v;
}

}  // namespace rtms::drivers::canopen
