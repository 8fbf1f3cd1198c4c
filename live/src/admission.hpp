#pragma once
// Who may connect: the configuration's rules (validate()), the peer address, the token
// and the subprotocol. Pure functions, no sockets.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <boost/asio/ip/address.hpp>

#include "rtms/live/server.hpp"

namespace rtms::live::admission {

/// An IPv4 peer reaching an IPv6 socket shows as ::ffff:a.b.c.d; the rules use a.b.c.d.
[[nodiscard]] boost::asio::ip::address canonical(const boost::asio::ip::address& a);

/// allowed_peers, parsed (validate() has checked them).
[[nodiscard]] std::vector<boost::asio::ip::address> parse_peers(const ServerConfig& config);

/// Empty `allowed`: any peer (validate() allows that on a loopback bind only).
[[nodiscard]] bool peer_allowed(const boost::asio::ip::address& peer,
                                const std::vector<boost::asio::ip::address>& allowed);

/// Compares in time that depends on the lengths only, not on where the strings differ.
[[nodiscard]] bool equal_constant_time(std::string_view presented,
                                       std::string_view expected) noexcept;

/// The path of a request target ("/?token=x" -> "/").
[[nodiscard]] std::string_view target_path(std::string_view target) noexcept;

/// The percent-decoded value of `token` in a request target's query, if any.
[[nodiscard]] std::optional<std::string> query_token(std::string_view target);

/// T of an `Authorization: Bearer T` header value, if it is one.
[[nodiscard]] std::optional<std::string_view> bearer_token(std::string_view authorization);

/// Whether a Sec-WebSocket-Protocol value (a comma-separated list) offers `wanted`.
[[nodiscard]] bool offers_subprotocol(std::string_view header, std::string_view wanted) noexcept;

}  // namespace rtms::live::admission
