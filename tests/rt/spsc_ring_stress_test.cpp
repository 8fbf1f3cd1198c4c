// Two threads through the ring and the mailbox: order and content of every item, run
// under TSan in CI (label "threaded").

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>

#include "rtms/rt/mailbox.hpp"
#include "rtms/rt/spsc_ring.hpp"

namespace rtms::rt {
namespace {

// Fields derived from the sequence number, so a torn or stale copy is detected.
struct Message {
  std::uint64_t seq;
  std::uint64_t scrambled;
  std::uint32_t low;
  std::uint32_t check;
  double value;
};

Message make(std::uint64_t seq) {
  const std::uint64_t s = seq * 0x9E3779B97F4A7C15ull;
  return {seq, s, static_cast<std::uint32_t>(seq),
          static_cast<std::uint32_t>(s >> 32) ^ 0xA5A5A5A5u, static_cast<double>(seq) * 0.5};
}

bool intact(const Message& m) {
  const Message want = make(m.seq);
  return m.scrambled == want.scrambled && m.low == want.low && m.check == want.check &&
         m.value == want.value;
}

TEST(SpscRingStress, TenMillionItemsArriveInOrderAndIntact) {
  constexpr std::uint64_t kItems = 10'000'000;
  auto ring = std::make_unique<SpscRing<Message, 1024>>();
  std::uint64_t full_spins = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems; ++i) {
      const Message m = make(i);
      // The stress wants every item through; yielding keeps a shared core moving.
      while (!ring->try_push(m)) {
        ++full_spins;
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t expected = 0;
  std::uint64_t bad = 0;
  Message m{};
  while (expected < kItems) {
    if (!ring->try_pop(m)) {
      std::this_thread::yield();
      continue;
    }
    if (m.seq != expected || !intact(m)) ++bad;
    expected = m.seq + 1;
  }
  producer.join();
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(expected, kItems);
  EXPECT_FALSE(ring->try_pop(m));
  // Every refused push is a counted drop (the producer retried them).
  EXPECT_EQ(ring->drops(), full_spins);
  EXPECT_EQ(ring->pushed(), kItems);
}

TEST(MailboxStress, ReaderNeverSeesATornOrOlderValue) {
  constexpr std::uint64_t kPublishes = 2'000'000;
  Mailbox<Message> box;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t i = 1; i <= kPublishes; ++i) box.publish(make(i));
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0;
  std::uint64_t fetched = 0;
  std::uint64_t bad = 0;
  Message m{};
  for (;;) {
    // Read the flag first: once it is set, a fetch that finds nothing new means the
    // last value has been taken.
    const bool finished = done.load(std::memory_order_acquire);
    if (box.fetch(m)) {
      ++fetched;
      if (!intact(m) || m.seq <= last) ++bad;
      last = m.seq;
    } else if (finished) {
      break;
    } else {
      std::this_thread::yield();
    }
  }
  writer.join();
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(last, kPublishes);  // the newest value is always delivered in the end
  EXPECT_EQ(fetched + box.overwritten(), kPublishes);
}

}  // namespace
}  // namespace rtms::rt
