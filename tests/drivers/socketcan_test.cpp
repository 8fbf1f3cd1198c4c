// The SocketCAN transport, through a scripted system-call layer (the build machines'
// kernel has no AF_CAN): the socket set-up, frame conversion, timestamps, the overflow
// counter, error frames, and what each errno becomes.

#include "rtms/drivers/can/socketcan.hpp"

#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <sys/time.h>

#include <cerrno>
#include <cstring>
#include <deque>
#include <optional>
#include <vector>

#include "rtms/drivers/can/error_frame.hpp"
#include "rtms/drivers/canopen/canopen.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/rt/clock.hpp"

namespace rtms::drivers::can {
namespace {

struct Option {
  int level;
  int name;
  std::vector<std::uint8_t> value;
};

struct Incoming {
  std::vector<std::uint8_t> bytes;    // what the read returns
  std::optional<timeval> stamp;       // SO_TIMESTAMP
  std::optional<std::uint32_t> ovfl;  // SO_RXQ_OVFL
  int error = 0;                      // != 0: the read fails with this errno
};

class ScriptedSysCalls final : public SysCalls {
 public:
  int socket_errno = 0;
  int failing_option = -1;
  std::vector<Option> options;
  sockaddr_can bound{};
  bool closed = false;
  std::vector<std::vector<std::uint8_t>> written;
  std::deque<int> write_errors;  // 0 = success
  std::deque<Incoming> incoming;
  std::int64_t real_now_ns = 1'700'000'000'000'000'000;
  std::int64_t mono_now_ns = 5'000'000'000;

  int socket(int domain, int type, int protocol) noexcept override {
    if (socket_errno != 0) {
      errno = socket_errno;
      return -1;
    }
    EXPECT_EQ(domain, PF_CAN);
    EXPECT_EQ(protocol, CAN_RAW);
    EXPECT_NE(type & SOCK_NONBLOCK, 0) << "the socket must be non-blocking";
    return 7;
  }
  int setsockopt(int fd, int level, int name, const void* value, socklen_t len) noexcept override {
    EXPECT_EQ(fd, 7);
    if (name == failing_option) {
      errno = ENOPROTOOPT;
      return -1;
    }
    const auto* p = static_cast<const std::uint8_t*>(value);
    options.push_back({level, name, std::vector<std::uint8_t>(p, p + len)});
    return 0;
  }
  unsigned if_nametoindex(const char* name) noexcept override {
    if (std::strcmp(name, "can0") == 0) return 3;
    errno = ENODEV;
    return 0;
  }
  int bind(int, const sockaddr* addr, socklen_t len) noexcept override {
    EXPECT_EQ(len, sizeof(sockaddr_can));
    std::memcpy(&bound, addr, sizeof bound);
    return 0;
  }
  ssize_t write(int, const void* buf, std::size_t len) noexcept override {
    if (!write_errors.empty()) {
      const int e = write_errors.front();
      write_errors.pop_front();
      if (e != 0) {
        errno = e;
        return -1;
      }
    }
    const auto* p = static_cast<const std::uint8_t*>(buf);
    written.emplace_back(p, p + len);
    return static_cast<ssize_t>(len);
  }
  ssize_t recvmsg(int, msghdr* msg, int flags) noexcept override {
    EXPECT_NE(flags & MSG_DONTWAIT, 0);
    if (incoming.empty()) {
      errno = EAGAIN;
      return -1;
    }
    Incoming in = std::move(incoming.front());  // a move: the fake must not allocate either
    incoming.pop_front();
    if (in.error != 0) {
      errno = in.error;
      return -1;
    }
    std::memcpy(msg->msg_iov[0].iov_base, in.bytes.data(), in.bytes.size());
    // Control messages laid out the way the kernel does (CMSG_* macros).
    std::size_t used = 0;
    auto* base = static_cast<std::uint8_t*>(msg->msg_control);
    if (in.stamp) {
      auto* c = reinterpret_cast<cmsghdr*>(base + used);
      c->cmsg_level = SOL_SOCKET;
      c->cmsg_type = SCM_TIMESTAMP;
      c->cmsg_len = CMSG_LEN(sizeof(timeval));
      std::memcpy(CMSG_DATA(c), &*in.stamp, sizeof(timeval));
      used += CMSG_SPACE(sizeof(timeval));
    }
    if (in.ovfl) {
      auto* c = reinterpret_cast<cmsghdr*>(base + used);
      c->cmsg_level = SOL_SOCKET;
      c->cmsg_type = SO_RXQ_OVFL;
      c->cmsg_len = CMSG_LEN(sizeof(std::uint32_t));
      std::memcpy(CMSG_DATA(c), &*in.ovfl, sizeof(std::uint32_t));
      used += CMSG_SPACE(sizeof(std::uint32_t));
    }
    EXPECT_LE(used, msg->msg_controllen);
    msg->msg_controllen = used;
    return static_cast<ssize_t>(in.bytes.size());
  }
  int close(int fd) noexcept override {
    EXPECT_EQ(fd, 7);
    closed = true;
    return 0;
  }
  std::int64_t clock_ns(clockid_t clock) noexcept override {
    return clock == CLOCK_REALTIME ? real_now_ns : mono_now_ns;
  }

