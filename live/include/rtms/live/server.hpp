#pragma once
// The live server: a read-only Foxglove WebSocket server (subprotocol
// foxglove.websocket.v1, JSON messages) that also serves the operator page at HTTP GET /.
// docs/live-server.md describes the protocol subset, the admission rules, the queues and
// the statistics.
//
// It is for the executive's non-rt threads only. The rt loop never calls it: a pump
// thread drains the rt ring and calls publish(), which hands each message to the
// server's own io thread through a bounded lock-free ring and never waits for a client
// or the network. Everything that touches a socket runs on that one io thread.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace rtms::live {

/// The subprotocol a client must offer at the upgrade.
inline constexpr std::string_view kSubprotocol = "foxglove.websocket.v1";

/// One advertised channel; its id is its index in the list given to the Server.
struct ChannelSpec {
  std::string topic;        // "/rtms/slave/cycle"
  std::string schema_name;  // "rtms.SlaveCycle"
  std::string schema;       // JSON Schema text (schemaEncoding "jsonschema"); messages are "json"
  /// Latched: the last `latched` messages published on this channel go to each new
  /// subscriber as soon as it subscribes (a transition log, the last status), so a client
  /// that joins late sees them. 0: only what is published after it subscribed.
  std::size_t latched = 0;
};

struct ServerConfig {
  std::string name = "rtms";  // serverInfo.name
  std::string bind_address = "127.0.0.1";
  std::uint16_t port = 8765;  // 0: any free port (tests)
  /// Peer IP addresses allowed to connect; empty on a loopback bind = any local peer.
  std::vector<std::string> allowed_peers;
  /// Presented by the client at the upgrade (`?token=T` in the URL or
  /// `Authorization: Bearer T`) and for the page (`?token=T`); compared in constant time.
  /// Empty: no token asked (allowed on a loopback bind only).
  std::string token;
  std::size_t max_clients = 8;
  /// Per-client bounded queue; when it is full that client's message is dropped and counted.
  std::size_t client_queue_messages = 2048;
  /// A client that has not completed a write for this long while messages wait for it is
  /// disconnected (counted): it has stopped reading, and its queue would only grow stale.
  std::int64_t stall_timeout_ms = 3000;
  /// Served at GET / (text/html); empty: the embedded operator page.
  std::string page_html;
};

/// Throws std::invalid_argument with a message a user can act on when `config` cannot be
/// served safely: bind_address or an allowed peer not an IP address; a bind beyond
/// loopback without both allowed_peers and a token; a token with characters that cannot
/// travel in a URL unescaped; max_clients, client_queue_messages or stall_timeout_ms 0.
void validate(const ServerConfig& config);

struct ClientStats {
  std::string peer;  // "127.0.0.1:53422"
  std::uint64_t sent = 0;
  std::uint64_t dropped = 0;  // messages dropped because this client's queue was full
  std::size_t subscriptions = 0;
};

struct ServerStats {
  std::uint64_t connections_accepted = 0;  // WebSocket sessions admitted
  std::uint64_t refused_peer = 0;          // 403: peer not in allowed_peers (page or upgrade)
  std::uint64_t refused_token = 0;         // 401: token missing or wrong (page or upgrade)
  std::uint64_t refused_subprotocol = 0;   // 400: upgrade without foxglove.websocket.v1
  std::uint64_t refused_full = 0;          // 503: max_clients sessions already open
  std::uint64_t refused_other = 0;         // 404, malformed or timed-out requests, overload
  std::uint64_t messages_published = 0;    // publish() calls
  std::uint64_t messages_sent = 0;         // message frames written to clients, all clients
  /// Messages not delivered: every client's full-queue drops, plus messages dropped
  /// before any client because the hand-off ring to the io thread was full.
  std::uint64_t messages_dropped = 0;
  std::uint64_t clients_disconnected_slow = 0;  // stalled for stall_timeout_ms
  /// Client messages refused: ops of a read-only server (advertise, publish, parameters,
  /// services, ...), malformed or oversized messages, bad subscribe or unsubscribe entries.
  std::uint64_t client_commands_refused = 0;
  std::size_t clients_now = 0;
  std::vector<ClientStats> clients;
};

class Server {
 public:
  /// Validates `config` (see validate()) and the channels (non-empty unique topics, a
  /// schema that parses as JSON); throws std::invalid_argument. Channel ids = index.
  Server(ServerConfig config, std::vector<ChannelSpec> channels);
  ~Server();  // stops
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Binds, listens and starts the io thread. Throws std::runtime_error naming
  /// address:port and the reason (e.g. "Address already in use"); std::logic_error when
  /// called twice.
  void start();
  /// Closes every client and the listener and joins the io thread; idempotent.
  void stop();
  /// The bound port (after start(); before, the configured one).
  [[nodiscard]] std::uint16_t port() const;

  /// One producer thread (the pump). Queues `json` for each client subscribed to
  /// `channel` with timestamp t_ns. Never blocks on a client or the network: when nobody
  /// subscribes it is one atomic load; otherwise one copy of `json` into a shared buffer
  /// and a push into a bounded lock-free ring (full: dropped and counted). An unknown
  /// channel, or a call before start() or after stop(), is ignored.
  void publish(std::size_t channel, std::uint64_t t_ns, std::string_view json);
  /// Whether any client subscribes to `channel` now (an atomic read), so the pump can
  /// skip building a message nobody wants.
  [[nodiscard]] bool has_subscribers(std::size_t channel) const noexcept;
  /// A snapshot; callable from any thread, takes a lock the io thread holds only while a
  /// client connects or leaves.
  [[nodiscard]] ServerStats stats() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

/// The operator page (live/page/index.html) as built into the library.
[[nodiscard]] std::string_view embedded_page() noexcept;

}  // namespace rtms::live
