// The registry's `cia402` servo and `cia406` encoder: parameters → configs, and the
// CANopen bus they share. One parse per driver serves its check (the bus traffic it would
// put on its interface, nothing opened) and its open.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "factories.hpp"
#include "rtms/drivers/can/monitor.hpp"
#include "rtms/drivers/can/replay.hpp"
#include "rtms/drivers/can/socketcan.hpp"
#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/bus_budget.hpp"
#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/canopen/cia406.hpp"
#include "rtms/drivers/canopen/eds.hpp"
#include "rtms/drivers/canopen/plan_check.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/sim/factories.hpp"
#include "rtms/sim/virtual_bus.hpp"
#include "rtms/sim/virtual_rig.hpp"

namespace rtms::drivers::detail {

namespace {

using canopen::CanopenBus;

std::vector<long> integers(const Params& p, const std::string& key, std::size_t count,
                           const std::vector<long>& fallback, long lo, long hi) {
  std::vector<double> fb(fallback.begin(), fallback.end());
  const std::vector<double> v =
      p.numbers(key, count, fb, static_cast<double>(lo), static_cast<double>(hi));
  std::vector<long> out;
  for (const double d : v) {
    if (d != std::floor(d))
      throw ParamError(p.describe(key) + ": expected " + std::to_string(count) + " integers");
    out.push_back(static_cast<long>(d));
  }
  return out;
}

// The replay's filter of the master's own frames. The master's node id travels in the
// context pointer's value: the transport outlives every parameter the factory read.
bool own_frame(const can::CanFrame& f, const void* ctx) {
  return canopen::sent_by_master(f,
                                 static_cast<std::uint8_t>(reinterpret_cast<std::uintptr_t>(ctx)));
}

std::shared_ptr<DriverLog> driver_log(DriverContext& ctx) {
  return ctx.shared<DriverLog>(kDriverLogKey, [] { return std::make_shared<DriverLog>(); });
}

std::shared_ptr<rt::Clock> shared_clock(DriverContext& ctx) {
  return ctx.shared<rt::Clock>(canopen::kClockContextKey,
                               [] { return std::make_shared<rt::RealClock>(); });
}

// The bus parameters, read by both drivers: one parse for the check and the open.
struct BusParams {
  can::BusSettings settings;  ///< its interface: the first node's
  /// Each node's interface (the servo's `interface`: one name for all six, or one each).
  std::vector<std::string> interfaces;
  std::string transport;
  std::string replay_log;
  std::uint8_t master = 127;
  std::uint8_t sync_counter = 0;
  canopen::SyncPlacement sync_placement = canopen::SyncPlacement::kAfterRpdo;
  bool fd = false;
  // transport: sim (the virtual rig) only.
  std::int64_t sim_response_ns = 50 * rt::kNsPerUs;
  std::size_t sim_tx_queue_frames = can::InProcessBusConfig::kDefaultTxQueueFrames;
  std::int64_t sim_bus_off_after_ns = 0;
  std::int64_t sim_bus_restart_ns = 100 * rt::kNsPerMs;
};

// `nodes` > 1: `interface` may name one interface per node (the servo's drives on
// several buses; every other bus parameter holds for each of them).
BusParams bus_params(const Params& p, const DriverContext& ctx, std::size_t nodes = 1) {
  BusParams b;
  b.interfaces = nodes > 1 ? p.texts("interface", nodes, "can0")
                           : std::vector<std::string>{p.text("interface", "can0")};
  b.settings.interface = b.interfaces.front();
  b.transport = p.choice("transport", "socketcan", {"socketcan", "replay", "sim"});
  b.master = static_cast<std::uint8_t>(p.integer("master_node_id", 127, 1, 127));
  // 10 ms: the drives' watch on it (drive_master_timeout_ms, twice this at least) then
  // catches a dead master within 30 ms.
  b.settings.master_heartbeat_ms = p.number("master_heartbeat_ms", 10, 0, 65535);
  const long sync_counter = p.integer("sync_counter_overflow", 0, 0, 240);
  // Where the SYNC goes in the cycle (bus.hpp; docs/can-canopen.md "The cycle").
  b.sync_placement =
      p.choice("sync_placement", "after_rpdo", {"after_rpdo", "cycle_start"}) == "cycle_start"
          ? canopen::SyncPlacement::kCycleStart
          : canopen::SyncPlacement::kAfterRpdo;
  b.fd = p.flag("fd", false);
  // Classic CAN's arbitration phase runs at 1 Mbit/s at most (ISO 11898-2); the kernel
  // sets the interface's bitrate (ip link), this one is what the budget counts with.
  b.settings.bitrate_bps = static_cast<std::uint32_t>(
      p.integer("bitrate", can::kDefaultBitrateBps, 10'000, can::kDefaultBitrateBps));
  b.settings.max_bus_load = p.number("max_bus_load", can::kDefaultMaxBusLoad, 0.01, 1.0);
  b.replay_log = b.transport == "replay" ? ctx.resolve(p.required_text("replay_log")) : "";
  if (b.transport == "sim") {
    b.sim_response_ns = rt::s_to_ns(p.number("sim_response_us", 50, 1, 10000) * 1e-6);
    b.sim_tx_queue_frames = static_cast<std::size_t>(
        p.integer("sim_tx_queue_frames", can::InProcessBusConfig::kDefaultTxQueueFrames, 1,
                  can::InProcessEndpoint::kMaxTxQueueFrames));
    // Fault injection: bus-off this long after the first SYNC (≈ the arm's time, as the
    // sim servo's fault_at_s), restarted after sim_bus_restart_ms (0: stays off).
    b.sim_bus_off_after_ns = rt::s_to_ns(p.number("sim_bus_off_at_s", 0, 0, 1e6));
    b.sim_bus_restart_ns = rt::ms_to_ns(p.number("sim_bus_restart_ms", 100, 0, 60000));
  }
  if (sync_counter == 1)
    throw ParamError(p.describe("sync_counter_overflow") + ": expected 0 (no counter) or 2…240");
  b.sync_counter = static_cast<std::uint8_t>(sync_counter);
  b.settings.sync_counter = sync_counter != 0;
  return b;
}

// What the executive learns about one interface (can/monitor.hpp): the master's counts
// from the CanopenBus, the load from the virtual rig's wire, and the recording.
class Monitor final : public can::BusMonitor {
 public:
  Monitor(std::shared_ptr<CanopenBus> bus, std::shared_ptr<can::VirtualBus> rig,
          can::RecordingTransport* recorder, std::string interface, std::uint32_t bitrate)
      : bus_(std::move(bus)),
        rig_(std::move(rig)),
        recorder_(recorder),
        interface_(std::move(interface)),
        bitrate_(bitrate) {}
  [[nodiscard]] can::BusReport report() const override {
    can::BusReport r;
    r.interface = interface_;
    r.bitrate_bps = bitrate_;
    const canopen::BusHealth& h = bus_->health();
    r.tpdo_missing = h.tpdo_missing;
    r.tpdo_late = h.tpdo_late;
    r.rpdo_deadline_faults = h.rpdo_timeout_emcys;
    const rt::TimingHistogram& lat = bus_->tpdo_after_sync();
    r.tpdo_after_sync_count = lat.count();
    r.tpdo_after_sync_p50_us = rt::ns_to_us(lat.percentile_ns(0.5));
    r.tpdo_after_sync_p99_us = rt::ns_to_us(lat.percentile_ns(0.99));
    r.tpdo_after_sync_max_us = rt::ns_to_us(lat.max_ns());
    if (rig_) {
      const can::VirtualLoad l = rig_->load();
      r.timed = true;
      r.load_mean = l.mean;
      r.load_max = l.max;
      r.rpdo_gap_max_ms = static_cast<double>(l.rpdo_gap_max_ns) / 1e6;
      r.cycles = l.cycles;
      r.frames = l.frames;
      r.tx_queue_full = l.tx_queue_full;
      r.recording_dropped = l.recording_dropped;
    } else {
      const can::TransportCounters c = bus_->transport().counters();
      r.cycles = bus_->sync_cycles();
      r.frames = c.tx_frames + c.rx_frames;
      r.tx_queue_full = c.tx_no_buffers + c.tx_would_block;
      r.recording_dropped = recorder_ != nullptr ? recorder_->dropped() : 0;
    }
    return r;
  }
  [[nodiscard]] bool recording() const noexcept override {
    return recorder_ != nullptr || (rig_ && rig_->config().record);
  }
  bool pop_recorded(can::RecordedFrame& out) noexcept override {
    if (rig_) return rig_->pop_recorded(out);
    return recorder_ != nullptr && recorder_->pop(out);
  }
  [[nodiscard]] const std::string& interface() const noexcept override { return interface_; }

 private:
  std::shared_ptr<CanopenBus> bus_;
  std::shared_ptr<can::VirtualBus> rig_;
  can::RecordingTransport* recorder_;
  std::string interface_;
  std::uint32_t bitrate_;
};

// A transport and the recorder that copies its traffic (--record-can on a real bus or
// a replay): the recorder borrows the transport, this keeps both.
class RecordedTransport final : public can::Transport {
 public:
  RecordedTransport(std::unique_ptr<can::Transport> inner, const rt::Clock& clock)
      : inner_(std::move(inner)), rec_(*inner_, clock) {}
  can::SendResult send(const can::CanFrame& f) noexcept override { return rec_.send(f); }
  bool receive(can::TimedFrame& out) noexcept override { return rec_.receive(out); }
  void set_filters(std::span<const can::CanFilter> f) override { rec_.set_filters(f); }
  [[nodiscard]] can::TransportCounters counters() const noexcept override {
    return rec_.counters();
  }
  [[nodiscard]] bool fd_capable() const noexcept override { return rec_.fd_capable(); }
  [[nodiscard]] std::string_view name() const noexcept override { return rec_.name(); }
  can::RecordingTransport& recorder() noexcept { return rec_; }

 private:
  std::unique_ptr<can::Transport> inner_;
  can::RecordingTransport rec_;
};

canopen::BusConfig bus_config(const BusParams& b) {
  canopen::BusConfig bc;
  bc.master_node_id = b.master;
  bc.master_heartbeat_ns = rt::ms_to_ns(b.settings.master_heartbeat_ms);
  bc.sync_counter_overflow = b.sync_counter;
  bc.sync_placement = b.sync_placement;
  return bc;
}

// The bus the config check builds a driver on to lay out its start-up plan: its transport
// sends nothing and nothing is ever polled, so no interface opens and no frame leaves.
std::shared_ptr<CanopenBus> offline_bus(const BusParams& b) {
  auto clock = std::make_shared<rt::RealClock>();
  return std::make_shared<CanopenBus>(canopen::silent_transport(), *clock, bus_config(b), clock);
}

std::string virtual_bus_key(const std::string& interface) { return "virtual-bus:" + interface; }

// The first driver to open makes the bus (and registers its monitor), the second must
// agree with it.
std::shared_ptr<CanopenBus> shared_bus(const BusParams& b, const Params& p, DriverContext& ctx) {
  const std::string& interface = b.settings.interface;
  const std::uint8_t master = b.master;
  std::shared_ptr<rt::Clock> clock = shared_clock(ctx);
  auto bus = ctx.shared<CanopenBus>(canopen::bus_context_key(interface), [&] {
    std::unique_ptr<can::Transport> t;
    std::shared_ptr<can::VirtualBus> rig;
    can::RecordingTransport* recorder = nullptr;
    if (b.transport == "sim") {
      can::VirtualBusConfig vc;
      vc.interface = interface;
      vc.bitrate_bps = b.settings.bitrate_bps;
      vc.tx_queue_frames = b.sim_tx_queue_frames;
      vc.cycle_ns = rt::s_to_ns(ctx.period_s);
      vc.response_ns = b.sim_response_ns;
      vc.record = ctx.record_can;
      vc.bus_off_after_ns = b.sim_bus_off_after_ns;
      vc.bus_restart_ns = b.sim_bus_restart_ns;
      rig = ctx.shared<can::VirtualBus>(virtual_bus_key(interface), [&] {
        return std::make_shared<can::VirtualBus>(*clock, vc);
      });
      t = can::VirtualBus::master_transport(rig);
    } else if (b.transport == "replay") {
      auto records = can::read_candump_file(b.replay_log);
      // The log's first frame plays at open; the rest keep their spacing.
      const std::int64_t offset = records.empty() ? 0 : clock->now_ns() - records.front().t_ns;
      t = std::make_unique<can::ReplayTransport>(
          std::move(records), *clock, offset,
          can::OwnFrames{own_frame, reinterpret_cast<const void*>(std::uintptr_t{master})},
          interface);
    } else {
      can::SocketCanConfig sc;
      sc.interface = interface;
      sc.fd = b.fd;
      t = std::make_unique<can::SocketCanTransport>(sc);
    }
    if (ctx.record_can && !rig) {
      auto rt = std::make_unique<RecordedTransport>(std::move(t), *clock);
      recorder = &rt->recorder();
      t = std::move(rt);
    }
    auto made = std::make_shared<CanopenBus>(std::move(t), *clock, bus_config(b), clock);
    auto monitors = ctx.shared<can::BusMonitors>(
        can::kBusMonitorsKey, [] { return std::make_shared<can::BusMonitors>(); });
    monitors->list.push_back(
        std::make_shared<Monitor>(made, rig, recorder, interface, b.settings.bitrate_bps));
    return made;
  });
  if (bus->config().master_node_id != master)
    throw ParamError(p.describe("master_node_id") + ": " + std::to_string(master) + ", but " +
                     interface + " is already open with master node id " +
                     std::to_string(bus->config().master_node_id));
  if (bus->config().sync_placement != b.sync_placement)
    throw ParamError(p.describe("sync_placement") + ": " +
                     std::string(canopen::to_string(b.sync_placement)) + ", but " + interface +
                     " is already open with sync_placement " +
                     std::string(canopen::to_string(bus->config().sync_placement)));
  const bool rig_open = ctx.find<can::VirtualBus>(virtual_bus_key(interface)) != nullptr;
  if (rig_open != (b.transport == "sim"))
    throw ParamError(p.describe("transport") + ": " + b.transport + ", but " + interface +
                     " is already open with another transport");
  return bus;
}

// The drivers check their configs as a whole (node ids against each other and the bus);
// their messages name the field, the params path says where.
template <typename Fn>
auto rethrow_as_param_error(const Params& p, Fn&& fn) {
  try {
    return fn();
  } catch (const std::invalid_argument& e) {
    throw ParamError((p.path().empty() ? std::string() : p.path() + ": ") + e.what());
  }
}

canopen::ExpectedIdentity expected_identity(const Params& p) {
  canopen::ExpectedIdentity id;
  const auto read = [&](const char* key, std::optional<std::uint32_t>& out) {
    if (p.has(key)) out = static_cast<std::uint32_t>(p.integer(key, 0, 0, 4294967295L));
  };
  read("vendor_id", id.vendor_id);
  read("product_code", id.product_code);
  read("revision", id.revision);
  return id;
}

// sdo_writes: [{index: 0x2100, subindex: 1, size: 2, value: 5, axes: [2, 3]}, ...]; the
// config layer makes item i's fields "sdo_writes.i.field".
std::vector<canopen::ExtraSdoWrite> sdo_writes(const Params& p) {
  std::vector<canopen::ExtraSdoWrite> out;
  const std::size_t items = p.records("sdo_writes");
  for (std::size_t i = 0; i < items; ++i) {
    const std::string k = "sdo_writes." + std::to_string(i) + ".";
    if (!p.has(k + "index") || !p.has(k + "size") || !p.has(k + "value"))
      throw ParamError(p.describe(k + "index") +
                       ": each sdo_writes item needs index, size and value (subindex and axes "
                       "are optional)");
    canopen::ExtraSdoWrite w;
    w.index = static_cast<std::uint16_t>(p.integer(k + "index", 0, 0x1000, 0xFFFF));
    w.sub = static_cast<std::uint8_t>(p.integer(k + "subindex", 0, 0, 255));
    const long size = p.integer(k + "size", 4, 1, 4);
    if (size == 3) throw ParamError(p.describe(k + "size") + ": expected 1, 2 or 4 bytes");
    w.size = static_cast<std::uint8_t>(size);
    const long max = size == 4 ? 4294967295L : (1L << (8 * size)) - 1;
    w.value = static_cast<std::uint32_t>(p.integer(k + "value", 0, 0, max));
    if (p.has(k + "axes")) {
      w.axes = 0;
      for (const double a : p.number_list(k + "axes", 1, 6)) {
        if (a != std::floor(a)) throw ParamError(p.describe(k + "axes") + ": axes are 1…6");
        w.axes |= 1U << (static_cast<unsigned>(a) - 1);
      }
    }
    out.push_back(w);
  }
  return out;
}

// EMCY codes the rig's devices send as warnings (from their manuals): 0x0001…0xFFFF.
std::vector<std::uint16_t> emcy_warnings(const Params& p) {
  std::vector<std::uint16_t> out;
  for (const long code : p.integer_list("emcy_warnings", 1, 0xFFFF))
    out.push_back(static_cast<std::uint16_t>(code));
  return out;
}

// eds: PATH (every node's) or [P1, …, P6] (null or "" for a node without one), relative
// to the config's folder as every file parameter is; a file named twice is read once.
template <std::size_t N>
std::array<std::shared_ptr<const canopen::EdsDevice>, N> node_eds(const Params& p,
                                                                  const DriverContext& ctx) {
  std::array<std::shared_ptr<const canopen::EdsDevice>, N> out{};
  std::map<std::string, std::shared_ptr<const canopen::EdsDevice>> read;
  const std::vector<std::string> paths = p.texts("eds", N);
  for (std::size_t i = 0; i < paths.size(); ++i) {
    if (paths[i].empty()) continue;
    const std::string path = ctx.resolve(paths[i]);
    auto& eds = read[path];
    if (!eds) {
      try {
        eds = std::make_shared<const canopen::EdsDevice>(canopen::read_eds(path));
      } catch (const canopen::EdsError& e) {
        throw ParamError(p.describe("eds") + ": " + e.what());
      }
    }
    out[i] = eds;
  }
  return out;
}

// The simulated drives' speed loop (transport: sim): their factory P loop unless the
// config tunes it.
VirtualDriveTuning drive_tuning_params(const Params& p) {
  VirtualDriveTuning t;
  const auto gain = p.numbers("sim_speed_gain_nms", 6, std::vector<double>(6, 20.0), 1e-3, 1e6);
  const auto ti = p.numbers("sim_speed_integral_ms", 6, std::vector<double>(6, 0.0), 0.0, 10000.0);
  for (std::size_t i = 0; i < 6; ++i) {
    t.speed_gain_nms[static_cast<Eigen::Index>(i)] = gain[i];
    t.speed_integral_ms[static_cast<Eigen::Index>(i)] = ti[i];
  }
  return t;
}

canopen::Cia402Config cia402_config(const Params& p, const DriverContext& ctx) {
  canopen::Cia402Config c;
  const auto nodes = integers(p, "node_ids", 6, {1, 2, 3, 4, 5, 6}, 1, 127);
  const auto counts = p.numbers("counts_per_rev", 6, std::vector<double>(6, 131072.0), 1, 1e12);
  const auto gear = p.numbers("gear_ratio", 6, std::vector<double>(6, 1.0), 1e-6, 1e6);
  // Left out: each drive's own 0x6076 is used (and logged). Given: 0x6076 must agree.
  const bool rated_from_drive = !p.has("rated_torque_nm");
  const auto rated = p.numbers("rated_torque_nm", 6, std::vector<double>(6, 1.0), 1e-6, 1e6);
  const auto dir = integers(p, "direction", 6, {1, 1, 1, 1, 1, 1}, -1, 1);
  const auto offset = p.numbers("offset_counts", 6, std::vector<double>(6, 0.0), -9.0e15, 9.0e15);
  for (std::size_t i = 0; i < 6; ++i) {
    c.node_ids[i] = static_cast<std::uint8_t>(nodes[i]);
    c.scale[i].counts_per_rev = counts[i];
    c.scale[i].gear_ratio = gear[i];
    c.scale[i].rated_torque_nm = rated[i];
    if (dir[i] == 0)
      throw ParamError(p.describe("direction") + ": expected +1 or -1 for each axis");
    c.scale[i].direction = static_cast<double>(dir[i]);
    c.scale[i].offset_counts = std::llround(offset[i]);
    c.rated_torque_from_drive[i] = rated_from_drive;
  }
  c.identity = expected_identity(p);
  c.rated_torque_tolerance = p.number("rated_torque_tolerance", 0.02, 0, 0.5);
  c.rated_torque_units_per_nm =
      p.choice("rated_torque_unit", "mNm", {"mNm", "uNm"}) == "uNm" ? 1e6 : 1000.0;
  c.quick_stop_option = static_cast<std::int16_t>(p.integer("quick_stop_option", 6, -32768, 32767));
  const auto decel = p.numbers("quick_stop_decel_rad_s2", 6, std::vector<double>(6, 10.0), 0, 1e6);
  const auto engage = p.numbers("brake_engage_ms", 6, std::vector<double>(6, 50.0), -1, 10000);
  for (std::size_t i = 0; i < 6; ++i) {
    c.quick_stop_decel_rad_s2[i] = decel[i];
    c.brake_engage_ms[i] = engage[i];
  }
  c.fault_reaction_option =
      static_cast<std::int16_t>(p.integer("fault_reaction_option", 2, -32768, 32767));
  c.torque_slope_permille_s =
      static_cast<std::uint32_t>(p.integer("torque_slope_permille_s", 10000, 0, 4294967295L));
  const auto speed =
      integers(p, "max_motor_speed_rpm", 6, {6000, 6000, 6000, 6000, 6000, 6000}, 0, 1000000);
  for (std::size_t i = 0; i < 6; ++i)
    c.max_motor_speed_rpm[i] = static_cast<std::uint32_t>(speed[i]);
  c.sdo_writes = sdo_writes(p);
  c.max_torque_permille =
      static_cast<std::uint16_t>(p.integer("max_torque_permille", 1000, 1, 32767));
  c.sdo_timeout_ns = rt::ms_to_ns(p.number("sdo_timeout_ms", 100, 1, 60000));
  c.boot_timeout_ns = rt::ms_to_ns(p.number("boot_timeout_ms", 10000, 1, 600000));
  c.boot_retries = static_cast<std::uint32_t>(p.integer("boot_retries", 2, 0, 100));
  c.state_timeout_ns = rt::ms_to_ns(p.number("state_timeout_ms", 100, 1, 60000));
  c.enable_step_timeout_ns = rt::ms_to_ns(p.number("enable_step_timeout_ms", 2000, 1, 600000));
  c.heartbeat_period_ms =
      static_cast<std::uint16_t>(p.integer("heartbeat_period_ms", 100, 1, 65535));
  c.heartbeat_timeout_ns = rt::ms_to_ns(p.number("heartbeat_timeout_ms", 350, 1, 600000));
  c.drive_master_timeout_ms =
      static_cast<std::uint16_t>(p.integer("drive_master_timeout_ms", 30, 0, 65535));
  c.rpdo_deadline_ms = static_cast<std::uint16_t>(p.integer("rpdo_deadline_ms", 10, 0, 65535));
  c.abort_connection_option = static_cast<std::int16_t>(
      p.integer("abort_connection_option", canopen::od402::kAbortQuickStop, -32768, 3));
  c.comm_error_behaviour = static_cast<std::uint8_t>(p.integer("comm_error_behaviour", 0, 0, 2));
  c.shutdown_option = static_cast<std::int16_t>(p.integer("shutdown_option", 1, -32768, 1));
  c.disable_operation_option =
      static_cast<std::int16_t>(p.integer("disable_operation_option", 1, -32768, 1));
  c.unused_pdos_off = p.flag("unused_pdos_off", true);
  c.tpdo_fault_cycles = static_cast<std::uint32_t>(p.integer("tpdo_fault_cycles", 3, 2, 1000));
  c.follow_fault_cycles = static_cast<std::uint32_t>(p.integer("follow_fault_cycles", 5, 0, 1000));
  c.emcy_warnings = emcy_warnings(p);
  c.cycle_period_us = static_cast<std::uint32_t>(std::llround(ctx.period_s * 1e6));
  c.eds = node_eds<canopen::kAxes>(p, ctx);
  const double master_heartbeat_ms =
      bus_params(p, ctx, canopen::kAxes).settings.master_heartbeat_ms;
  rethrow_as_param_error(p, [&] { c.validate(rt::ms_to_ns(master_heartbeat_ms)); });
  return c;
}

canopen::Cia406Config cia406_config(const Params& p) {
  canopen::Cia406Config c;
  const auto nodes = integers(p, "node_ids", 6, {11, 12, 13, 14, 15, 16}, 1, 127);
  // counts_per_rev and range_counts left out: each encoder's 0x6001/0x6002 are used.
  const bool counts_from_device = !p.has("counts_per_rev");
  const bool range_from_device = !p.has("range_counts");
  const auto counts = p.numbers("counts_per_rev", 6, std::vector<double>(6, 262144.0), 1, 1e12);
  const auto gear = p.numbers("gear_ratio", 6, std::vector<double>(6, 1.0), 1e-6, 1e6);
  const auto dir = integers(p, "direction", 6, {1, 1, 1, 1, 1, 1}, -1, 1);
  const auto offset = p.numbers("offset_counts", 6, std::vector<double>(6, 0.0), 0, 4294967295.0);
  const auto range = p.numbers("range_counts", 6, std::vector<double>(6, 0.0), 0, 4294967296.0);
  for (std::size_t i = 0; i < 6; ++i) {
    c.node_ids[i] = static_cast<std::uint8_t>(nodes[i]);
    c.scale[i].counts_per_rev = counts[i];
    c.scale[i].gear_ratio = gear[i];
    if (dir[i] == 0)
      throw ParamError(p.describe("direction") + ": expected +1 or -1 for each encoder");
    c.scale[i].direction = static_cast<double>(dir[i]);
    c.scale[i].offset_counts = std::llround(offset[i]);
    c.scale[i].range_counts = static_cast<std::uint64_t>(std::llround(range[i]));
    c.counts_per_rev_from_device[i] = counts_from_device;
    c.range_from_device[i] = range_from_device;
  }
  c.identity = expected_identity(p);
  c.map_alarms = p.flag("map_alarms", false);
  c.alarm_poll_ns = rt::ms_to_ns(p.number("alarm_poll_ms", 100, 10, 60000));
  c.retry_initial_ns = rt::ms_to_ns(p.number("retry_initial_ms", 100, 1, 60000));
  c.retry_max_ns = rt::ms_to_ns(p.number("retry_max_ms", 5000, 1, 600000));
  c.sdo_timeout_ns = rt::ms_to_ns(p.number("sdo_timeout_ms", 100, 1, 60000));
  c.boot_timeout_ns = rt::ms_to_ns(p.number("boot_timeout_ms", 10000, 1, 600000));
  c.boot_retries = static_cast<std::uint32_t>(p.integer("boot_retries", 2, 0, 100));
  c.heartbeat_period_ms =
      static_cast<std::uint16_t>(p.integer("heartbeat_period_ms", 100, 1, 65535));
  c.heartbeat_timeout_ns = rt::ms_to_ns(p.number("heartbeat_timeout_ms", 350, 1, 600000));
  c.tpdo_fault_cycles = static_cast<std::uint32_t>(p.integer("tpdo_fault_cycles", 3, 2, 1000));
  c.emcy_warnings = emcy_warnings(p);
  c.unused_pdos_off = p.flag("unused_pdos_off", true);
  c.guard_time_ms = static_cast<std::uint16_t>(p.integer("guard_time_ms", 100, 0, 65535));
  c.life_time_factor = static_cast<std::uint8_t>(p.integer("life_time_factor", 3, 2, 255));
  const std::string code = p.choice("code_sequence", "device", {"device", "cw", "ccw"});
  c.code_sequence = code == "cw"    ? canopen::CodeSequence::kCw
                    : code == "ccw" ? canopen::CodeSequence::kCcw
                                    : canopen::CodeSequence::kDevice;
  const std::string scaling = p.choice("scaling", "device", {"device", "on", "off"});
  c.scaling = scaling == "on"    ? canopen::Scaling::kOn
              : scaling == "off" ? canopen::Scaling::kOff
                                 : canopen::Scaling::kDevice;
  rethrow_as_param_error(p, [&] { c.validate(); });
  return c;
}

// The encoders' config with each node's EDS (the rest is cia406_config's).
canopen::Cia406Config encoder_config(const Params& p, const DriverContext& ctx) {
  canopen::Cia406Config c = cia406_config(p);
  c.eds = node_eds<canopen::kEncoders>(p, ctx);
  return c;
}

template <std::size_t N>
std::vector<std::uint8_t> node_list(const std::array<std::uint8_t, N>& ids) {
  return {ids.begin(), ids.end()};
}

can::BusUse bus_use(const BusParams& b, const Params& p, can::NodeGroup nodes) {
  nodes.owner = p.path();
  return {b.settings, p.path(), std::move(nodes)};
}

// The interfaces of `b`, each once, in the order of their first node.
std::vector<std::string> distinct_interfaces(const BusParams& b) {
  std::vector<std::string> out;
  for (const std::string& i : b.interfaces)
    if (std::find(out.begin(), out.end(), i) == out.end()) out.push_back(i);
  return out;
}

// `b` for one of its interfaces.
BusParams on_interface(BusParams b, const std::string& interface) {
  b.settings.interface = interface;
  return b;
}

// The servo's buses for the config check (offline_bus): one a distinct interface, shared
// by the axes on it as the servo's real buses are.
canopen::Cia402Servo::AxisBuses offline_buses(const BusParams& b) {
  canopen::Cia402Servo::AxisBuses out;
  std::map<std::string, std::shared_ptr<CanopenBus>> made;
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    auto& bus = made[b.interfaces[i]];
    if (!bus) bus = offline_bus(on_interface(b, b.interfaces[i]));
    out[i] = bus;
  }
  return out;
}

// What the servo puts on each of its interfaces: the drives there, one group per bus.
std::vector<can::BusUse> drive_bus_uses(const BusParams& b, const Params& p,
                                        const canopen::Cia402Config& c) {
  std::vector<can::BusUse> out;
  for (const std::string& interface : distinct_interfaces(b)) {
    can::NodeGroup g;
    g.kind = "drive";
    g.rpdo_bytes = canopen::cia402_rpdo_layout().bytes();
    for (std::size_t i = 0; i < canopen::kAxes; ++i) {
      if (b.interfaces[i] != interface) continue;
      g.node_ids.push_back(c.node_ids[i]);
      // A drive whose EDS types 0x6071 as 32 bits takes the 6-byte RPDO (CiA 402's
      // INTEGER16 otherwise; without an EDS, a drive that refuses it is told apart only at
      // start-up, which logs the 32-bit mapping).
      const canopen::EdsEntry* t = c.eds[i] ? c.eds[i]->find(0x6071, 0) : nullptr;
      if (t != nullptr && t->size_bytes() == 4)
        g.rpdo_bytes = std::max(g.rpdo_bytes, canopen::cia402_rpdo_layout_32().bytes());
    }
    g.tpdo_bytes = canopen::cia402_tpdo_layout().bytes();
    g.heartbeat_period_ms = c.heartbeat_period_ms;
    out.push_back(bus_use(on_interface(b, interface), p, std::move(g)));
  }
  return out;
}

// The virtual rig's motors as wired (sim_direction, default +1 each): the simulated
// drives keep it whatever `direction` says, so a `direction` that differs is a sign
// error as on a real rig, and the jog's direction check (rtms-slave --jog) finds it.
canopen::Cia402Config sim_wiring(const Params& p, canopen::Cia402Config c) {
  const auto dir = integers(p, "sim_direction", 6, {1, 1, 1, 1, 1, 1}, -1, 1);
  for (std::size_t i = 0; i < 6; ++i) {
    if (dir[i] == 0)
      throw ParamError(p.describe("sim_direction") + ": expected +1 or -1 for each axis");
    c.scale[i].direction = static_cast<double>(dir[i]);
  }
  return c;
}

// What a config does about each object the drives' start-up writes (plan_check.hpp): the
// key that sets it, and what the start-up does when a drive lacks it (or how to avoid
// the write). "loop." keys are the config's own, not the driver's.
std::vector<canopen::ObjectKey> cia402_keys(const canopen::Cia402Config& c) {
  std::vector<canopen::ObjectKey> k = {
      {0x6007, 0, "abort_connection_option",
       "the drive keeps its own reaction to a communication error (logged at start-up)"},
      {0x1029, 1, "comm_error_behaviour", "the drive keeps its own NMT state on an error"},
      {0x605B, 0, "shutdown_option", "the drive keeps its own shutdown reaction"},
      {0x605C, 0, "disable_operation_option", "the drive keeps its own disable reaction"},
      {0x6072, 0, "max_torque_permille", "a drive with a max torque (0x6072)"},
      {0x1006, 0, "loop.period_us", ""},
      {0x60C2, 1, "loop.period_us", "the drive takes its cycle from 0x1006",
       "loop.period_us: a period the drive accepts (its periods line)"},
      {0x60C2, 2, "loop.period_us", "the drive takes its cycle from 0x1006",
       "loop.period_us: a period the drive accepts (its periods line)"},
      {0x605A, 0, "quick_stop_option", "a drive with a quick stop option code (0x605A)"},
      {0x605E, 0, "fault_reaction_option", "a drive with a fault reaction option (0x605E)"},
      {0x6087, 0, "torque_slope_permille_s",
       "torque_slope_permille_s: 0 (not written: the drive's own slope)"},
      {0x6080, 0, "max_motor_speed_rpm",
       "max_motor_speed_rpm: 0 for this axis (not written: the drive's own limit)"},
      {0x6085, 0, "quick_stop_decel_rad_s2",
       "quick_stop_decel_rad_s2: 0 for this axis (not written: the drive's own quick-stop ramp)"},
      {0x60FE, 2, "brake_engage_ms",
       "rtms cannot command this drive's brake: its brake commands fail and a stop waits "
       "brake_timeout; brake_engage_ms: -1 says rtms does not command the brakes"},
      {0x1017, 0, "heartbeat_period_ms", "a drive with a heartbeat producer (0x1017)"},
      {0x1016, 1, "drive_master_timeout_ms",
       "drive_master_timeout_ms: 0 (the drive then does not watch the master's heartbeat)",
       "the entry is the master's node id (bits 16-23, CiA 301) and the time: limits that leave "
       "no room for the node id refuse every entry; drive_master_timeout_ms: 0 (the drive then "
       "does not watch the master's heartbeat), or, where the drive's manual says it takes the "
       "entry, an EDS with the limit corrected"},
      {0x1400, 5, "rpdo_deadline_ms",
       "no RPDO deadline: the heartbeat consumer (0x1016, drive_master_timeout_ms) catches a "
       "dead master"},
      {0x6076, 0, "rated_torque_nm", "the config's rated_torque_nm scales the torques"},
  };
  for (std::uint16_t n = 1; n < 4; ++n)
    for (const std::uint16_t base : {std::uint16_t{0x1400}, std::uint16_t{0x1800}})
      k.push_back({static_cast<std::uint16_t>(base + n), 1, "unused_pdos_off",
                   "the device has no such PDO: nothing to switch off"});
  for (const canopen::ExtraSdoWrite& w : c.sdo_writes)
    k.push_back({w.index, w.sub, "sdo_writes",
                 "take the item for this object out of sdo_writes (or a drive that has it)"});
  return k;
}

std::vector<canopen::ObjectKey> cia406_keys() {
  std::vector<canopen::ObjectKey> k = {
      {0x6001, 0, "counts_per_rev", "counts_per_rev from the config (required then)"},
      {0x6002, 0, "range_counts", "range_counts from the config, else the whole 32 bits"},
      {0x6200, 0, "unused_pdos_off", "the encoder has no cyclic timer: nothing to switch off"},
      {0x1017, 0, "heartbeat_period_ms", "an encoder with a heartbeat producer (0x1017)"},
  };
  for (std::uint16_t n = 1; n < 4; ++n)
    for (const std::uint16_t base : {std::uint16_t{0x1400}, std::uint16_t{0x1800}})
      k.push_back({static_cast<std::uint16_t>(base + n), 1, "unused_pdos_off",
                   "the device has no such PDO: nothing to switch off"});
  return k;
}

struct PlanSpec {
  std::string what;    // "cia402 axis"
  std::string plural;  // "cia402 axes"
  std::uint16_t profile = 0;
  canopen::ExpectedIdentity identity;
  std::vector<canopen::ObjectKey> keys;
  // A drive's rules beyond the plan's steps (errors appended), and its extra lines.
  std::function<void(std::size_t, const canopen::EdsDevice&, std::vector<std::string>&,
                     std::vector<std::string>&)>
      extra;
  // What a node's own dictionary adds to the keys' fixes.
  std::function<void(const canopen::EdsDevice&, std::vector<canopen::ObjectKey>&)> node_keys;
  // What the driver decided for node i (mode, sizes, period), printed under its header.
  std::function<std::string(std::size_t)> describe = {};
  // Node i's EDS refused by the driver before any step ("": planned), its plan error.
  std::vector<std::string> refused = {};
};

std::string step_count_line(const canopen::PlanReport& r) {
  std::size_t ok = 0, errors = 0, alternatives = 0, unchecked = 0, not_reached = 0;
  for (const auto& s : r.steps) {
    switch (s.verdict) {
      case canopen::StepVerdict::kOk:
        ++ok;
        break;
      case canopen::StepVerdict::kError:
        ++errors;
        break;
      case canopen::StepVerdict::kAlternative:
        ++alternatives;
        break;
      case canopen::StepVerdict::kUnchecked:
        ++unchecked;
        break;
      case canopen::StepVerdict::kNotReached:
        ++not_reached;
        break;
      case canopen::StepVerdict::kNote:
        break;
    }
  }
  return std::to_string(r.steps.size()) + " steps: " + std::to_string(ok) + " ok, " +
         std::to_string(r.notes) + " notes, " + std::to_string(errors) + " errors, " +
         std::to_string(alternatives) + " on branches the drive's answers decide (checked as " +
         "alternatives), " + std::to_string(unchecked) + " the driver's checks and jumps, " +
         std::to_string(not_reached) + " not reached";
}

// "cia402: axis 1 (node 1, EDS x.eds): 0x6071 …" → "0x6071 …": the label says the rest.
std::string without_driver_prefix(const std::string& what) {
  const std::size_t end = what.find("): ");
  return what.rfind("cia402: axis ", 0) == 0 && end != std::string::npos ? what.substr(end + 3)
                                                                         : what;
}

// Each node's start-up plan, as the driver lays it out, held against the node's EDS.
template <typename Driver, std::size_t N>
void check_plans(DriverCheck& out, const Params& p, const Driver& d,
                 const std::array<std::shared_ptr<const canopen::EdsDevice>, N>& eds,
                 const PlanSpec& spec) {
  std::string without, without_nodes;
  std::size_t without_steps = 0;
  for (std::size_t i = 0; i < N; ++i) {
    const canopen::NodeStartup& st = d.startup(i);
    const std::string label =
        spec.what + " " + std::to_string(i + 1) + " (node " + std::to_string(st.node()) + ")";
    if (!eds[i]) {
      if (without.empty()) without_steps = st.step_count();
      without += (without.empty() ? "" : ", ") + std::to_string(i + 1);
      without_nodes += (without_nodes.empty() ? "" : ", ") + std::to_string(st.node());
      continue;
    }
    const canopen::EdsDevice& e = *eds[i];
    const std::string against = p.path() + ": " + label + " against " + e.file + " (" +
                                e.vendor_name + " " + e.product_name + "): ";
    if (i < spec.refused.size() && !spec.refused[i].empty()) {
      out.plan_lines.push_back(against + "refused before any step: " + spec.refused[i]);
      out.plan_errors.push_back(p.path() + ": " + label + ": " + spec.refused[i]);
      continue;
    }
    std::vector<canopen::ObjectKey> keys = spec.keys;
    if (spec.node_keys) spec.node_keys(e, keys);
    const canopen::PlanReport r =
        canopen::check_plan({&st, &e, label, p.path(), spec.profile, spec.identity, keys});
    out.plan_lines.push_back(against + step_count_line(r));
    if (spec.describe) out.plan_lines.push_back("  plan: " + spec.describe(i));
    for (const auto& s : r.steps) out.plan_lines.push_back("  " + s.line);
    out.plan_errors.insert(out.plan_errors.end(), r.errors.begin(), r.errors.end());
    if (spec.extra) spec.extra(i, e, out.plan_lines, out.plan_errors);
  }
  if (!without.empty())
    out.plan_lines.push_back(
        p.path() + ": " + spec.plural + " " + without + " (nodes " + without_nodes + ", " +
        std::to_string(without_steps) +
        " start-up steps each): no eds: their plans are not checked against a dictionary — whether "
        "each "
        "object exists, is readable or writable, takes the value written, and maps as the PDOs "
        "map it shows only at start-up, from the devices' answers" +
        (spec.profile == canopen::od301::kProfileDrive ? "; the periods 0x60C2 accepts are unknown"
                                                       : ""));
}

// What the start-up writes to 0x60C2 for the loop period (the constructor refused an
// EDS that leaves no pair for it).
std::string period_written(const canopen::Cia402Config& c, const canopen::EdsDevice& e) {
  const auto pair = canopen::interpolation_period(c.cycle_period_us, e);
  if (!pair) return "0x60C2 not written (the drive's cycle is 0x1006's)";
  return "0x60C2 = " + std::to_string(pair->value) + " × 10^" + std::to_string(pair->index) + " s";
}

// The drives' rules beyond the steps: a rated torque taken from a drive that has none,
// a dead master nothing catches, and the periods 0x60C2 accepts (cia402's
// accepted_periods, the start-up's own reading of the EDS's limits).
PlanSpec cia402_spec(const canopen::Cia402Config& c, const std::string& path,
                     const canopen::Cia402Servo& servo) {
  PlanSpec spec{"cia402 axis",
                "cia402 axes",
                canopen::od301::kProfileDrive,
                c.identity,
                cia402_keys(c),
                {},
                {}};
  // 0x60C2 out of the drive's limits: the fix is a period it accepts.
  spec.node_keys = [](const canopen::EdsDevice& e, std::vector<canopen::ObjectKey>& keys) {
    for (canopen::ObjectKey& k : keys)
      if (k.index == canopen::od402::kInterpolationTimePeriod)
        k.range_fix = "loop.period_us: a period the drive takes — " + canopen::accepted_periods(e);
  };
  spec.describe = [&servo](std::size_t i) { return canopen::describe(servo.plan(i)); };
  spec.extra = [&c, path](std::size_t i, const canopen::EdsDevice& e,
                          std::vector<std::string>& lines, std::vector<std::string>& errors) {
    const std::string label = path + ": cia402 axis " + std::to_string(i + 1) + " (node " +
                              std::to_string(c.node_ids[i]) + ")";
    if (c.rated_torque_from_drive[i] && e.find(canopen::od402::kRatedTorque, 0) == nullptr)
      errors.push_back(label +
                       ": 0x6076:00 motor rated torque: not in the EDS, and the config leaves "
                       "rated_torque_nm out to take it from the drive: the start-up would refuse "
                       "(nothing to scale torques with); fix: " +
                       path + ".rated_torque_nm: the motor's rated torque in N·m, per axis");
    // A dead master is caught by the RPDO deadline or the heartbeat consumer, whichever
    // the drive has: with neither, it keeps its last torque until something else acts.
    const bool deadline = c.rpdo_deadline_ms > 0 && e.find(0x1400, 5) != nullptr;
    const bool consumer = c.drive_master_timeout_ms > 0 && e.find(0x1016, 1) != nullptr;
    if (!deadline && !consumer)
      lines.push_back("  warning: a dead master: the drive has no RPDO deadline (0x1400:05) and " +
                      std::string(e.find(0x1016, 1) == nullptr
                                      ? "no heartbeat consumer (0x1016)"
                                      : "drive_master_timeout_ms is 0 (0x1016 not written)") +
                      ": nothing makes it stop by itself if rtms dies (0x6007 has no trigger); "
                      "a hardware watchdog or the safe torque off must");
    lines.push_back(
        "  periods (from the EDS's 0x60C2:1/:2 limits): " + canopen::accepted_periods(e) +
        "; loop.period_us " + std::to_string(c.cycle_period_us) + ": " + period_written(c, e));
  };
  return spec;
}

}  // namespace

DriverCheck check_cia402_servo(const Params& p, DriverContext& ctx) {
  // For the cia402 encoder checked after it: its positions come from this servo.
  (void)ctx.shared<canopen::Cia402PositionLink>(canopen::kPositionsContextKey, [] {
    return std::make_shared<canopen::Cia402PositionLink>();
  });
  const canopen::Cia402Config c = cia402_config(p, ctx);
  const BusParams b = bus_params(p, ctx, canopen::kAxes);
  if (b.transport == "sim") {
    (void)sim_arm_config(p, ctx, "sim_");
    (void)drive_fault_params(p, "sim_");
    (void)sim_wiring(p, c);
    (void)drive_tuning_params(p);
  }
  DriverCheck out{drive_bus_uses(b, p, c), {}, {}};
  // The plan as the driver lays it out, on buses that send nothing: one a distinct
  // interface, as the servo has them. An EDS the start-up cannot run on (no mappable
  // target torque, no torque mode, no 0x60C2 pair for the period) makes the constructor
  // refuse it: each axis's EDS is tried alone, a refusal is that node's plan error (exit
  // 2), and the other nodes' plans are checked.
  canopen::Cia402Config planned = c;
  planned.eds.fill(nullptr);
  (void)rethrow_as_param_error(
      p, [&] { return std::make_unique<canopen::Cia402Servo>(offline_buses(b), planned); });
  std::vector<std::string> refused(canopen::kAxes);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    if (!c.eds[i]) continue;
    canopen::Cia402Config one = planned;
    one.eds[i] = c.eds[i];
    try {
      (void)canopen::Cia402Servo(offline_buses(b), one);
      planned.eds[i] = c.eds[i];
    } catch (const std::invalid_argument& e) {
      refused[i] = without_driver_prefix(e.what());
    }
  }
  const auto servo = rethrow_as_param_error(
      p, [&] { return std::make_unique<canopen::Cia402Servo>(offline_buses(b), planned); });
  PlanSpec spec = cia402_spec(c, p.path(), *servo);
  spec.refused = std::move(refused);
  check_plans(out, p, *servo, c.eds, spec);
  return out;
}

DriverCheck check_cia406_encoder(const Params& p, DriverContext& ctx) {
  const canopen::Cia406Config c = encoder_config(p, ctx);
  const BusParams b = bus_params(p, ctx);
  if (b.transport == "sim") (void)sim_arm_config(p, ctx, "sim_");
  can::NodeGroup g;
  g.kind = "encoder";
  g.node_ids = node_list(c.node_ids);
  g.tpdo_bytes = canopen::cia406_tpdo_layout(c.map_alarms).bytes();
  if (c.map_alarms) {
    g.tpdo_bytes_reduced = canopen::cia406_tpdo_layout(false).bytes();
    g.reduce_with = "map_alarms: false";
  }
  g.heartbeat_period_ms = c.heartbeat_period_ms;
  // An encoder without a heartbeat producer is guarded instead (unless its EDS has one).
  const bool may_be_guarded = std::any_of(c.eds.begin(), c.eds.end(), [](const auto& e) {
    return e == nullptr || !e->has_object(canopen::od301::kProducerHeartbeat);
  });
  if (may_be_guarded) g.guard_time_ms = c.guard_time_ms;
  // Alarms not in the TPDO are read by SDO: one object every alarm_poll_ms / 2.
  if (!c.map_alarms) g.sdo_read_period_ms = rt::ns_to_ms(c.alarm_poll_ns) / 2.0;
  DriverCheck out{{bus_use(b, p, std::move(g))}, {}, {}};
  const auto encoder = rethrow_as_param_error(
      p, [&] { return std::make_unique<canopen::Cia406Encoder>(offline_bus(b), c); });
  check_plans(out, p, *encoder, c.eds,
              {"cia406 encoder",
               "cia406 encoders",
               canopen::od301::kProfileEncoder,
               c.identity,
               cia406_keys(),
               {},
               {}});
  return out;
}

DriverCheck check_cia402_encoder(const Params& p, DriverContext& ctx) {
  if (!ctx.find<canopen::Cia402PositionLink>(canopen::kPositionsContextKey))
    throw ParamError(p.path() +
                     ": the cia402 encoder is the cia402 servo's drives' own positions (0x6064): "
                     "drivers.servo must be the cia402, or take another encoder (cia406)");
  // Nothing of its own on a bus: the check of its objects is the servo's.
  DriverCheck out;
  out.plan_lines.push_back(p.path() +
                           ": cia402 encoder: the servo's drives' own positions (0x6064 in each "
                           "drive's TPDO1): no node or start-up of its own, its objects are held "
                           "against the drives' eds with the servo's plan");
  return out;
}

std::unique_ptr<Servo> make_cia402_servo(const Params& p, DriverContext& ctx) {
  const canopen::Cia402Config c = cia402_config(p, ctx);
  const BusParams b = bus_params(p, ctx, canopen::kAxes);
  canopen::Cia402Servo::AxisBuses buses;
  std::array<can::VirtualBus*, canopen::kAxes> rigs{};
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    buses[i] = shared_bus(on_interface(b, b.interfaces[i]), p, ctx);
    if (b.transport == "sim")
      rigs[i] = ctx.find<can::VirtualBus>(virtual_bus_key(b.interfaces[i])).get();
  }
  if (b.transport == "sim") {
    // One stepper for the arm, whichever buses its drives are on; every bus keeps it.
    const DriveFaultInjection faults = drive_fault_params(p, "sim_");
    auto stepper = add_virtual_drives(rigs, shared_sim_arm(p, ctx, "sim_"), sim_wiring(p, c),
                                      faults, drive_tuning_params(p));
    for (const std::string& interface : distinct_interfaces(b))
      ctx.find<can::VirtualBus>(virtual_bus_key(interface))->keep_alive(stepper);
  }
  auto servo = rethrow_as_param_error(p, [&]() -> std::unique_ptr<canopen::Cia402Servo> {
    return std::make_unique<canopen::Cia402Servo>(buses, c);
  });
  servo->set_log(driver_log(ctx));
  // The cia402 encoder, opened before, reads this servo's drives.
  if (auto link = ctx.find<canopen::Cia402PositionLink>(canopen::kPositionsContextKey))
    servo->serve_positions(std::move(link));
  return servo;
}

std::unique_ptr<Encoder> make_cia402_encoder(const Params&, DriverContext& ctx) {
  return std::make_unique<canopen::Cia402PositionEncoder>(ctx.shared<canopen::Cia402PositionLink>(
      canopen::kPositionsContextKey,
      [] { return std::make_shared<canopen::Cia402PositionLink>(); }));
}

std::unique_ptr<Encoder> make_cia406_encoder(const Params& p, DriverContext& ctx) {
  const canopen::Cia406Config c = encoder_config(p, ctx);
  const BusParams b = bus_params(p, ctx);
  auto bus = shared_bus(b, p, ctx);
  if (b.transport == "sim")
    add_virtual_encoders(*ctx.find<can::VirtualBus>(virtual_bus_key(b.settings.interface)),
                         shared_sim_arm(p, ctx, "sim_"), c);
  auto encoder = rethrow_as_param_error(p, [&]() -> std::unique_ptr<canopen::Cia406Encoder> {
    return std::make_unique<canopen::Cia406Encoder>(bus, c);
  });
  encoder->set_log(driver_log(ctx));
  return encoder;
}

}  // namespace rtms::drivers::detail