  [[nodiscard]] const Option* find(int level, int name) const {
    for (const auto& o : options)
      if (o.level == level && o.name == name) return &o;
    return nullptr;
  }
};

template <typename T>
std::vector<std::uint8_t> bytes_of(const T& v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  return {p, p + sizeof v};
}

Incoming classic(std::uint32_t can_id, std::initializer_list<std::uint8_t> data,
                 std::optional<timeval> stamp = std::nullopt,
                 std::optional<std::uint32_t> ovfl = std::nullopt) {
  can_frame k{};
  k.can_id = can_id;
  k.len = static_cast<__u8>(data.size());
  std::copy(data.begin(), data.end(), k.data);
  return {bytes_of(k), stamp, ovfl, 0};
}

TEST(SocketCan, OpensANonBlockingRawSocketWithTimestampsOverflowAndErrorFrames) {
  ScriptedSysCalls sys;
  SocketCanConfig c;
  c.interface = "can0";
  {
    SocketCanTransport t(c, sys);
    EXPECT_EQ(sys.bound.can_family, AF_CAN);
    EXPECT_EQ(sys.bound.can_ifindex, 3);
    ASSERT_NE(sys.find(SOL_SOCKET, SO_TIMESTAMP), nullptr);
    ASSERT_NE(sys.find(SOL_SOCKET, SO_RXQ_OVFL), nullptr);
    const Option* err = sys.find(SOL_CAN_RAW, CAN_RAW_ERR_FILTER);
    ASSERT_NE(err, nullptr);
    can_err_mask_t mask = 0;
    std::memcpy(&mask, err->value.data(), sizeof mask);
    for (const can_err_mask_t bit :
         {CAN_ERR_BUSOFF, CAN_ERR_CRTL, CAN_ERR_RESTARTED, CAN_ERR_TX_TIMEOUT})
      EXPECT_NE(mask & bit, 0U) << "error class " << bit << " must be reported";
    EXPECT_EQ(mask & CAN_ERR_BUSERROR, 0U) << "bus errors flood; they stay off";
    EXPECT_EQ(sys.find(SOL_CAN_RAW, CAN_RAW_FD_FRAMES), nullptr) << "FD is opt-in";
    EXPECT_FALSE(t.fd_capable());
    EXPECT_EQ(t.name(), "can0");
  }
  EXPECT_TRUE(sys.closed);
}

TEST(SocketCan, FdIsEnabledOnRequest) {
  ScriptedSysCalls sys;
  SocketCanConfig c;
  c.fd = true;
  SocketCanTransport t(c, sys);
  EXPECT_NE(sys.find(SOL_CAN_RAW, CAN_RAW_FD_FRAMES), nullptr);
  EXPECT_TRUE(t.fd_capable());
}

TEST(SocketCan, OpenErrorsSayWhatFailedAndClose) {
  ScriptedSysCalls no_can;
  no_can.socket_errno = EAFNOSUPPORT;
  try {
    SocketCanTransport t({}, no_can);
    FAIL();
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("can0"), std::string::npos) << m;
    EXPECT_NE(m.find("can_raw"), std::string::npos) << "says what to load: " << m;
  }
  ScriptedSysCalls no_iface;
  SocketCanConfig c;
  c.interface = "can9";
  try {
    SocketCanTransport t(c, no_iface);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("can9: if_nametoindex failed"), std::string::npos)
        << e.what();
  }
  EXPECT_TRUE(no_iface.closed) << "a failed open closes its socket";
  ScriptedSysCalls bad_option;
  bad_option.failing_option = SO_RXQ_OVFL;
  EXPECT_THROW(SocketCanTransport({}, bad_option), std::runtime_error);
  EXPECT_TRUE(bad_option.closed);
  c.interface = "a-name-longer-than-15";
  ScriptedSysCalls any;
  EXPECT_THROW(SocketCanTransport(c, any), std::runtime_error);
}

