#include "rtms/executive/telemetry_channel.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/stat.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "rtms/live/server.hpp"
#include "rtms/mcap/writer.hpp"

namespace rtms::executive {

SideChannels::SideChannels(const std::string& side_name) : side(side_name) {
  const std::string base = "/rtms/" + side + "/";
  cycle = base + "cycle";
  cycle_50hz = base + "cycle_50hz";
  events = base + "events";
  status = base + "status";
}

std::string type_name(const std::string& side, const char* what) {
  std::string n = "rtms." + side + what;
  if (n.size() > 5) n[5] = static_cast<char>(std::toupper(static_cast<unsigned char>(n[5])));
  return n;
}

Json event_schema(const std::string& side) {
  Json p = Json::object();
  p["t_s"] = Json{{"type", "number"}};
  for (const char* k : {"from", "to", "reason"}) p[k] = Json{{"type", "string"}};
  p["detail"] = Json{{"type", "integer"}};
  return Json{{"$schema", "https://json-schema.org/draft/2020-12/schema"},
              {"title", type_name(side, "Event")},
              {"description", "a state transition of the " + side},
              {"type", "object"},
              {"properties", std::move(p)},
              {"required", Json::array({"t_s", "from", "to", "reason", "detail"})},
              {"additionalProperties", false}};
}

namespace {

Json type_of(const Json& v) {
  switch (v.type()) {
    case Json::value_t::boolean:
      return Json{{"type", "boolean"}};
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
      return Json{{"type", "integer"}};
    case Json::value_t::number_float:
      // A non-finite figure is written as null.
      return Json{{"type", Json::array({"number", "null"})}};
    case Json::value_t::string:
      return Json{{"type", "string"}};
    case Json::value_t::array: {
      Json s{{"type", "array"}};
      if (!v.empty()) s["items"] = type_of(v.front());
      return s;
    }
    case Json::value_t::object: {
      Json p = Json::object(), req = Json::array();
      for (const auto& [k, x] : v.items()) {
        p[k] = type_of(x);
        req.push_back(k);
      }
      return Json{{"type", "object"},
                  {"properties", std::move(p)},
                  {"required", std::move(req)},
                  {"additionalProperties", false}};
    }
    default:
      return Json{{"type", "null"}};
  }
}

}  // namespace

Json schema_of(const Json& example, const std::string& title, const std::string& description) {
  Json s = type_of(example);
  Json out{{"$schema", "https://json-schema.org/draft/2020-12/schema"},
           {"title", title},
           {"description", description}};
  for (auto& [k, v] : s.items()) out[k] = v;
  return out;
}

std::string on_cpu(int cpu, const std::function<void()>& f) {
  std::string problem;
  std::exception_ptr failure;
  std::thread launcher([&] {
    if (cpu >= 0) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(static_cast<std::size_t>(cpu), &set);
      if (const int rc = pthread_setaffinity_np(pthread_self(), sizeof set, &set); rc != 0)
        problem = "CPU " + std::to_string(cpu) + " refused: " + std::strerror(rc);
    }
    try {
      f();
    } catch (...) {
      failure = std::current_exception();
    }
  });
  launcher.join();
  if (failure) std::rethrow_exception(failure);
  return problem;
}

std::string read_token_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    throw std::runtime_error("telemetry.live.token_file '" + path +
                             "' cannot be read: " + std::strerror(errno) +
                             " (write one with: rtms-keygen --token " + path + ")");
  if ((st.st_mode & S_IROTH) != 0)
    throw std::runtime_error("telemetry.live.token_file '" + path +
                             "' is world-readable; a token is a password: chmod 600 " + path);
  std::ifstream in(path);
  std::string token;
  std::getline(in, token);
  while (!token.empty() && (token.back() == ' ' || token.back() == '\r' || token.back() == '\t'))
    token.pop_back();
  std::size_t start = 0;
  while (start < token.size() && (token[start] == ' ' || token[start] == '\t')) ++start;
  token.erase(0, start);
  if (!in && !in.eof())
    throw std::runtime_error("telemetry.live.token_file '" + path + "': read error");
  if (token.empty())
    throw std::runtime_error("telemetry.live.token_file '" + path + "' holds no token");
  return token;
}

// ---- McapRecording -----------------------------------------------------------------

namespace {

mcap::Compression to_mcap(config::McapCompression c) {
  switch (c) {
    case config::McapCompression::kLz4:
      return mcap::Compression::kLz4;
    case config::McapCompression::kNone:
      return mcap::Compression::kNone;
    case config::McapCompression::kZstd:
      break;
  }
  return mcap::Compression::kZstd;
}

std::uint64_t wall_ns(std::int64_t wall_origin_ns, std::int64_t t_ns) {
  const std::int64_t t = wall_origin_ns + t_ns;
  return t > 0 ? static_cast<std::uint64_t>(t) : 0;
}

}  // namespace

McapRecording::McapRecording(const std::string& path, config::McapCompression compression,
                             const ChannelSchemas& s, std::int64_t wall_origin_ns)
    : wall_origin_ns_(wall_origin_ns) {
  mcap::WriterOptions o;
  o.compression = to_mcap(compression);
  writer_ = std::make_unique<mcap::Writer>(o);
  writer_->open(path);
  const auto add = [&](const std::string& topic, const std::string& name, const Json& schema) {
    const std::uint16_t id = writer_->add_schema(name, "jsonschema", schema.dump());
    return writer_->add_channel(id, topic, "json");
  };
  ch_cycle_ = add(s.names.cycle, s.cycle_name, s.cycle);
  ch_50hz_ = add(s.names.cycle_50hz, s.cycle_name, s.cycle);
  ch_events_ = add(s.names.events, s.event.value("title", "rtms.Event"), s.event);
  ch_status_ = add(s.names.status, s.status.value("title", "rtms.Status"), s.status);
}

