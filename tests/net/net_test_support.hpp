#pragma once
// Shared pieces of the net suites: a plain UDP socket on 127.0.0.1, key files in a
// private temporary directory, and a bounded wait for a condition another thread makes
// true (a liveness bound, never a timing assertion).

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <span>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "rtms/net/auth.hpp"
#include "rtms/net/link_config.hpp"

namespace rtms::net::test {

inline constexpr const char* kLoopback = "127.0.0.1";

/// A bound, non-blocking UDP socket on 127.0.0.1 (port 0: the kernel picks).
class UdpSocket {
 public:
  explicit UdpSocket(std::uint16_t port = 0, int rcvbuf_bytes = 0) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (fd_ < 0) throw std::runtime_error("socket");
    if (rcvbuf_bytes > 0) {
      if (::setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf_bytes, sizeof rcvbuf_bytes) != 0) {
        ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf_bytes, sizeof rcvbuf_bytes);
      }
    }
    const int on = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on);
    sockaddr_in sa = address(port);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0) {
      ::close(fd_);
      throw std::runtime_error("bind");
    }
    socklen_t len = sizeof sa;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&sa), &len);
    port_ = ntohs(sa.sin_port);
  }
  ~UdpSocket() { ::close(fd_); }
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  [[nodiscard]] std::uint16_t port() const noexcept { return port_; }
  [[nodiscard]] int fd() const noexcept { return fd_; }

  static sockaddr_in address(std::uint16_t port) {
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_port = htons(port);
    ::inet_pton(AF_INET, kLoopback, &sa.sin_addr);
    return sa;
  }

  /// Sends to 127.0.0.1:port; true if the kernel took the whole datagram.
  bool send_to(std::uint16_t port, std::span<const std::uint8_t> data) const {
    const sockaddr_in sa = address(port);
    const ssize_t n = ::sendto(fd_, data.data(), data.size(), 0,
                               reinterpret_cast<const sockaddr*>(&sa), sizeof sa);
    return n == static_cast<ssize_t>(data.size());
  }

  /// Receives one datagram if one arrives within timeout_ms; its size, or -1.
  ssize_t receive(std::span<std::uint8_t> buf, int timeout_ms, std::uint16_t* from_port = nullptr,
                  std::uint32_t* kernel_drops = nullptr) const {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) return -1;
    sockaddr_in from{};
    iovec iov{buf.data(), buf.size()};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(std::uint32_t))];
    msghdr msg{};
    msg.msg_name = &from;
    msg.msg_namelen = sizeof from;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n >= 0 && from_port != nullptr) *from_port = ntohs(from.sin_port);
    if (n >= 0 && kernel_drops != nullptr) {
      for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
          std::memcpy(kernel_drops, CMSG_DATA(c), sizeof *kernel_drops);
        }
      }
    }
    return n;
  }

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
};

/// A private temporary directory (mode 0700), removed with its files at the end.
class TempDir {
 public:
  TempDir() {
    char name[] = "/tmp/rtms-net-test-XXXXXX";
    if (::mkdtemp(name) == nullptr) throw std::runtime_error("mkdtemp");
    path_ = name;
  }
  ~TempDir() {
    for (const std::string& f : files_) ::unlink(f.c_str());
    ::rmdir(path_.c_str());
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  /// Writes bytes to a new file with the given mode; returns its path.
  std::string write(const std::string& name, std::span<const std::uint8_t> bytes,
                    mode_t mode = 0600) {
    const std::string path = path_ + "/" + name;
    ::unlink(path.c_str());
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (fd < 0) throw std::runtime_error("open " + path);
    if (!bytes.empty() &&
        ::write(fd, bytes.data(), bytes.size()) != static_cast<ssize_t>(bytes.size())) {
      ::close(fd);
      throw std::runtime_error("write " + path);
    }
    ::fchmod(fd, mode);  // explicit, so the process umask does not decide the test
    ::close(fd);
    files_.push_back(path);
    return path;
  }
  std::string write(const std::string& name, const std::string& text, mode_t mode = 0600) {
    return write(name,
                 std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(text.data()),
                                               text.size()),
                 mode);
  }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
  std::vector<std::string> files_;
};

/// A fixed test key (not all zeros), different per `salt`.
inline std::array<std::uint8_t, kKeyBytes> key_bytes(std::uint8_t salt = 0) {
  std::array<std::uint8_t, kKeyBytes> k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(i * 7 + 1 + salt);
  return k;
}

/// Polls `done` until it holds or `limit` passes; true if it held. The limit only keeps
/// a broken build from hanging: it is far above anything a passing run needs, on any
/// machine, so it is no timing assertion.
inline bool wait_until(const std::function<bool()>& done,
                       std::chrono::milliseconds limit = std::chrono::seconds(30)) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  return true;
}

/// A config for a link on 127.0.0.1 with a kernel-picked port and the given key file.
inline LinkConfig loopback_config(const std::string& key_file) {
  LinkConfig c;
  c.bind_address = kLoopback;
  c.bind_port = 0;
  c.key_file = key_file;
  c.auth = key_file.empty() ? AuthMode::kNone : AuthMode::kKeyFile;
  return c;
}

}  // namespace rtms::net::test