TEST(SocketCan, RealKernelWithoutCanSupportFailsWithAHint) {
  // The one test on the real system calls: where the kernel has no AF_CAN (the build
  // machines) the message must tell what to do; where it has CAN, can0 may not exist.
  try {
    SocketCanTransport t({});
    GTEST_SKIP() << "this machine has a can0";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("SocketCAN can0"), std::string::npos) << m;
    if (m.find("socket(PF_CAN") != std::string::npos) {
      EXPECT_NE(m.find("load the can and can_raw modules"), std::string::npos) << m;
    }
  }
}

TEST(SocketCan, FiltersBecomeKernelFiltersMatchingFormatAndRtr) {
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  const CanFilter filters[] = {{5, 0x7F, false}, {0x1ABCDEF, 0x1FFFFFFF, true}};
  t.set_filters(filters);
  const Option* o = sys.find(SOL_CAN_RAW, CAN_RAW_FILTER);
  ASSERT_NE(o, nullptr);
  ASSERT_EQ(o->value.size(), 2 * sizeof(can_filter));
  can_filter k[2];
  std::memcpy(k, o->value.data(), sizeof k);
  EXPECT_EQ(k[0].can_id, 5U);
  EXPECT_EQ(k[0].can_mask, 0x7FU | CAN_EFF_FLAG | CAN_RTR_FLAG);
  EXPECT_EQ(k[1].can_id, 0x1ABCDEFU | CAN_EFF_FLAG);
  EXPECT_EQ(k[1].can_mask, 0x1FFFFFFFU | CAN_EFF_FLAG | CAN_RTR_FLAG);
  sys.options.clear();
  t.set_filters({});
  o = sys.find(SOL_CAN_RAW, CAN_RAW_FILTER);
  ASSERT_NE(o, nullptr);
  ASSERT_EQ(o->value.size(), sizeof(can_filter)) << "empty means all: one pass-all filter";
  std::memcpy(k, o->value.data(), sizeof(can_filter));
  EXPECT_EQ(k[0].can_mask, 0U);
}

TEST(SocketCan, FramesConvertBothWays) {
  CanFrame ext;
  ext.flags = kExtended | kRtr;
  ext.id = 0x1ABCDEF;
  ext.len = 4;
  can_frame k{};
  to_linux(ext, k);
  EXPECT_EQ(k.can_id, 0x1ABCDEFU | CAN_EFF_FLAG | CAN_RTR_FLAG);
  EXPECT_EQ(k.len, 4);
  EXPECT_EQ(from_linux(k), ext);

  CanFrame dlc = standard_frame(0x123, {1, 2, 3, 4, 5, 6, 7, 8});
  dlc.len8_dlc = 15;
  to_linux(dlc, k);
  EXPECT_EQ(k.len8_dlc, 15);
  EXPECT_EQ(from_linux(k), dlc);

  CanFrame fd;
  fd.flags = kFd | kBrs;
  fd.id = 0x42;
  fd.len = 48;
  fd.data[47] = 0x99;
  canfd_frame kf{};
  to_linux(fd, kf);
  EXPECT_EQ(kf.flags & CANFD_BRS, CANFD_BRS);
  EXPECT_EQ(kf.len, 48);
  EXPECT_EQ(kf.data[47], 0x99);
  EXPECT_EQ(from_linux(kf), fd);

  can_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  err.len = 8;
  const CanFrame e = from_linux(err);
  EXPECT_TRUE(e.error());
  EXPECT_TRUE(decode_error_frame(e).bus_off);
}

