#pragma once
// SocketCAN transport: one CAN_RAW socket, non-blocking, on a Linux CAN interface.
//
// - receive filters from set_filters() (CAN_RAW_FILTER); error frames on for bus-off,
//   controller problems (warning, passive), restarts, tx timeouts and transceiver
//   problems (CAN_RAW_ERR_FILTER), decoded by error_frame.hpp;
// - SO_TIMESTAMP on each received frame, converted from the wall clock to the monotonic
//   clock (the clock rtms runs on) by the offset between the two sampled at receive;
// - SO_RXQ_OVFL: the socket's cumulative drop count rides on every frame and becomes
//   rx_dropped;
// - send never blocks: EAGAIN (socket buffer full) and ENOBUFS (interface queue full)
//   are returned and counted, ENETDOWN and friends are kDown;
// - CAN FD optional (CAN_RAW_FD_FRAMES).
//
// Every system call goes through SysCalls, so the socket code is tested without a
// kernel CAN socket (the build machines have none): the tests script the calls.

#include <sys/socket.h>
#include <sys/types.h>

#include <array>
#include <cstdint>
#include <ctime>
#include <string>

#include "rtms/drivers/can/transport.hpp"

struct can_frame;
struct canfd_frame;

namespace rtms::drivers::can {

/// The system calls the transport makes, one virtual per call; each has the POSIX
/// contract (returns -1 and sets errno on failure).
class SysCalls {
 public:
  virtual ~SysCalls() = default;
  virtual int socket(int domain, int type, int protocol) noexcept = 0;
  virtual int setsockopt(int fd, int level, int name, const void* value,
                         socklen_t len) noexcept = 0;
  /// if_nametoindex(3); 0 and errno when there is no such interface.
  virtual unsigned if_nametoindex(const char* name) noexcept = 0;
  virtual int bind(int fd, const sockaddr* addr, socklen_t len) noexcept = 0;
  virtual ssize_t write(int fd, const void* buf, std::size_t len) noexcept = 0;
  virtual ssize_t recvmsg(int fd, msghdr* msg, int flags) noexcept = 0;
  virtual int close(int fd) noexcept = 0;
  /// clock_gettime(2) in ns.
  virtual std::int64_t clock_ns(clockid_t clock) noexcept = 0;
};

/// The real system calls.
SysCalls& linux_syscalls() noexcept;

struct SocketCanConfig {
  std::string interface = "can0";
  bool fd = false;           ///< enable CAN FD frames (the interface must be FD-capable)
  bool receive_own = false;  ///< CAN_RAW_RECV_OWN_MSGS (recording one's own frames)
  /// SO_RCVBUF request in bytes (0: the kernel default). The kernel doubles it.
  int receive_buffer_bytes = 0;
};

// Frame conversion between rtms and the kernel's structs (exposed for the tests).
void to_linux(const CanFrame& in, ::can_frame& out) noexcept;
void to_linux(const CanFrame& in, ::canfd_frame& out) noexcept;
/// From a classic frame read off a socket.
CanFrame from_linux(const ::can_frame& in) noexcept;
/// From an FD frame read off a socket.
CanFrame from_linux(const ::canfd_frame& in) noexcept;
/// A wall-clock timestamp as monotonic time, given both clocks sampled now.
[[nodiscard]] constexpr std::int64_t realtime_to_monotonic_ns(std::int64_t stamp_real_ns,
                                                              std::int64_t now_real_ns,
                                                              std::int64_t now_mono_ns) noexcept {
  return stamp_real_ns - (now_real_ns - now_mono_ns);
}

class SocketCanTransport final : public Transport {
 public:
  /// Opens and binds the socket. Throws std::runtime_error naming the interface, the
  /// failed call and errno's text (and, for a missing AF_CAN, what to load).
  explicit SocketCanTransport(const SocketCanConfig& config, SysCalls& sys = linux_syscalls());
  ~SocketCanTransport() override;
  SocketCanTransport(const SocketCanTransport&) = delete;
  SocketCanTransport& operator=(const SocketCanTransport&) = delete;

  SendResult send(const CanFrame& frame) noexcept override;
  bool receive(TimedFrame& out) noexcept override;
  void set_filters(std::span<const CanFilter> filters) override;
  [[nodiscard]] TransportCounters counters() const noexcept override { return counters_; }
  [[nodiscard]] bool fd_capable() const noexcept override { return config_.fd; }
  [[nodiscard]] std::string_view name() const noexcept override { return config_.interface; }
  /// Whether the last send or receive found the interface down (ENETDOWN, ENXIO, ENODEV).
  [[nodiscard]] bool down() const noexcept { return down_; }

 private:
  [[noreturn]] void fail(const std::string& call, int error) const;
  void option(int level, int name, const void* value, socklen_t len, const char* what);

  SocketCanConfig config_;
  SysCalls& sys_;
  int fd_ = -1;
  bool down_ = false;
  std::uint32_t last_overflow_ = 0;  // SO_RXQ_OVFL is cumulative per socket
  TransportCounters counters_{};
  // recvmsg's buffers, preallocated: one FD-sized frame and the two control messages.
  alignas(8) std::array<std::uint8_t, 72> rx_buf_{};
  alignas(8) std::array<std::uint8_t, 128> control_buf_{};
};

}  // namespace rtms::drivers::can
