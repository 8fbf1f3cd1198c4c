// The live server's publish() as the executive's pump calls it: with nobody subscribed (the
// common case: one atomic load) and with one reading client on 127.0.0.1 (a copy into a
// shared buffer, a ring push and, when the io thread sleeps, a post that wakes it). The
// calls are paced 50 µs apart (20 kHz, far above rtms's ~1.1 kHz, yet slow enough for the
// io thread and the reader to keep up on two shared cores): a full queue would time the
// cheaper drop path instead, so "dropped" should stay 0. Peer in the same
// run: the payload's copy into a fresh shared buffer alone, publish()'s floor.
// Counters: p50/p99/p999/max_ns per call (tail_timer.hpp), and the server's sent and
// dropped messages over the run.

#include <benchmark/benchmark.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <utility>  // before Asio: 1.74's awaitable.hpp uses std::exchange without including it

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

#include "rtms/live/server.hpp"
#include "tail_timer.hpp"

namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using clock_type = std::chrono::steady_clock;

constexpr auto kPacing = std::chrono::microseconds(50);
constexpr std::size_t kPayloadBytes = 1000;  // about one slave cycle message

std::string cycle_like_payload() {
  std::string s = R"({"t_s":12.345,"state":"RUNNING")";
  for (int i = 0; s.size() + 24 < kPayloadBytes; ++i) {
    s += ",\"f" + std::to_string(i) + "\":" + std::to_string(0.123456 * i);
  }
  return s + "}";
}

// A client that subscribes to channel 0 and reads until the server closes it.
class Reader {
 public:
  explicit Reader(std::uint16_t port) {
    ws_.next_layer().connect({asio::ip::make_address("127.0.0.1"), port});
    ws_.set_option(websocket::stream_base::decorator([](websocket::request_type& req) {
      req.set(beast::http::field::sec_websocket_protocol, "foxglove.websocket.v1");
    }));
    ws_.handshake("127.0.0.1", "/");
    ws_.write(asio::buffer(
        std::string(R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":0}]})")));
    thread_ = std::thread([this] {
      beast::flat_buffer buffer;
      beast::error_code ec;
      while (!ec) {
        ws_.read(buffer, ec);
        buffer.consume(buffer.size());
      }
    });
  }
  ~Reader() { thread_.join(); }  // after the server has stopped, so the read has ended

 private:
  asio::io_context io_;
  websocket::stream<tcp::socket> ws_{io_};
  std::thread thread_;
};

void BM_LivePublish(benchmark::State& state) {
  rtms::live::ServerConfig config;
  config.port = 0;
  rtms::live::Server server(config, {{"/bench/cycle", "rtms.BenchCycle", R"({"type":"object"})"}});
  server.start();
  std::unique_ptr<Reader> reader;
  if (state.range(0) > 0) {
    reader = std::make_unique<Reader>(server.port());
    while (!server.has_subscribers(0)) std::this_thread::yield();
  }
  const std::string payload = cycle_like_payload();
  rtms::bench::TailTimer timer;
  std::uint64_t t_ns = 0;
  auto next = clock_type::now();
  for (auto _ : state) {
    const auto a = clock_type::now();
    server.publish(0, ++t_ns, payload);
    const auto b = clock_type::now();
    timer.record(a, b);
    state.SetIterationTime(std::chrono::duration<double>(b - a).count());
    next += kPacing;
    while (clock_type::now() < next) {
    }
  }
  // Let the io thread finish what is queued before counting.
  const auto settle = clock_type::now() + std::chrono::seconds(2);
  while (state.range(0) > 0 && clock_type::now() < settle) {
    const auto s = server.stats();
    if (s.messages_sent + s.messages_dropped >= s.messages_published) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const auto s = server.stats();
  server.stop();
  reader.reset();
  timer.report(state);
  state.counters["sent"] = static_cast<double>(s.messages_sent);
  state.counters["dropped"] = static_cast<double>(s.messages_dropped);
  state.SetLabel(state.range(0) == 0 ? "no subscriber" : "1 reading client");
}
BENCHMARK(BM_LivePublish)->Arg(0)->Arg(1)->UseManualTime()->Iterations(100'000);

// Peer: what publish() does at least once someone subscribes, the payload's copy into a
// fresh shared buffer.
void BM_LivePublishPeer_SharedCopy(benchmark::State& state) {
  const std::string payload = cycle_like_payload();
  rtms::bench::TailTimer timer;
  for (auto _ : state) {
    const auto a = clock_type::now();
    auto copy = std::make_shared<const std::string>(payload);
    benchmark::DoNotOptimize(copy);
    const auto b = clock_type::now();
    timer.record(a, b);
    state.SetIterationTime(std::chrono::duration<double>(b - a).count());
  }
  timer.report(state);
}
BENCHMARK(BM_LivePublishPeer_SharedCopy)->UseManualTime()->Iterations(200'000);

}  // namespace
