#include "rtms/net/sequence.hpp"

namespace rtms::net {

bool SequenceTracker::seen(std::uint64_t seq) const noexcept {
  const std::uint64_t bit = seq % kWindow;
  return (seen_[bit / 64] >> (bit % 64)) & 1u;
}

void SequenceTracker::mark(std::uint64_t seq) noexcept {
  const std::uint64_t bit = seq % kWindow;
  seen_[bit / 64] |= std::uint64_t{1} << (bit % 64);
}

void SequenceTracker::start_session(std::uint64_t session_id, std::uint64_t seq) noexcept {
  session_ = session_id;
  first_ = seq;
  newest_ = seq;
  seen_.fill(0);
  mark(seq);
}

bool SequenceTracker::is_retired(std::uint64_t session_id) const noexcept {
  for (std::uint64_t r : retired_) {
    // 0 marks an empty slot; the decoders never pass session 0 (a range error).
    if (r != 0 && r == session_id) return true;
  }
  return false;
}

SequenceVerdict SequenceTracker::check(std::uint64_t session_id, std::uint64_t seq) noexcept {
  if (!has_session_) {
    has_session_ = true;
    start_session(session_id, seq);
    return SequenceVerdict::kNewSession;
  }
  if (session_id != session_) {
    if (is_retired(session_id)) return SequenceVerdict::kOld;
    retired_[retired_next_] = session_;
    retired_next_ = (retired_next_ + 1) % kRetiredSessions;
    ++session_changes_;
    start_session(session_id, seq);
    return SequenceVerdict::kNewSession;
  }

  if (seq > newest_) {
    const std::uint64_t gap = seq - newest_ - 1;
    lost_ += gap;
    // Forget the slots the window slides past, so they read as "not seen" when reused.
    if (gap + 1 >= kWindow) {
      seen_.fill(0);
    } else {
      for (std::uint64_t s = newest_ + 1; s < seq; ++s) {
        const std::uint64_t bit = s % kWindow;
        seen_[bit / 64] &= ~(std::uint64_t{1} << (bit % 64));
      }
    }
    newest_ = seq;
    mark(seq);
    return SequenceVerdict::kAccept;
  }
  if (seq == newest_) return SequenceVerdict::kDuplicate;
  // seq < newest_ from here on.
  if (seq < first_ || newest_ - seq >= kWindow) return SequenceVerdict::kOld;
  if (seen(seq)) return SequenceVerdict::kDuplicate;
  // A late arrival the gap counted as lost: it was only late.
  mark(seq);
  ++reordered_;
  --lost_;
  return SequenceVerdict::kOld;
}

}  // namespace rtms::net
