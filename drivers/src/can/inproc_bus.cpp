#include "rtms/drivers/can/inproc_bus.hpp"

#include <stdexcept>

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
    if (!valid(frame) || (frame.fd() && !fd_) || frame.error())
      r = SendResult::kDown;  // what a kernel does with a frame it cannot carry (EINVAL)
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

void InProcessBus::pump() noexcept {
  if (delayed_count_ == 0) return;
  const std::int64_t now = clock_.now_ns();
  // Deliver due frames oldest-due first; the array is small, so a selection pass is
  // cheaper than keeping it sorted.
  for (;;) {
    std::size_t best = delayed_count_;
    for (std::size_t i = 0; i < delayed_count_; ++i)
      if (delayed_frames_[i].frame.t_ns <= now &&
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

void InProcessBus::inject_error(const BusErrorInfo& info) noexcept {
  state_ = next_bus_state(state_, info);
  const TimedFrame f{make_error_frame(info), clock_.now_ns()};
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