TEST(SocketCan, ReceiveConvertsTheWallClockStampToMonotonic) {
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  // The frame arrived 300 µs before "now" on the wall clock.
  const std::int64_t stamp_ns = sys.real_now_ns - 300'000;
  timeval tv{stamp_ns / rt::kNsPerS, (stamp_ns % rt::kNsPerS) / rt::kNsPerUs};
  sys.incoming.push_back(classic(0x181, {0x37, 0x02}, tv));
  TimedFrame f;
  ASSERT_TRUE(t.receive(f));
  EXPECT_EQ(f.frame, standard_frame(0x181, {0x37, 0x02}));
  EXPECT_EQ(f.t_ns, sys.mono_now_ns - 300'000);
  EXPECT_FALSE(t.receive(f)) << "EAGAIN: nothing more, no blocking";
  EXPECT_EQ(t.counters().rx_frames, 1U);
  EXPECT_EQ(realtime_to_monotonic_ns(1'000, 5'000, 2'000), -2'000);
}

TEST(SocketCan, OverflowCounterBecomesDroppedFramesIncludingWrap) {
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  sys.incoming.push_back(classic(0x1, {}, std::nullopt, 3));
  sys.incoming.push_back(classic(0x1, {}, std::nullopt, 3));
  sys.incoming.push_back(classic(0x1, {}, std::nullopt, 10));
  TimedFrame f;
  while (t.receive(f)) {
  }
  EXPECT_EQ(t.counters().rx_dropped, 10U);
  ScriptedSysCalls wrap;
  SocketCanTransport w({}, wrap);
  wrap.incoming.push_back(classic(0x1, {}, std::nullopt, 0xFFFF'FFFEU));
  wrap.incoming.push_back(classic(0x1, {}, std::nullopt, 1U));
  while (w.receive(f)) {
  }
  EXPECT_EQ(w.counters().rx_dropped, 0xFFFF'FFFEULL + 3ULL) << "the kernel counter wraps at 2^32";
}

TEST(SocketCan, ErrorFdAndOddReadsAreSortedOut) {
  ScriptedSysCalls sys;
  SocketCanConfig c;
  c.fd = true;
  SocketCanTransport t(c, sys);
  can_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
  err.len = 8;
  err.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  sys.incoming.push_back({bytes_of(err), std::nullopt, std::nullopt, 0});
  canfd_frame fd{};
  fd.can_id = 0x123;
  fd.len = 12;
  fd.flags = CANFD_BRS | CANFD_FDF;
  sys.incoming.push_back({bytes_of(fd), std::nullopt, std::nullopt, 0});
  sys.incoming.push_back({std::vector<std::uint8_t>(5, 0), std::nullopt, std::nullopt, 0});
  sys.incoming.push_back(classic(0x7, {1}));
  TimedFrame f;
  ASSERT_TRUE(t.receive(f));
  EXPECT_TRUE(decode_error_frame(f.frame).tx_passive);
  ASSERT_TRUE(t.receive(f));
  EXPECT_TRUE(f.frame.fd());
  EXPECT_EQ(f.frame.len, 12);
  ASSERT_TRUE(t.receive(f)) << "a 5-byte read is skipped, not returned";
  EXPECT_EQ(f.frame.id, 0x7U);
  EXPECT_EQ(t.counters().rx_error_frames, 1U);
  EXPECT_EQ(t.counters().rx_frames, 2U);
  EXPECT_EQ(t.counters().rx_malformed, 1U);
  EXPECT_EQ(f.t_ns, sys.mono_now_ns) << "no stamp: now";
}

TEST(SocketCan, EndlessOddReadsDoNotHoldReceive) {
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  for (int i = 0; i < 100; ++i)
    sys.incoming.push_back({std::vector<std::uint8_t>(3, 0), std::nullopt, std::nullopt, 0});
  TimedFrame f;
  EXPECT_FALSE(t.receive(f));
  EXPECT_LT(t.counters().rx_malformed, 100U) << "one receive() gives up after a few reads";
  EXPECT_GT(t.counters().rx_malformed, 0U);
}

TEST(SocketCan, ReceiveErrorsNeverBlockAndMarkTheInterfaceDown) {
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  sys.incoming.push_back({{}, std::nullopt, std::nullopt, ENETDOWN});
  TimedFrame f;
  EXPECT_FALSE(t.receive(f));
  EXPECT_TRUE(t.down());
  sys.incoming.push_back({{}, std::nullopt, std::nullopt, EINTR});
  sys.incoming.push_back(classic(0x2, {}));
  EXPECT_TRUE(t.receive(f)) << "EINTR is retried";
  EXPECT_FALSE(t.down());
}

TEST(SocketCan, SendMapsErrnoAndCountsWithoutRetrying) {
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  const CanFrame f = standard_frame(0x205, {0x0F, 0x00, 0x10, 0x00});
  sys.write_errors = {0, EAGAIN, ENOBUFS, ENETDOWN, 0};
  EXPECT_EQ(t.send(f), SendResult::kOk);
  EXPECT_EQ(t.send(f), SendResult::kWouldBlock);
  EXPECT_EQ(t.send(f), SendResult::kNoBuffers);
  EXPECT_EQ(t.send(f), SendResult::kDown);
  EXPECT_TRUE(t.down());
  EXPECT_EQ(t.send(f), SendResult::kOk);
  EXPECT_FALSE(t.down());
  ASSERT_EQ(sys.written.size(), 2U) << "one write per send: no retry loop";
  ASSERT_EQ(sys.written[0].size(), CAN_MTU);
  can_frame k;
  std::memcpy(&k, sys.written[0].data(), sizeof k);
  EXPECT_EQ(from_linux(k), f);
  const TransportCounters n = t.counters();
  EXPECT_EQ(n.tx_frames, 2U);
  EXPECT_EQ(n.tx_would_block, 1U);
  EXPECT_EQ(n.tx_no_buffers, 1U);
  EXPECT_EQ(n.tx_down, 1U);
}

// Node guarding's request (canopen.hpp) is a remote frame: it goes out with
// CAN_RTR_FLAG and the length it asks for, no data.
TEST(SocketCan, ARemoteFrameGoesOutWithTheRtrFlagAndItsLength) {
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  const CanFrame request = canopen::guarding_request(11);
  EXPECT_EQ(t.send(request), SendResult::kOk);
  ASSERT_EQ(sys.written.size(), 1U);
  ASSERT_EQ(sys.written[0].size(), CAN_MTU);
  can_frame k;
  std::memcpy(&k, sys.written[0].data(), sizeof k);
  EXPECT_EQ(k.can_id, 0x70BU | CAN_RTR_FLAG);
  EXPECT_EQ(k.len, 1);
  EXPECT_EQ(from_linux(k), request);
}

TEST(SocketCan, SendRefusesWhatTheSocketCannotCarry) {
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  CanFrame fd;
  fd.flags = kFd;
  fd.id = 1;
  EXPECT_EQ(t.send(fd), SendResult::kDown) << "FD on a classic socket";
  EXPECT_EQ(t.send(make_error_frame({})), SendResult::kDown) << "error frames are not sent";
  EXPECT_TRUE(sys.written.empty());
  ScriptedSysCalls fd_sys;
  SocketCanConfig c;
  c.fd = true;
  SocketCanTransport fdt(c, fd_sys);
  fd.len = 64;
  EXPECT_EQ(fdt.send(fd), SendResult::kOk);
  ASSERT_EQ(fd_sys.written.size(), 1U);
  EXPECT_EQ(fd_sys.written[0].size(), CANFD_MTU);
}

TEST(SocketCan, CycleCallsAllocateNothing) {
  // The scripted layer stores what is written (that allocates), so the sends here are
  // refused by the "kernel": the transport's own work is what is counted.
  ScriptedSysCalls sys;
  SocketCanTransport t({}, sys);
  for (int i = 0; i < 64; ++i) sys.incoming.push_back(classic(0x181, {1, 2}, timeval{1, 2}, 0));
  sys.write_errors.assign(1000, ENOBUFS);
  rt::AllocGuard guard;
  TimedFrame f;
  int received = 0;
  guard.arm();
  while (t.receive(f)) ++received;
  for (int i = 0; i < 1000; ++i) t.send(f.frame);
  guard.disarm();
  EXPECT_EQ(received, 64);
  EXPECT_EQ(t.counters().tx_no_buffers, 1000U);
  EXPECT_EQ(guard.counts().allocations(), 0U);
}

}  // namespace
}  // namespace rtms::drivers::can
