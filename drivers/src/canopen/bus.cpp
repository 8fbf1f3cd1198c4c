#include "rtms/drivers/canopen/bus.hpp"

#include <stdexcept>
#include <vector>

namespace rtms::drivers::canopen {

std::string_view to_string(SyncPlacement p) noexcept {
  switch (p) {
    case SyncPlacement::kAfterRpdo:
      return "after_rpdo";
    case SyncPlacement::kCycleStart:
      return "cycle_start";
  }
  return "?";
}

CanopenBus::CanopenBus(std::unique_ptr<can::Transport> transport, const rt::Clock& clock,
                       BusConfig config, std::shared_ptr<const void> keep_alive)
    : transport_(std::move(transport)),
      clock_(clock),
      keep_alive_(std::move(keep_alive)),
      config_(config),
      sync_(config.sync_counter_overflow),
      heartbeat_(config.master_node_id, config.master_heartbeat_ns) {
  if (!transport_) throw std::invalid_argument("CANopen bus: no transport");
  if (config_.master_node_id < 1 || config_.master_node_id > kMaxNodeId)
    throw std::invalid_argument("CANopen bus: master node id " +
                                std::to_string(config_.master_node_id) + " is outside 1…127");
  if (config_.max_frames_per_poll == 0) config_.max_frames_per_poll = 1;
  apply_filters();
}

void CanopenBus::attach(std::uint8_t node, NodeSink& sink, const std::string& owner) {
  if (node < 1 || node > kMaxNodeId)
    throw std::invalid_argument(owner + ": node id " + std::to_string(node) + " is outside 1…127");
  if (node == config_.master_node_id)
    throw std::invalid_argument(owner + ": node id " + std::to_string(node) +
                                " is the master's own node id on " +
                                std::string(transport_->name()));
  if (sinks_[node] != nullptr)
    throw std::invalid_argument(owner + ": node id " + std::to_string(node) + " on " +
                                std::string(transport_->name()) + " is already used by " +
                                owners_[node]);
  sinks_[node] = &sink;
  owners_[node] = owner;
  apply_filters();
}

void CanopenBus::detach(std::uint8_t node) noexcept {
  if (node > kMaxNodeId) return;
  sinks_[node] = nullptr;
  owners_[node].clear();
}

void CanopenBus::claim_sync(const std::string& owner) {
  if (!sync_owner_.empty() && sync_owner_ != owner)
    throw std::invalid_argument(owner + ": the SYNC of " + std::string(transport_->name()) +
                                " is already produced by " + sync_owner_);
  sync_owner_ = owner;
}

void CanopenBus::apply_filters() {
  // One filter per attached node, matching its id in any function code: the node's
  // TPDOs, EMCY, SDO responses and heartbeat. The master's own traffic (NMT, SYNC) has
  // node id 0 and other masters' requests are dropped by the sinks.
  std::vector<can::CanFilter> filters;
  for (std::size_t n = 1; n <= kMaxNodeId; ++n)
    if (sinks_[n] != nullptr) filters.push_back({static_cast<std::uint32_t>(n), 0x7F, false});
  if (filters.empty()) {
    // Nothing attached yet: pass nothing rather than everything. A filter no frame of
    // the predefined set matches (node id 0 with a PDO function code).
    filters.push_back({cob::kTpdo1, can::kStandardIdMask, false});
  }
  transport_->set_filters(filters);
}

void CanopenBus::on_error_frame(const can::CanFrame& f) noexcept {
  ++health_.error_frames;
  const can::BusState before = health_.state;
  health_.state = can::next_bus_state(before, can::decode_error_frame(f));
  if (health_.state == before) return;
  switch (health_.state) {
    case can::BusState::kBusOff:
      ++health_.bus_off_events;
      break;
    case can::BusState::kErrorPassive:
      ++health_.passive_events;
      break;
    case can::BusState::kErrorWarning:
      ++health_.warning_events;
      break;
    case can::BusState::kErrorActive:
      if (before == can::BusState::kBusOff) ++health_.restarts;
      break;
  }
}

void CanopenBus::poll() noexcept {
  can::TimedFrame f;
  std::uint32_t n = 0;
  while (n < config_.max_frames_per_poll && transport_->receive(f)) {
    ++n;
    if (f.frame.error()) {
      on_error_frame(f.frame);
      continue;
    }
    if (f.frame.extended() || f.frame.rtr()) {
      ++health_.unhandled_frames;
      continue;
    }
    NodeSink* sink = sinks_[node_of(f.frame.id)];
    if (node_of(f.frame.id) == 0 || sink == nullptr) {
      ++health_.unhandled_frames;
      continue;
    }
    const std::uint32_t fn = function_of(f.frame.id);
    if (fn == cob::kTpdo1 && sync_cycles_ > 0) {
      tpdo_after_sync_.record_ns(f.t_ns - sync_before_ns(f.t_ns));
    } else if (fn == cob::kEmcy) {
      const auto e = decode_emcy(f.frame);
      if (e && e->error_code == emcy::kRpdoTimeout) ++health_.rpdo_timeout_emcys;
    }
    sink->on_frame(f);
  }
  if (n == config_.max_frames_per_poll) ++health_.truncated_polls;
  if (const auto hb = heartbeat_.poll(clock_.now_ns())) send(*hb);
}

can::SendResult CanopenBus::send(const can::CanFrame& f) noexcept {
  const can::SendResult r = transport_->send(f);
  switch (r) {
    case can::SendResult::kOk:
      health_.transport_down = false;
      break;
    case can::SendResult::kDown:
      health_.transport_down = true;
      ++health_.tx_down;
      break;
    case can::SendResult::kWouldBlock:
    case can::SendResult::kNoBuffers:
      ++health_.tx_failures;
      break;
  }
  return r;
}

can::SendResult CanopenBus::send_sync() noexcept {
  ++sync_cycles_;
  prev_sync_ns_ = last_sync_ns_;
  last_sync_ns_ = clock_.now_ns();
  return send(sync_.next());
}

}  // namespace rtms::drivers::canopen
