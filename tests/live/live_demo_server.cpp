// live_demo_server: the live server with demo channels, for testing Foxglove-like clients
// (tests/live/foxglove_client.py) against the real server code. Not a program of rtms: no
// control step runs; the values are synthetic.
//
//   live_demo_server [--port 0] [--token T] [--seconds 0] [--invalid-every 0]
//
// Channels: /rtms/demo/cycle (1 kHz), /rtms/demo/cycle_50hz (every 20th cycle) and
// /rtms/demo/status (1 Hz), each with a JSON Schema. --invalid-every N makes every N-th
// cycle message break its schema (wake_us a string), so a client's schema check can be
// shown to fail. Prints "live_demo_server: listening on ws://127.0.0.1:PORT/" once it
// listens, and its statistics as one JSON line on exit (after --seconds, or on SIGINT or
// SIGTERM).

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "rtms/live/server.hpp"

namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

constexpr auto kPeriod = 1ms;              // the cycle channel's rate, 1 kHz
constexpr std::uint64_t kDecimation = 20;  // the 50 Hz channel: every 20th cycle
constexpr std::uint64_t kStatusEvery = 1000;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) { g_stop = 1; }

std::string cycle_schema(const char* title) {
  json props = {{"t_s", {{"type", "number"}}},
                {"state", {{"type", "string"}, {"enum", {"BOOT", "READY", "RUNNING"}}}},
                {"wake_us", {{"type", "number"}, {"minimum", 0}}},
                {"flags", {{"type", "integer"}, {"minimum", 0}}}};
  json required = {"t_s", "state", "wake_us", "flags"};
  for (int i = 1; i <= 6; ++i) {
    const std::string key = "q" + std::to_string(i) + "_deg";
    props[key] = {{"type", "number"}};
    required.push_back(key);
  }
  return json{{"$schema", "https://json-schema.org/draft/2020-12/schema"},
              {"title", title},
              {"type", "object"},
              {"properties", props},
              {"required", required}}
      .dump();
}

std::string status_schema() {
  return json{{"$schema", "https://json-schema.org/draft/2020-12/schema"},
              {"title", "rtms demo status"},
              {"type", "object"},
              {"properties",
               {{"cycles", {{"type", "integer"}, {"minimum", 0}}},
                {"overruns", {{"type", "integer"}, {"minimum", 0}}},
                {"wake_histogram",
                 {{"type", "object"},
                  {"properties",
                   {{"edges_us", {{"type", "array"}, {"items", {{"type", "number"}}}}},
                    {"counts", {{"type", "array"}, {"items", {{"type", "integer"}}}}}}},
                  {"required", {"edges_us", "counts"}}}}}},
              {"required", {"cycles", "overruns", "wake_histogram"}}}
      .dump();
}

std::uint64_t wall_ns() {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                        std::chrono::system_clock::now().time_since_epoch())
                                        .count());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The live server with synthetic demo channels (a test program)"};
  rtms::live::ServerConfig config;
  config.name = "rtms live demo";
  config.port = 0;
  double seconds = 0.0;
  std::uint64_t invalid_every = 0;
  app.add_option("--port", config.port, "TCP port; 0: any free one")->capture_default_str();
  app.add_option("--token", config.token, "token the clients must present");
  app.add_option("--seconds", seconds, "run this long; 0: until SIGINT or SIGTERM");
  app.add_option("--invalid-every", invalid_every,
                 "every N-th cycle message breaks its schema; 0: never");
  CLI11_PARSE(app, argc, argv);

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  enum : std::size_t { kCycle, kCycle50Hz, kStatus };
  rtms::live::Server server(
      config, {
                  {"/rtms/demo/cycle", "rtms.DemoCycle", cycle_schema("rtms demo cycle")},
                  {"/rtms/demo/cycle_50hz", "rtms.DemoCycle", cycle_schema("rtms demo cycle")},
                  {"/rtms/demo/status", "rtms.DemoStatus", status_schema()},
              });
  try {
    server.start();
  } catch (const std::exception& e) {
    std::cerr << "live_demo_server: " << e.what() << "\n";
    return 1;
  }
  std::cout << "live_demo_server: listening on ws://127.0.0.1:" << server.port() << "/"
            << std::endl;

  const auto t0 = std::chrono::steady_clock::now();
  auto next = t0;
  std::uint64_t cycle = 0;
  while (g_stop == 0 && (seconds <= 0.0 || std::chrono::steady_clock::now() - t0 <
                                               std::chrono::duration<double>(seconds))) {
    const double t_s = static_cast<double>(cycle) * 1e-3;
    const bool want_cycle = server.has_subscribers(kCycle);
    const bool want_50hz = cycle % kDecimation == 0 && server.has_subscribers(kCycle50Hz);
    // Only a message somebody subscribes to is built: the pump's side of the contract.
    if (want_cycle || want_50hz) {
      json m = {
          {"t_s", t_s}, {"state", "RUNNING"}, {"wake_us", 8.0 + 2.0 * std::sin(t_s)}, {"flags", 0}};
      for (int i = 1; i <= 6; ++i) {
        m["q" + std::to_string(i) + "_deg"] = 30.0 * std::sin(t_s + i);
      }
      if (invalid_every != 0 && cycle % invalid_every == invalid_every - 1) m["wake_us"] = "late";
      const std::string text = m.dump();
      const auto t_ns = wall_ns();
      if (want_cycle) server.publish(kCycle, t_ns, text);
      if (want_50hz) server.publish(kCycle50Hz, t_ns, text);
    }
    if (cycle % kStatusEvery == 0 && server.has_subscribers(kStatus)) {
      const json status = {
          {"cycles", cycle},
          {"overruns", 0},
          {"wake_histogram", {{"edges_us", {0, 10, 20, 50}}, {"counts", {cycle, 0, 0, 0}}}}};
      server.publish(kStatus, wall_ns(), status.dump());
    }
    ++cycle;
    next += kPeriod;
    std::this_thread::sleep_until(next);
  }

  const auto s = server.stats();
  server.stop();
  std::cout << json{{"cycles", cycle},
                    {"connections_accepted", s.connections_accepted},
                    {"messages_published", s.messages_published},
                    {"messages_sent", s.messages_sent},
                    {"messages_dropped", s.messages_dropped},
                    {"clients_disconnected_slow", s.clients_disconnected_slow},
                    {"client_commands_refused", s.client_commands_refused},
                    {"refused_token", s.refused_token}}
                   .dump()
            << std::endl;
  return 0;
}
