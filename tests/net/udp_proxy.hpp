#pragma once
// A UDP proxy on 127.0.0.1 for the link tests. What a client sends it forwards to a
// target port, dropping, duplicating, reordering and delaying datagrams by a seeded
// random schedule and counting every action, so a test can predict the target's
// counters exactly. What the target sends back goes to the client unchanged (the target
// replies to its sender, which is the proxy).
//
// Actions are exclusive per datagram, in arrival order i = 0, 1, …:
//   drop       never forwarded
//   duplicate  forwarded twice in a row
//   reorder    held back and forwarded right after the next datagram (which always
//              passes unchanged), so it arrives exactly one place late
//   delay      forwarded 1…max_delay_ms later; the datagrams behind it wait too, so a
//              delay shifts time but never changes the order
//   pass       forwarded at once
// The schedule starts with start_impairing(); datagrams before it pass unchanged (the
// links' handshake). The last `tail` datagrams of the expected total always pass, so a
// final drop or hold cannot make a loss invisible to the receiver.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <random>
#include <thread>
#include <vector>

#include "net_test_support.hpp"

namespace rtms::net::test {

struct ProxyPlan {
  double drop_p = 0.02;
  double duplicate_p = 0.01;
  double reorder_p = 0.01;
  double delay_p = 0.02;
  int max_delay_ms = 5;
  std::uint64_t seed = 1;
  std::uint64_t expected_total = 0;  ///< datagrams the sender sends once impairing
  std::uint64_t tail = 10;
};

struct ProxyCounts {
  std::uint64_t passed_before = 0;  ///< client datagrams before start_impairing()
  std::uint64_t received = 0;       ///< client datagrams since
  std::uint64_t dropped = 0;
  std::uint64_t duplicated = 0;
  std::uint64_t reordered = 0;
  std::uint64_t delayed = 0;
  std::uint64_t forwarded = 0;  ///< datagrams sent on (a duplicate counts twice)
  std::uint64_t returned = 0;   ///< target → client, passed through unchanged
  std::uint64_t send_failures = 0;
  std::uint32_t kernel_drops = 0;
};

class UdpProxy {
 public:
  UdpProxy(std::uint16_t target_port, const ProxyPlan& plan)
      : target_port_(target_port), plan_(plan), socket_(0, 4 << 20), rng_(plan.seed) {}
  ~UdpProxy() { stop(); }
  UdpProxy(const UdpProxy&) = delete;
  UdpProxy& operator=(const UdpProxy&) = delete;

  [[nodiscard]] std::uint16_t port() const noexcept { return socket_.port(); }
  void start() {
    thread_ = std::thread([this] { run(); });
  }
  void stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
  }
  /// From now on the client's datagrams follow the plan. Call it when nothing is in
  /// flight (the test knows: it stopped sending and saw everything arrive).
  void start_impairing() { impairing_.store(true); }
  /// Client datagrams seen so far, in both phases.
  [[nodiscard]] std::uint64_t client_datagrams() const noexcept { return client_.load(); }
  /// True once every expected datagram came in and went out (or was dropped).
  [[nodiscard]] bool finished() const noexcept { return finished_.load(); }
  /// Read after finished() or stop().
  [[nodiscard]] const ProxyCounts& counts() const noexcept { return counts_; }

 private:
  using Clock = std::chrono::steady_clock;
  struct Pending {
    Clock::time_point release;
    std::vector<std::uint8_t> bytes;
  };

  void enqueue(std::vector<std::uint8_t> bytes, Clock::time_point release) {
    // FIFO: nothing leaves before what came in ahead of it.
    if (!queue_.empty() && queue_.back().release > release) release = queue_.back().release;
    queue_.push_back({release, std::move(bytes)});
  }

  void forward_due() {
    const auto now = Clock::now();
    while (!queue_.empty() && queue_.front().release <= now) {
      if (socket_.send_to(target_port_, queue_.front().bytes)) {
        ++counts_.forwarded;
      } else {
        ++counts_.send_failures;
      }
      queue_.pop_front();
    }
  }

  void on_datagram(std::vector<std::uint8_t> bytes) {
    const auto now = Clock::now();
    if (!impairing_.load()) {
      ++counts_.passed_before;
      enqueue(std::move(bytes), now);
      return;
    }
    const std::uint64_t i = counts_.received++;
    const bool in_tail = i + plan_.tail >= plan_.expected_total;
    if (have_held_) {
      // The datagram after a held one passes, then the held one follows it.
      enqueue(std::move(bytes), now);
      enqueue(std::move(held_), now);
      have_held_ = false;
      return;
    }
    const double r = in_tail ? 1.0 : uniform_(rng_);
    double edge = plan_.drop_p;
    if (r < edge) {
      ++counts_.dropped;
      return;
    }
    if (r < (edge += plan_.duplicate_p)) {
      ++counts_.duplicated;
      enqueue(bytes, now);
      enqueue(std::move(bytes), now);
      return;
    }
    if (r < (edge += plan_.reorder_p)) {
      ++counts_.reordered;
      held_ = std::move(bytes);
      have_held_ = true;
      return;
    }
    if (r < (edge += plan_.delay_p)) {
      ++counts_.delayed;
      const int ms = 1 + static_cast<int>(rng_() % static_cast<std::uint64_t>(plan_.max_delay_ms));
      enqueue(std::move(bytes), now + std::chrono::milliseconds(ms));
      return;
    }
    enqueue(std::move(bytes), now);
  }

  void run() {
    std::vector<std::uint8_t> buf(2048);
    while (!stop_.load()) {
      std::uint32_t drops = 0;
      std::uint16_t from = 0;
      const ssize_t n = socket_.receive(buf, 1, &from, &drops);
      if (n >= 0) {
        counts_.kernel_drops = drops;
        const std::span<const std::uint8_t> bytes(buf.data(), static_cast<std::size_t>(n));
        if (from == target_port_) {
          if (client_port_ != 0 && socket_.send_to(client_port_, bytes)) ++counts_.returned;
        } else {
          client_port_ = from;
          on_datagram(std::vector<std::uint8_t>(bytes.begin(), bytes.end()));
          client_.store(client_.load() + 1);
        }
      }
      forward_due();
      if (counts_.received == plan_.expected_total && queue_.empty() && !have_held_) {
        finished_.store(true);
      }
    }
  }

  std::uint16_t target_port_;
  std::uint16_t client_port_ = 0;
  ProxyPlan plan_;
  UdpSocket socket_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  std::deque<Pending> queue_;
  std::vector<std::uint8_t> held_;
  bool have_held_ = false;
  ProxyCounts counts_;
  std::atomic<bool> impairing_{false};
  std::atomic<std::uint64_t> client_{0};
  std::atomic<bool> finished_{false};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace rtms::net::test
