#include "rtms/drivers/can/replay.hpp"

namespace rtms::drivers::can {

RecordingTransport::RecordingTransport(Transport& inner, const rt::Clock& clock)
    : inner_(inner),
      clock_(clock),
      ring_(std::make_unique<rt::SpscRing<RecordedFrame, kRingCapacity>>()) {}

SendResult RecordingTransport::send(const CanFrame& frame) noexcept {
  const SendResult r = inner_.send(frame);
  // Only frames that went out were on the bus; a refused send is in the counters.
  if (r == SendResult::kOk) ring_->try_push({clock_.now_ns(), frame, Direction::kTransmitted});
  return r;
}

bool RecordingTransport::receive(TimedFrame& out) noexcept {
  if (!inner_.receive(out)) return false;
  ring_->try_push({out.t_ns, out.frame, Direction::kReceived});
  return true;
}

std::size_t drain_to_candump(RecordingTransport& rec, CandumpWriter& out) {
  std::size_t n = 0;
  RecordedFrame r;
  while (rec.pop(r)) {
    out.write(r.t_ns, r.frame);
    ++n;
  }
  return n;
}

ReplayTransport::ReplayTransport(std::vector<LogRecord> records, const rt::Clock& clock,
                                 std::int64_t offset_ns, OwnFrames own, std::string name)
    : records_(std::move(records)), clock_(clock), offset_ns_(offset_ns), name_(std::move(name)) {
  own_.reserve(records_.size());
  for (const LogRecord& r : records_) {
    bool mine = false;
    if (r.direction == Direction::kTransmitted)
      mine = true;
    else if (r.direction == Direction::kUnknown && own.is_own != nullptr)
      mine = own.is_own(r.frame, own.ctx);
    own_.push_back(mine);
  }
  tx_next_ = next_own(0);
}

std::size_t ReplayTransport::next_own(std::size_t from) const noexcept {
  while (from < records_.size() && !own_[from]) ++from;
  return from;
}

SendResult ReplayTransport::send(const CanFrame& frame) noexcept {
  ++counters_.tx_frames;
  if (tx_next_ >= records_.size()) {
    if (mismatched_++ == 0) first_ = {records_.size(), CanFrame{}, frame, true};
    return SendResult::kOk;
  }
  if (records_[tx_next_].frame == frame) {
    ++matched_;
  } else if (mismatched_++ == 0) {
    first_ = {tx_next_, records_[tx_next_].frame, frame, false};
  }
  tx_next_ = next_own(tx_next_ + 1);
  return SendResult::kOk;
}

bool ReplayTransport::receive(TimedFrame& out) noexcept {
  const std::int64_t now = clock_.now_ns();
  while (rx_next_ < records_.size()) {
    const LogRecord& r = records_[rx_next_];
    if (own_[rx_next_] || !passes(filters_, r.frame)) {
      ++rx_next_;
      continue;
    }
    if (r.t_ns + offset_ns_ > now) return false;
    ++rx_next_;
    out.frame = r.frame;
    out.t_ns = r.t_ns + offset_ns_;
    if (out.frame.error())
      ++counters_.rx_error_frames;
    else
      ++counters_.rx_frames;
    return true;
  }
  return false;
}

void ReplayTransport::set_filters(std::span<const CanFilter> filters) {
  filters_.assign(filters.begin(), filters.end());
}

bool ReplayTransport::finished() const noexcept {
  for (std::size_t i = rx_next_; i < records_.size(); ++i)
    if (!own_[i]) return false;
  return true;
}

std::size_t ReplayTransport::own_frames_left() const noexcept {
  std::size_t n = 0;
  for (std::size_t i = tx_next_; i < records_.size(); ++i)
    if (own_[i]) ++n;
  return n;
}

}  // namespace rtms::drivers::can
