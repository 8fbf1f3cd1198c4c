#include "rtms/sim/virtual_bus.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>

#include "rtms/drivers/can/bit_timing.hpp"
#include "rtms/drivers/canopen/canopen.hpp"

namespace rtms::drivers::can {

namespace {

constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();

InProcessBusConfig bus_config(const VirtualBusConfig& c) {
  if (c.bitrate_bps == 0)
    throw std::invalid_argument(c.interface + ": a virtual bus needs a bitrate");
  if (c.cycle_ns <= 0 || c.response_ns <= 0)
    throw std::invalid_argument(c.interface + ": the cycle and the response time must be > 0");
  InProcessBusConfig b;
  b.bitrate_bps = c.bitrate_bps;
  b.tx_queue_frames = c.tx_queue_frames;
  b.load_window_ns = c.cycle_ns;
  return b;
}

bool is_sync(const CanFrame& f) noexcept {
  return !f.error() && !f.extended() && !f.rtr() && f.id == canopen::cob::kSync && f.len <= 1;
}

// The master's side: every call first brings the rig up to the loop's now.
class MasterTransport final : public Transport {
 public:
  MasterTransport(std::shared_ptr<VirtualBus> rig, InProcessEndpoint& ep)
      : rig_(std::move(rig)), ep_(ep) {}
  SendResult send(const CanFrame& f) noexcept override {
    rig_->advance();
    return ep_.send(f);
  }
  bool receive(TimedFrame& out) noexcept override {
    rig_->advance();
    return ep_.receive(out);
  }
  void set_filters(std::span<const CanFilter> filters) override { ep_.set_filters(filters); }
  [[nodiscard]] TransportCounters counters() const noexcept override { return ep_.counters(); }
  [[nodiscard]] bool fd_capable() const noexcept override { return false; }
  [[nodiscard]] std::string_view name() const noexcept override { return ep_.name(); }

