#pragma once
// The cyclic CAN traffic a config puts on each interface, counted before anything opens.
//
// A CANopen cycle on one bus is the drives' RPDOs, one SYNC, and every node's TPDO
// answering that SYNC (transmission type 1), plus the heartbeats (every node's and the
// master's) — or, for a node guarded instead, the guarding requests (remote frames, no
// data on the wire) and answers — averaged over the cycle. The bus carries it only if
// all of it fits into one period at the bitrate, with room for what is not cyclic (EMCY,
// SDO, error frames and their retransmissions) and for arbitration delays: the worst
// case, every frame stuffed as much as its bits allow (bit_timing.hpp), must stay within
// `max_bus_load`. When it does not, advice() says which of the levers at hand would make
// it fit, each computed, not guessed.
//
// Set-up code only: the checks of `--check-config` and of the drivers' start.

#include <cstdint>
#include <string>
#include <vector>

namespace rtms::drivers::can {

/// The `bitrate` parameter's default: 1 Mbit/s, classic CAN's highest (ISO 11898-2).
inline constexpr std::uint32_t kDefaultBitrateBps = 1'000'000;
/// The `max_bus_load` parameter's default, a fraction of the bitrate for the worst case.
/// Practice keeps a CAN bus carrying cyclic control traffic below a 70–80 % ceiling
/// (e.g. Gantner Instruments' "CAN bus load calculation" note budgets 70 % at 1 Mbit/s
/// and 1 kHz; the common rule of thumb is 80 %), to leave time for retransmissions after
/// error frames, acyclic traffic and arbitration. We take the lower end, because our
/// figure is for the traffic we know of and the drives fault on a late RPDO.
inline constexpr double kDefaultMaxBusLoad = 0.70;
/// CiA 301's bitrates in bit/s, lowest first (the advice picks the lowest that fits).
inline constexpr std::uint32_t kCiaBitratesBps[] = {10'000,  20'000,  50'000,  125'000,
                                                    250'000, 500'000, 800'000, 1'000'000};
/// The longest TPDO transmission type that means "every n-th SYNC" (CiA 301, 0x1800:2).
inline constexpr std::uint32_t kMaxSyncTransmissionType = 240;

/// What one bus needs from its drivers; every driver on an interface must agree on it.
struct BusSettings {
  std::string interface = "can0";
  std::uint32_t bitrate_bps = kDefaultBitrateBps;
  double max_bus_load = kDefaultMaxBusLoad;
  bool sync_counter = false;       ///< SYNC with a 1-byte counter (else 0 bytes)
  double master_heartbeat_ms = 0;  ///< 0: the master sends none
};

/// One driver's nodes on its bus and what each sends or receives every cycle.
struct NodeGroup {
  std::string owner;  ///< where its parameters are: "drivers.servo.params"
  std::string kind;   ///< "drive", "encoder": the table's and the advice's word
  std::vector<std::uint8_t> node_ids;
  std::uint8_t rpdo_bytes = 0;  ///< 0: no RPDO
  std::uint8_t tpdo_bytes = 0;  ///< 0: no TPDO
  /// The smallest TPDO the driver can map instead, and the parameter that does it
  /// ("map_alarms: false"); 0 and "" when it cannot shrink.
  std::uint8_t tpdo_bytes_reduced = 0;
  std::string reduce_with;
  double heartbeat_period_ms = 0;  ///< 0: none
  /// Node guarding for the nodes that may have no heartbeat producer: the master's
  /// remote request and the node's 1-byte answer every guard_time_ms; 0: never guarded.
  /// Which of the two a node uses its start-up finds, so each such node counts at the
  /// dearer of its heartbeat and its guarding.
  double guard_time_ms = 0;
  /// Each node answers one SDO read (request and response, 8 bytes each) this often,
  /// off the cycle (e.g. an encoder's alarms when they are not in its TPDO); 0: none.
  /// The nominal figure spreads them over the cycles; the worst case counts a whole
  /// read in every cycle, as one cycle does carry it.
  double sdo_read_period_ms = 0;
};

/// What checking one CANopen driver finds: its bus and its nodes.
struct BusUse {
  BusSettings bus;
  std::string bus_owner;  ///< where `bus` was read: "drivers.servo.params"
  NodeGroup nodes;
};

/// One line of the table: `frames_per_cycle` frames of `dlc` data bytes.
struct FrameCount {
  /// "RPDO (drive)", "SYNC", "TPDO (encoder)", "heartbeats", "SDO reads (encoder)",
  /// "guarding requests (encoder)", "guarding answers (encoder)"
  std::string what;
  double frames_per_cycle = 0;
  std::uint8_t dlc = 0;
  double bits_nominal = 0;  ///< per cycle, unstuffed
  double bits_worst = 0;    ///< per cycle, worst-case stuffed
};

/// One interface's cyclic traffic per loop cycle.
struct BusLoad {
  BusSettings bus;
  double period_s = 0.001;
  std::vector<NodeGroup> groups;  ///< the drivers on it, in config order
  std::vector<FrameCount> frames;
  double bits_nominal = 0;
  double bits_worst = 0;

  [[nodiscard]] double bits_per_cycle() const noexcept { return period_s * bus.bitrate_bps; }
  [[nodiscard]] double load_nominal() const noexcept { return bits_nominal / bits_per_cycle(); }
  [[nodiscard]] double load_worst() const noexcept { return bits_worst / bits_per_cycle(); }
  [[nodiscard]] bool fits() const noexcept { return load_worst() <= bus.max_bus_load; }
};

/// The traffic of one bus carrying `groups`, TPDOs every `tpdo_every_n` SYNCs.
[[nodiscard]] BusLoad bus_load(const BusSettings& bus, const std::vector<NodeGroup>& groups,
                               double period_s, std::uint32_t tpdo_every_n = 1);

/// Every interface the drivers use, in the order they first appear. Throws
/// std::invalid_argument when drivers on one interface disagree on its settings or share
/// a node id (naming both owners).
[[nodiscard]] std::vector<BusLoad> bus_budget(const std::vector<BusUse>& uses, double period_s);

/// "can0: 1860 bits per 1000 us cycle (2253 worst case), 225 % of 1000 kbit/s (limit 70 %)"
/// (the percentage is the worst case's).
[[nodiscard]] std::string load_line(const BusLoad& load);

/// For a bus over its limit: what would fit, one line per lever (another interface for a
/// driver's nodes, fewer mapped objects, TPDOs every n-th SYNC, a longer period, a higher
/// bitrate, and the combination of a split with a longer period), each with the load it
/// would give and whether it fits.
[[nodiscard]] std::vector<std::string> advice(const BusLoad& load);

}  // namespace rtms::drivers::can
