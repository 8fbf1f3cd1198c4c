#include "rtms/rt/clock.hpp"

#include <time.h>

#include <cerrno>

namespace rtms::rt {

std::int64_t RealClock::now_ns() const noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

void RealClock::sleep_until_ns(std::int64_t deadline_ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerS);
  // A signal interrupts the sleep with EINTR; the deadline is absolute, so sleeping
  // again with the same timespec loses nothing.
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void VirtualClock::sleep_until_ns(std::int64_t deadline_ns) noexcept {
  sleeps_.fetch_add(1, std::memory_order_relaxed);
  const std::int64_t now = now_ns();
  // A deadline already passed wakes at once (no added latency), like clock_nanosleep.
  if (deadline_ns > now)
    advance_to_ns(deadline_ns + wake_latency_ns_.load(std::memory_order_relaxed));
}

void VirtualClock::advance_ns(std::int64_t delta_ns) noexcept {
  if (delta_ns > 0) now_ns_.fetch_add(delta_ns, std::memory_order_relaxed);
}

void VirtualClock::advance_to_ns(std::int64_t t_ns) noexcept {
  std::int64_t now = now_ns_.load(std::memory_order_relaxed);
  while (t_ns > now && !now_ns_.compare_exchange_weak(now, t_ns, std::memory_order_relaxed)) {
  }
}

}  // namespace rtms::rt
