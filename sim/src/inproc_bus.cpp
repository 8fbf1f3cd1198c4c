#include "rtms/sim/inproc_bus.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>

#include "rtms/drivers/can/bit_timing.hpp"

namespace rtms::drivers::can {

InProcessEndpoint::InProcessEndpoint(InProcessBus& bus, std::size_t index, std::string name,
                                     bool fd)
    : bus_(bus),
      index_(index),
      name_(std::move(name)),
      fd_(fd),
      rx_(std::make_unique<rt::SpscRing<TimedFrame, kRxCapacity>>()) {}

SendResult InProcessEndpoint::send(const CanFrame& frame) noexcept {
  ++send_attempts_;
  bus_.pump();
  SendResult r = tx_result_;
  if (r == SendResult::kOk) {
    if (!valid(frame) || (frame.fd() && (!fd_ || bus_.timed())) || frame.error())
      r = SendResult::kDown;  // what a kernel does with a frame it cannot carry (EINVAL)
    else if (bus_.timed())
      r = bus_.enqueue(*this, frame);
    else
      r = bus_.transmit(index_, frame);
  }
  switch (r) {
    case SendResult::kOk:
      ++counters_.tx_frames;
      break;
    case SendResult::kWouldBlock:
      ++counters_.tx_would_block;
      break;
    case SendResult::kNoBuffers:
      ++counters_.tx_no_buffers;
      break;
    case SendResult::kDown:
      ++counters_.tx_down;
      break;
  }
  return r;
}

bool InProcessEndpoint::receive(TimedFrame& out) noexcept {
  bus_.pump();
  if (!rx_->try_pop(out)) return false;
  if (out.frame.error())
    ++counters_.rx_error_frames;
  else
    ++counters_.rx_frames;
  return true;
}

void InProcessEndpoint::set_filters(std::span<const CanFilter> filters) {
  if (filters.size() > kMaxFilters)
    throw std::invalid_argument("in-process CAN endpoint '" + name_ +
                                "': " + std::to_string(filters.size()) + " filters, at most " +
                                std::to_string(kMaxFilters));
  filter_count_ = filters.size();
  for (std::size_t i = 0; i < filters.size(); ++i) filters_[i] = filters[i];
}

void InProcessEndpoint::deliver(const TimedFrame& f) noexcept {
  if (f.frame.fd() && !fd_) return;  // a classic controller does not see FD frames
  if (!passes({filters_.data(), filter_count_}, f.frame)) return;
  if (!rx_->try_push(f)) ++counters_.rx_dropped;
}

InProcessBus::InProcessBus(const rt::Clock& clock, const InProcessBusConfig& config)
    : clock_(clock), config_(config) {
  if (config.tx_queue_frames == 0 || config.tx_queue_frames > InProcessEndpoint::kMaxTxQueueFrames)
    throw std::invalid_argument("in-process CAN bus: transmit queue of " +
                                std::to_string(config.tx_queue_frames) + " frames, 1 … " +
                                std::to_string(InProcessEndpoint::kMaxTxQueueFrames));
  if (config.load_window_ns <= 0)
    throw std::invalid_argument("in-process CAN bus: load window of " +
                                std::to_string(config.load_window_ns) + " ns, must be > 0");
  bus_free_ns_ = clock_.now_ns();
  window_start_ns_ = bus_free_ns_;
}

InProcessEndpoint& InProcessBus::add_endpoint(std::string name, bool fd) {
  endpoints_.push_back(std::unique_ptr<InProcessEndpoint>(
      new InProcessEndpoint(*this, endpoints_.size(), std::move(name), fd)));
  return *endpoints_.back();
}

void InProcessBus::drop_next(FrameMatch m, std::uint32_t count) noexcept { drop_ = {m, count, 0}; }

void InProcessBus::delay_next(FrameMatch m, std::uint32_t count, std::int64_t delay_ns) noexcept {
  delay_ = {m, count, delay_ns < 0 ? 0 : delay_ns};
}

SendResult InProcessBus::transmit(std::size_t sender, const CanFrame& f) noexcept {
  if (state_ == BusState::kBusOff) return SendResult::kDown;
  ++frames_on_bus_;
  if (drop_.remaining > 0 && drop_.match.matches(f)) {
    --drop_.remaining;
    ++dropped_;
    return SendResult::kOk;  // the sender cannot tell: the frame left and was lost
  }
  const std::int64_t now = clock_.now_ns();
  if (delay_.remaining > 0 && delay_.match.matches(f)) {
    if (delayed_count_ < kMaxDelayed) {
      --delay_.remaining;
      ++delayed_;
      delayed_frames_[delayed_count_++] = {{f, now + delay_.delay_ns}, sender};
      return SendResult::kOk;
    }
    return SendResult::kNoBuffers;  // the held-back frames fill the "queue"
  }
  broadcast(sender, {f, now});
  return SendResult::kOk;
}

void InProcessBus::broadcast(std::size_t sender, const TimedFrame& f) noexcept {
  for (const auto& e : endpoints_)
    if (e->index_ != sender || e->receive_own_) e->deliver(f);
}

void InProcessBus::deliver_delayed_until(std::int64_t t_ns) noexcept {
  // Deliver due frames oldest-due first; the array is small, so a selection pass is
  // cheaper than keeping it sorted.
  while (delayed_count_ > 0) {
    std::size_t best = delayed_count_;
    for (std::size_t i = 0; i < delayed_count_; ++i)
      if (delayed_frames_[i].frame.t_ns <= t_ns &&
          (best == delayed_count_ ||
           delayed_frames_[i].frame.t_ns < delayed_frames_[best].frame.t_ns))
        best = i;
    if (best == delayed_count_) return;
    const Delayed d = delayed_frames_[best];
    for (std::size_t i = best + 1; i < delayed_count_; ++i)
      delayed_frames_[i - 1] = delayed_frames_[i];
    --delayed_count_;
    if (state_ != BusState::kBusOff) broadcast(d.sender, d.frame);
  }
}

void InProcessBus::pump() noexcept {
  if (!timed() && delayed_count_ == 0) return;
  const std::int64_t now = clock_.now_ns();
  if (timed()) run_until(now);
  deliver_delayed_until(now);
}

std::int64_t InProcessBus::next_event_ns() const noexcept {
  std::int64_t next = std::numeric_limits<std::int64_t>::max();
  for (std::size_t i = 0; i < delayed_count_; ++i)
    next = std::min(next, delayed_frames_[i].frame.t_ns);
  if (!timed() || state_ == BusState::kBusOff) return next;
  if (on_wire_) return std::min(next, wire_.end_ns);
  for (const auto& e : endpoints_)
    if (e->tx_size_ > 0)
      // start_next_frame() starts a frame at `start` once the clock is past it.
      next = std::min(next, std::max(bus_free_ns_, e->tx_head().enqueued_ns) + 1);
  return next;
}

SendResult InProcessBus::enqueue(InProcessEndpoint& e, const CanFrame& f) noexcept {
  if (state_ == BusState::kBusOff) return SendResult::kDown;
  if (e.tx_size_ >= config_.tx_queue_frames) {
    ++tx_queue_full_;
    return SendResult::kNoBuffers;
  }
  InProcessEndpoint::Queued q{f, clock_.now_ns(), 0, InProcessEndpoint::Fate::kDeliver};
  // The injections pick their frames in send order, as on the untimed bus.
  if (drop_.remaining > 0 && drop_.match.matches(f)) {
    --drop_.remaining;
    q.fate = InProcessEndpoint::Fate::kDrop;
  } else if (delay_.remaining > 0 && delay_.match.matches(f)) {
    if (delayed_count_ + delay_reserved_ >= kMaxDelayed) return SendResult::kNoBuffers;
    --delay_.remaining;
    ++delay_reserved_;
    q.fate = InProcessEndpoint::Fate::kDelay;
    q.delay_ns = delay_.delay_ns;
  }
  e.tx_[(e.tx_head_ + e.tx_size_) % InProcessEndpoint::kMaxTxQueueFrames] = q;
  ++e.tx_size_;
  return SendResult::kOk;
}

namespace {
// The arbitration field as the bus compares it, most significant bit first, a dominant
// 0 winning: standard id(11) RTR IDE=0, extended base(11) SRR=1 IDE=1 ext(18) RTR
// (ISO 11898-1 10.4.2.2, 10.4.2.3). A standard frame stops after IDE, having won or
// lost by then against any extended one; the lower key wins.
std::uint64_t arbitration_key(const CanFrame& f) noexcept {
  const std::uint64_t rtr = f.rtr() ? 1U : 0U;
  if (!f.extended()) return (std::uint64_t{f.id & kStandardIdMask} << 21) | (rtr << 20);
  const std::uint64_t id = f.id & kExtendedIdMask;
  return ((id >> 18) << 21) | (std::uint64_t{1} << 20) | (std::uint64_t{1} << 19) |
         ((id & 0x3FFFF) << 1) | rtr;
}
}  // namespace

bool InProcessBus::start_next_frame(std::int64_t now_ns) noexcept {
  // The bus becomes idle at bus_free_ns_ or, if nothing was waiting then, at the
  // first send after it; every queue head pending at that instant arbitrates.
  std::int64_t first_pending = 0;
  bool any = false;
  for (const auto& e : endpoints_)
    if (e->tx_size_ > 0 && (!any || e->tx_head().enqueued_ns < first_pending)) {
      first_pending = e->tx_head().enqueued_ns;
      any = true;
    }
  if (!any) return false;
  // Arbitration at instant `start` is decided once the clock has passed it, so every
  // frame sent at that instant takes part: on a virtual clock that stands still while
  // the nodes answer a SYNC, all the answers are simultaneous, as on a rig.
  const std::int64_t start = std::max(bus_free_ns_, first_pending);
  if (start >= now_ns) return false;
  InProcessEndpoint* winner = nullptr;
  std::uint64_t best = 0;
  for (const auto& e : endpoints_) {
    if (e->tx_size_ == 0 || e->tx_head().enqueued_ns > start) continue;
    const std::uint64_t key = arbitration_key(e->tx_head().frame);
    if (winner == nullptr || key < best) {  // equal ids: the lower endpoint, for determinism
      winner = e.get();
      best = key;
    }
  }
  wire_ = {winner->tx_head(), winner->index_, start,
           start + frame_time_ns(winner->tx_head().frame, config_.bitrate_bps)};
  winner->tx_pop();
  on_wire_ = true;
  return true;
}

void InProcessBus::finish_frame() noexcept {
  on_wire_ = false;
  bus_free_ns_ = wire_.end_ns;
  busy_ns_ += wire_.end_ns - wire_.start_ns;
  account_busy(wire_.start_ns, wire_.end_ns);
  ++frames_on_bus_;
  switch (wire_.q.fate) {
    case InProcessEndpoint::Fate::kDrop:
      ++dropped_;
      break;
    case InProcessEndpoint::Fate::kDelay:
      --delay_reserved_;
      ++delayed_;
      delayed_frames_[delayed_count_++] = {{wire_.q.frame, wire_.end_ns + wire_.q.delay_ns},
                                           wire_.sender};
      break;
    case InProcessEndpoint::Fate::kDeliver:
      broadcast(wire_.sender, {wire_.q.frame, wire_.end_ns});
      break;
  }
}

void InProcessBus::run_until(std::int64_t now_ns) noexcept {
  for (;;) {
    if (on_wire_) {
      if (wire_.end_ns > now_ns) break;
      deliver_delayed_until(wire_.end_ns);  // keep every ring in time order
      finish_frame();
      continue;
    }
    if (state_ == BusState::kBusOff || !start_next_frame(now_ns)) break;
  }
  // A window can end only once no frame overlaps it any more.
  close_windows_until(on_wire_ ? std::min(now_ns, wire_.start_ns) : now_ns);
}

void InProcessBus::discard_pending(std::int64_t now_ns) noexcept {
  if (on_wire_) {  // aborted: its bits so far took the bus, nobody receives it
    on_wire_ = false;
    const std::int64_t end = std::max(wire_.start_ns, now_ns);
    busy_ns_ += end - wire_.start_ns;
    account_busy(wire_.start_ns, end);
    bus_free_ns_ = end;
    if (wire_.q.fate == InProcessEndpoint::Fate::kDelay) --delay_reserved_;
  }
  for (const auto& e : endpoints_)
    while (e->tx_size_ > 0) {
      if (e->tx_head().fate == InProcessEndpoint::Fate::kDelay) --delay_reserved_;
      e->tx_pop();
    }
}

void InProcessBus::close_windows_until(std::int64_t t_ns) noexcept {
  const std::int64_t w = config_.load_window_ns;
  if (t_ns < window_start_ns_ + w) return;
  // The open window ends; then whole idle windows up to t_ns, counted at once so a
  // long idle spell costs one division.
  ++windows_;
  windows_busy_ns_ += window_busy_ns_;
  window_max_busy_ns_ = std::max(window_max_busy_ns_, window_busy_ns_);
  window_last_busy_ns_ = window_busy_ns_;
  window_busy_ns_ = 0;
  window_start_ns_ += w;
  const std::int64_t idle = (t_ns - window_start_ns_) / w;
  if (idle > 0) {
    windows_ += static_cast<std::uint64_t>(idle);
    window_start_ns_ += idle * w;
    window_last_busy_ns_ = 0;
  }
}

void InProcessBus::account_busy(std::int64_t start_ns, std::int64_t end_ns) noexcept {
  close_windows_until(start_ns);
  const std::int64_t w = config_.load_window_ns;
  std::int64_t s = std::max(start_ns, window_start_ns_);
  while (s < end_ns) {
    const std::int64_t piece_end = std::min(end_ns, window_start_ns_ + w);
    window_busy_ns_ += piece_end - s;
    s = piece_end;
    close_windows_until(s);
  }
}

BusLoadStats InProcessBus::load() noexcept {
  pump();
  BusLoadStats l;
  l.windows = windows_;
  if (windows_ == 0) return l;
  const double w = static_cast<double>(config_.load_window_ns);
  l.mean = static_cast<double>(windows_busy_ns_) / (static_cast<double>(windows_) * w);
  l.max = static_cast<double>(window_max_busy_ns_) / w;
  l.last = static_cast<double>(window_last_busy_ns_) / w;
  return l;
}

void InProcessBus::reset_load() noexcept {
  pump();
  windows_ = 0;
  windows_busy_ns_ = 0;
  window_max_busy_ns_ = 0;
  window_last_busy_ns_ = 0;
  window_busy_ns_ = 0;
  window_start_ns_ = clock_.now_ns();
  // A frame on the wire counts from here on: account_busy clips it to the window.
}

void InProcessBus::inject_error(const BusErrorInfo& info) noexcept {
  pump();  // the frames that ended before the error are received before its report
  state_ = next_bus_state(state_, info);
  const std::int64_t now = clock_.now_ns();
  if (timed() && state_ == BusState::kBusOff) discard_pending(now);
  if (timed() && info.restarted) bus_free_ns_ = std::max(bus_free_ns_, now);
  const TimedFrame f{make_error_frame(info), now};
  for (const auto& e : endpoints_) e->deliver(f);
}

void InProcessBus::set_bus_off() noexcept {
  BusErrorInfo i;
  i.bus_off = true;
  inject_error(i);
}

void InProcessBus::restart() noexcept {
  BusErrorInfo i;
  i.restarted = true;
  inject_error(i);
}

void InProcessBus::set_error_passive() noexcept {
  BusErrorInfo i;
  i.controller = true;
  i.tx_passive = true;
  i.rx_passive = true;
  inject_error(i);
}

void InProcessBus::set_error_warning() noexcept {
  BusErrorInfo i;
  i.controller = true;
  i.tx_warning = true;
  inject_error(i);
}

}  // namespace rtms::drivers::can