 private:
  std::shared_ptr<VirtualBus> rig_;
  InProcessEndpoint& ep_;
};

}  // namespace

VirtualBus::VirtualBus(const rt::Clock& loop_clock, VirtualBusConfig config)
    : loop_clock_(loop_clock),
      config_(std::move(config)),
      clock_(loop_clock.now_ns()),
      bus_(clock_, bus_config(config_)),
      master_(bus_.add_endpoint(config_.interface)),
      listener_ep_(bus_.add_endpoint(config_.interface + "-listener")),
      record_(std::make_unique<rt::SpscRing<RecordedFrame, kRecordCapacity>>()) {
  devices_.reserve(2 * canopen::kMaxNodeId);
  device_wake_ns_ = kNever;
  bus_off_at_ns_ = kNever;
  restart_at_ns_ = kNever;
}

std::unique_ptr<Transport> VirtualBus::master_transport(std::shared_ptr<VirtualBus> bus) {
  InProcessEndpoint& ep = bus->master_;
  return std::make_unique<MasterTransport>(std::move(bus), ep);
}

bool VirtualBus::all_operational() const noexcept {
  for (const auto& d : devices_)
    if (d->nmt_state() != canopen::NmtState::kOperational) return false;
  return !devices_.empty();
}

void VirtualBus::pump_and_listen() noexcept {
  const std::uint64_t before = bus_.frames_on_bus();
  bus_.pump();
  if (bus_.frames_on_bus() != before)
    device_wake_ns_ = std::min(device_wake_ns_, clock_.now_ns() + config_.response_ns);
  TimedFrame f;
  while (listener_ep_.receive(f)) {
    if (config_.record) (void)record_->try_push({f.t_ns, f.frame, Direction::kUnknown});
    if (f.frame.error()) continue;
    ++frames_;
    const std::int64_t bits_ns = frame_time_ns(f.frame, config_.bitrate_bps);
    if (is_sync(f.frame)) {
      sync_pending_ = true;
      if (syncs_seen_ == 0 && config_.bus_off_after_ns > 0)
        schedule_bus_off(f.t_ns + config_.bus_off_after_ns, config_.bus_restart_ns);
      on_sync_seen();
    }
    account(f.frame, f.t_ns, bits_ns);
  }
}

// Each frame counts towards the cycle it belongs to, not to the interval it happened to
// end in: a TPDO to the SYNC it answers (a node's TPDOs answer its SYNCs in order, up to
// kLateSyncs late), an RPDO to the SYNC that follows it, anything else (heartbeats, EMCY,
// SDO, NMT) to the current cycle. So a late loop cycle, which shortens the next interval
// and pushes one cycle's TPDOs past the next SYNC, does not make either cycle look busier.
void VirtualBus::account(const CanFrame& f, std::int64_t t_ns, std::int64_t bits_ns) noexcept {
  std::uint64_t cycle = syncs_seen_;
  const std::uint32_t fn = f.id & 0x780;
  const std::uint32_t node = f.id & 0x7F;
  if (!f.extended() && fn == canopen::cob::kTpdo1 && node != 0) {
    const std::uint64_t oldest = syncs_seen_ > kLateSyncs ? syncs_seen_ - kLateSyncs : 0;
    cycle = std::min(syncs_seen_, std::max(answered_[node] + 1, oldest));
    answered_[node] = cycle;
  } else if (!f.extended() && fn == canopen::cob::kRpdo1 && node != 0) {
    cycle = syncs_seen_ + 1;
    if (measuring_ && last_rpdo_ns_[node] != 0)
      rpdo_gap_max_ns_ = std::max(rpdo_gap_max_ns_, t_ns - last_rpdo_ns_[node]);
    last_rpdo_ns_[node] = t_ns;
  }
  cycle_busy_ns_[cycle % kCycleSlots] += bits_ns;
}

void VirtualBus::on_sync_seen() noexcept {
  ++syncs_seen_;
  // The cycle no late TPDO can join any more is final.
  if (syncs_seen_ > kLateSyncs + 1) {
    const std::uint64_t done = syncs_seen_ - kLateSyncs - 1;
    std::int64_t& busy = cycle_busy_ns_[done % kCycleSlots];
    if (measuring_ && done >= first_measured_) {
      ++cycles_;
      busy_sum_ns_ += busy;
      busy_max_ns_ = std::max(busy_max_ns_, busy);
    }
    busy = 0;
  }
  if (!measuring_ && all_operational()) {
    measuring_ = true;
    first_measured_ = syncs_seen_;
  }
  // The slot the next cycle's RPDOs go to starts empty.
  cycle_busy_ns_[(syncs_seen_ + 1) % kCycleSlots] = 0;
}

void VirtualBus::step_devices() noexcept {
  for (auto& d : devices_) d->step();
  if (sync_pending_) {
    sync_pending_ = false;
    if (listener_ != nullptr) listener_->after_sync();
  }
  std::int64_t wake = kNever;
  for (const auto& d : devices_) wake = std::min(wake, d->next_wake_ns());
  // A device that wants a step at once gets one a reaction time from now: the rig never
  // spins on one instant.
  device_wake_ns_ = std::max(wake, clock_.now_ns() + config_.response_ns);
  if (wake == kNever) device_wake_ns_ = kNever;
}

void VirtualBus::run_bus_events() noexcept {
  const std::int64_t now = clock_.now_ns();
  if (now >= bus_off_at_ns_) {
    bus_off_at_ns_ = kNever;
    bus_.set_bus_off();
    if (off_for_ns_ > 0) restart_at_ns_ = now + off_for_ns_;
    device_wake_ns_ = std::min(device_wake_ns_, now + config_.response_ns);
  }
  if (now >= restart_at_ns_) {
    restart_at_ns_ = kNever;
    bus_.restart();
    device_wake_ns_ = std::min(device_wake_ns_, now + config_.response_ns);
  }
}

void VirtualBus::advance_to(std::int64_t t_ns) noexcept {
  if (t_ns < clock_.now_ns()) return;
  int events = 0;
  for (; events < kMaxEventsPerAdvance; ++events) {
    const std::int64_t e =
        std::min({bus_.next_event_ns(), device_wake_ns_, bus_off_at_ns_, restart_at_ns_});
    if (e > t_ns) break;
    clock_.advance_to_ns(e);
    pump_and_listen();
    run_bus_events();
    if (clock_.now_ns() >= device_wake_ns_) {
      step_devices();
      // What the devices just sent may start on the wire at once.
      pump_and_listen();
    }
  }
  clock_.advance_to_ns(t_ns);
  pump_and_listen();
  run_bus_events();
}

void VirtualBus::schedule_bus_off(std::int64_t at_ns, std::int64_t off_for_ns) noexcept {
  bus_off_at_ns_ = at_ns;
  off_for_ns_ = off_for_ns;
}

VirtualLoad VirtualBus::load() const noexcept {
  VirtualLoad l;
  l.cycles = cycles_;
  l.frames = frames_;
  l.tx_queue_full = bus_.tx_queue_full();
  l.recording_dropped = record_->drops();
  l.rpdo_gap_max_ns = rpdo_gap_max_ns_;
  if (cycles_ == 0) return l;
  const auto cycle = static_cast<double>(config_.cycle_ns);
  l.mean = static_cast<double>(busy_sum_ns_) / (static_cast<double>(cycles_) * cycle);
  l.max = static_cast<double>(busy_max_ns_) / cycle;
  return l;
}

}  // namespace rtms::drivers::can
