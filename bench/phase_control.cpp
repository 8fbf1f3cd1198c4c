// rtms-phase-control: the best any slave could do on this host — the control for
// bench/phase-lock's success rate.
//
// Two SCHED_FIFO threads in one process, on one clock, with none of rtms in between: a
// sender at 1 kHz (the master's loop) that sends its datagram over loopback itself, in
// its own cycle, and a receiver (the slave's loop) whose grid is the sender's shifted by
// a fixed lead, so it is phase-locked exactly, by construction. The lead is measured
// first (the median time from the sender's deadline to the datagram being readable, over
// --warmup-s) and the guard added to it, as the slave's phase lock does. Then each
// receiver cycle drains the socket without blocking and counts a miss when no new
// datagram came since its last cycle.
//
// What rtms adds on the same host — link threads, rings, the lock's estimate — is not
// here: whatever this control misses, the host's scheduling took. It prints one JSON
// line: cycles, misses, success, the lead, both threads' wake p99 and the share of sender
// wakes later than the guard.
//
//   rtms-phase-control [--seconds 20] [--guard-us 150] [--sender-priority 70]
//                      [--receiver-priority 80] [--warmup-s 1]
//
// Run as root (SCHED_FIFO, mlockall); without it the threads run at normal priority and
// it says so.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace {

constexpr std::int64_t kNsPerUs = 1000;
constexpr std::int64_t kNsPerS = 1'000'000'000;

std::int64_t now_ns() {
  timespec t{};
  ::clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * kNsPerS + t.tv_nsec;
}

void sleep_until(std::int64_t t_ns) {
  const timespec t{static_cast<time_t>(t_ns / kNsPerS), static_cast<long>(t_ns % kNsPerS)};
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr) == EINTR) {
  }
}

bool set_fifo(int priority) {
  if (priority <= 0) return true;
  sched_param p{};
  p.sched_priority = priority;
  return ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &p) == 0;
}

int udp_socket() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0)
    throw std::runtime_error(std::string("bind: ") + std::strerror(errno));
  return fd;
}

sockaddr_in local_address(int fd) {
  sockaddr_in a{};
  socklen_t n = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  return a;
}

struct Datagram {
  std::uint64_t seq;
  std::int64_t deadline_ns;
};

double percentile_us(std::vector<std::int64_t> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  return static_cast<double>(v[i]) / kNsPerUs;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "rtms-phase-control: an exactly phase-locked sender and receiver with nothing "
      "between them, the control for bench/phase-lock"};
  int seconds = 20, guard_us = 150, sender_priority = 70, receiver_priority = 80;
  double warmup_s = 1.0;
  app.add_option("--seconds", seconds, "measured time")->check(CLI::Range(1, 3600));
  app.add_option("--guard-us", guard_us, "the receiver wakes this long after the typical arrival")
      ->check(CLI::Range(0, 900));
  app.add_option("--sender-priority", sender_priority, "SCHED_FIFO priority (0: normal)")
      ->check(CLI::Range(0, 99));
  app.add_option("--receiver-priority", receiver_priority, "SCHED_FIFO priority (0: normal)")
      ->check(CLI::Range(0, 99));
  app.add_option("--warmup-s", warmup_s, "time to measure the lead in")
      ->check(CLI::Range(0.1, 60.0));
  CLI11_PARSE(app, argc, argv);

  const bool locked = ::mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  const int tx = udp_socket(), rx = udp_socket();
  const sockaddr_in to = local_address(rx);
  constexpr std::int64_t kPeriodNs = 1'000'000;
  const auto warmup_cycles = static_cast<std::uint64_t>(warmup_s * 1000.0);
  const auto cycles = static_cast<std::uint64_t>(seconds) * 1000u;
  const std::int64_t t0 = now_ns() + 100 * kNsPerUs * 1000;  // 100 ms to set up

  std::atomic<bool> rt_ok{true};
  std::vector<std::int64_t> sender_wake;
  sender_wake.reserve(warmup_cycles + cycles);
  std::thread sender([&] {
    if (!set_fifo(sender_priority)) rt_ok = false;
    for (std::uint64_t k = 0; k < warmup_cycles + cycles + 2; ++k) {
      const std::int64_t d = t0 + static_cast<std::int64_t>(k) * kPeriodNs;
      sleep_until(d);
      sender_wake.push_back(now_ns() - d);
      const Datagram g{k, d};
      (void)::sendto(tx, &g, sizeof g, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    }
  });

  // The receiver: first the lead (blocking reads, the arrival against its deadline) …
  if (!set_fifo(receiver_priority)) rt_ok = false;
  std::vector<std::int64_t> arrival;
  arrival.reserve(warmup_cycles);
  Datagram g{};
  while (arrival.size() < warmup_cycles) {
    if (::recv(rx, &g, sizeof g, 0) == static_cast<ssize_t>(sizeof g))
      arrival.push_back(now_ns() - g.deadline_ns);
  }
  std::vector<std::int64_t> sorted = arrival;
  std::sort(sorted.begin(), sorted.end());
  const std::int64_t lead_ns = sorted[sorted.size() / 2] + guard_us * kNsPerUs;
  // … then the locked cycles: wake lead after each of the sender's deadlines, drain.
  std::uint64_t misses = 0, last_seq = g.seq;
  std::vector<std::int64_t> receiver_wake;
  receiver_wake.reserve(cycles);
  for (std::uint64_t k = warmup_cycles + 1; k < warmup_cycles + 1 + cycles; ++k) {
    const std::int64_t d = t0 + static_cast<std::int64_t>(k) * kPeriodNs + lead_ns;
    sleep_until(d);
    receiver_wake.push_back(now_ns() - d);
    bool fresh = false;
    while (::recv(rx, &g, sizeof g, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof g)) {
      if (g.seq > last_seq) {
        last_seq = g.seq;
        fresh = true;
      }
    }
    if (!fresh) ++misses;
  }
  sender.join();
  ::close(tx);
  ::close(rx);

  std::vector<std::int64_t> wake_sorted(
      sender_wake.begin() + static_cast<std::ptrdiff_t>(warmup_cycles), sender_wake.end());
  std::sort(wake_sorted.begin(), wake_sorted.end());
  const std::int64_t median_wake = wake_sorted[wake_sorted.size() / 2];
  std::uint64_t late = 0;
  for (std::size_t i = warmup_cycles; i < sender_wake.size(); ++i)
    if (sender_wake[i] - median_wake > guard_us * kNsPerUs) ++late;
  std::printf("{\"cycles\":%" PRIu64 ",\"misses\":%" PRIu64
              ",\"success\":%.6f,\"guard_us\":%d,\"lead_us\":%.1f,\"sender_wake_p99_us\":%.1f,"
              "\"receiver_wake_p99_us\":%.1f,\"sender_late_share\":%.6f,\"rt\":%s}\n",
              cycles, misses, 1.0 - static_cast<double>(misses) / static_cast<double>(cycles),
              guard_us, static_cast<double>(lead_ns) / kNsPerUs, percentile_us(sender_wake, 0.99),
              percentile_us(receiver_wake, 0.99),
              static_cast<double>(late) / static_cast<double>(wake_sorted.size()),
              rt_ok && locked ? "true" : "false");
  if (!rt_ok || !locked)
    std::fprintf(stderr,
                 "rtms-phase-control: warning: SCHED_FIFO or mlockall refused (run as root); "
                 "the figures are of normal threads\n");
  return 0;
}