McapRecording::~McapRecording() = default;

void McapRecording::write(std::uint16_t channel, std::uint32_t& seq, std::int64_t t_ns,
                          const std::string& json) {
  const std::uint64_t t = wall_ns(wall_origin_ns_, t_ns);
  writer_->write(channel, seq++, t, t, json);
}

void McapRecording::cycle(std::int64_t t_ns, const std::string& json) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) return;
  write(ch_cycle_, seq_cycle_, t_ns, json);
  const std::int64_t slot = t_ns / kCycle50HzPeriodNs;
  if (slot != last_50hz_slot_) {
    last_50hz_slot_ = slot;
    write(ch_50hz_, seq_50hz_, t_ns, json);
  }
}

void McapRecording::note(bool status, std::int64_t t_ns, const std::string& json) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) return;
  if (status)
    write(ch_status_, seq_status_, t_ns, json);
  else
    write(ch_events_, seq_events_, t_ns, json);
}

void McapRecording::close() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) return;
  closed_ = true;
  writer_->close();
}

std::uint64_t McapRecording::messages() const noexcept { return writer_->messages_written(); }

// ---- LiveServer --------------------------------------------------------------------

LiveServer::LiveServer(const config::LiveOutput& o, const std::string& program)
    : bind_address_(o.bind_address) {
  live::ServerConfig c;
  c.name = program;
  c.bind_address = o.bind_address;
  c.port = o.port;
  c.allowed_peers = o.allowed_peers;
  if (!o.token_file.empty()) c.token = read_token_file(o.token_file);
  c.max_clients = static_cast<std::size_t>(o.max_clients);
  c.client_queue_messages = static_cast<std::size_t>(o.client_queue_messages);
  // Checked now, so a bad address or token fails the start as a bad config does; the
  // channels are advertised at start(), once the status schema is known.
  live::validate(c);
  config_ = std::make_unique<live::ServerConfig>(std::move(c));
}

LiveServer::~LiveServer() { stop(); }

namespace {
/// Transitions a late client is sent (the page's log shows fewer).
constexpr std::size_t kLatchedEvents = 100;
}  // namespace

std::string LiveServer::start(std::int64_t wall_origin_ns, const ChannelSchemas& s) {
  wall_origin_ns_ = wall_origin_ns;
  std::vector<live::ChannelSpec> channels{
      {s.names.cycle, s.cycle_name, s.cycle.dump()},
      {s.names.cycle_50hz, s.cycle_name, s.cycle.dump()},
      // A client that joins late still gets the transition log and the last status.
      {s.names.events, s.event.value("title", "rtms.Event"), s.event.dump(), kLatchedEvents},
      {s.names.status, s.status.value("title", "rtms.Status"), s.status.dump(), 1}};
  try {
    server_ = std::make_unique<live::Server>(*config_, std::move(channels));
    server_->start();
  } catch (const std::exception& e) {
    server_.reset();
    error_ = e.what();
    return "warning: live view off: " + error_ + "; the session runs without it";
  }
  serving_.store(true, std::memory_order_release);
  const std::string host = bind_address_ + ":" + std::to_string(server_->port());
  return "live view: http://" + host + "/ (the operator page; Foxglove: ws://" + host + ")";
}

void LiveServer::stop() {
  serving_.store(false, std::memory_order_release);
  if (server_) server_->stop();
}

bool LiveServer::wants(bool decimated) const noexcept {
  return serving() && server_->has_subscribers(decimated ? 1 : 0);
}

bool LiveServer::wants_cycles() const noexcept { return wants(false) || wants(true); }

void LiveServer::cycle(std::int64_t t_ns, const std::string& json, bool full, bool decimated) {
  const std::uint64_t t = wall_ns(wall_origin_ns_, t_ns);
  std::lock_guard<std::mutex> lock(publish_mutex_);
  if (full) server_->publish(0, t, json);
  if (decimated) server_->publish(1, t, json);
}

void LiveServer::note(bool status, std::int64_t t_ns, const std::string& json) {
  if (!serving()) return;
  std::lock_guard<std::mutex> lock(publish_mutex_);
  server_->publish(status ? 3 : 2, wall_ns(wall_origin_ns_, t_ns), json);
}

Json LiveServer::summary(std::uint64_t ring_dropped) const {
  Json j;
  j["serving"] = server_ != nullptr;
  if (!server_) {
    j["error"] = error_;
    return j;
  }
  const live::ServerStats s = server_->stats();
  j["address"] = bind_address_ + ":" + std::to_string(server_->port());
  j["connections_accepted"] = s.connections_accepted;
  j["refused_peer"] = s.refused_peer;
  j["refused_token"] = s.refused_token;
  j["refused_subprotocol"] = s.refused_subprotocol;
  j["refused_full"] = s.refused_full;
  j["refused_other"] = s.refused_other;
  j["messages_published"] = s.messages_published;
  j["messages_sent"] = s.messages_sent;
  j["messages_dropped"] = s.messages_dropped;
  j["clients_disconnected_slow"] = s.clients_disconnected_slow;
  j["client_commands_refused"] = s.client_commands_refused;
  j["pump_ring_dropped"] = ring_dropped;
  Json clients = Json::array();
  for (const auto& c : s.clients)
    clients.push_back(Json{{"peer", c.peer},
                           {"sent", c.sent},
                           {"dropped", c.dropped},
                           {"subscriptions", c.subscriptions}});
  j["clients"] = std::move(clients);
  return j;
}

}  // namespace rtms::executive
