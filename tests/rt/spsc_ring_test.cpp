// Single-threaded semantics of the SPSC ring and the latest-value mailbox.

#include "rtms/rt/spsc_ring.hpp"

#include <gtest/gtest.h>

#include <cstdint>

#include "rtms/rt/mailbox.hpp"

namespace rtms::rt {
namespace {

struct Item {
  std::uint64_t seq;
  double value;
};

TEST(SpscRing, EmptyRingPopsNothing) {
  SpscRing<Item, 8> ring;
  Item out{99, 9.0};
  EXPECT_FALSE(ring.try_pop(out));
  EXPECT_EQ(out.seq, 99u);  // untouched
  EXPECT_EQ(ring.size_approx(), 0u);
  EXPECT_TRUE(ring.empty_approx());
}

TEST(SpscRing, HoldsExactlyCapacityThenDropsAndCounts) {
  SpscRing<Item, 8> ring;
  for (std::uint64_t i = 0; i < 8; ++i)
    EXPECT_TRUE(ring.try_push({i, 0.5 * static_cast<double>(i)}));
  EXPECT_EQ(ring.size_approx(), 8u);
  EXPECT_FALSE(ring.try_push({100, 0.0}));
  EXPECT_FALSE(ring.try_push({101, 0.0}));
  EXPECT_EQ(ring.drops(), 2u);
  EXPECT_EQ(ring.pushed(), 8u);
  Item out{};
  for (std::uint64_t i = 0; i < 8; ++i) {
    ASSERT_TRUE(ring.try_pop(out));
    EXPECT_EQ(out.seq, i);  // FIFO; the dropped items never appear
    EXPECT_EQ(out.value, 0.5 * static_cast<double>(i));
  }
  EXPECT_FALSE(ring.try_pop(out));
  // Room again after popping.
  EXPECT_TRUE(ring.try_push({7, 0.0}));
}

TEST(SpscRing, WrapsAroundManyTimesInOrder) {
  SpscRing<Item, 4> ring;
  std::uint64_t next_in = 0;
  std::uint64_t next_out = 0;
  Item out{};
  // Uneven batches so the indices cross the slot boundary at every phase.
  for (int round = 0; round < 1000; ++round) {
    const int batch = 1 + round % 4;
    for (int k = 0; k < batch; ++k) {
      // A push succeeds exactly when there is room.
      const bool room = ring.size_approx() < 4;
      ASSERT_EQ(ring.try_push({next_in, static_cast<double>(next_in)}), room);
      if (room) ++next_in;
    }
    const int take = 1 + (round * 7) % 4;
    for (int k = 0; k < take && ring.try_pop(out); ++k) {
      EXPECT_EQ(out.seq, next_out);
      EXPECT_EQ(out.value, static_cast<double>(next_out));
      ++next_out;
    }
    ASSERT_EQ(ring.size_approx(), next_in - next_out);
  }
  EXPECT_GT(next_out, 1000u);
}

TEST(SpscRing, EachSideAndEachSlotOwnsItsCacheLines) {
  SpscRing<Item, 8> ring;
  const auto at_line_start = [](const void* p) {
    return reinterpret_cast<std::uintptr_t>(p) % kCacheLineBytes == 0;
  };
  const auto line = [](const void* p) {
    return reinterpret_cast<std::uintptr_t>(p) / kCacheLineBytes;
  };
  EXPECT_TRUE(at_line_start(ring.head_address()));
  EXPECT_TRUE(at_line_start(ring.tail_address()));
  EXPECT_NE(line(ring.head_address()), line(ring.tail_address()));
  EXPECT_EQ((SpscRing<Item, 8>::kSlotBytes % kCacheLineBytes), 0u);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_TRUE(at_line_start(ring.slot_address(i))) << i;
    EXPECT_NE(line(ring.slot_address(i)), line(ring.head_address())) << i;
    EXPECT_NE(line(ring.slot_address(i)), line(ring.tail_address())) << i;
  }
  // An item bigger than a line takes whole lines.
  struct Big {
    double v[10];
  };
  EXPECT_EQ((SpscRing<Big, 4>::kSlotBytes), 2 * kCacheLineBytes);
}

TEST(SpscRing, AStaleStampFromAnEarlierLapIsNotAnItem) {
  // Capacity 2: after each lap every slot still holds the previous lap's stamp. A pop
  // on the empty ring must not take that for a new item.
  SpscRing<Item, 2> ring;
  Item out{};
  for (std::uint64_t lap = 0; lap < 100; ++lap) {
    ASSERT_TRUE(ring.try_push({2 * lap, 0.0}));
    ASSERT_TRUE(ring.try_push({2 * lap + 1, 0.0}));
    ASSERT_FALSE(ring.try_push({999, 0.0}));
    ASSERT_TRUE(ring.try_pop(out));
    EXPECT_EQ(out.seq, 2 * lap);
    ASSERT_TRUE(ring.try_pop(out));
    EXPECT_EQ(out.seq, 2 * lap + 1);
    ASSERT_FALSE(ring.try_pop(out)) << "lap " << lap;
    EXPECT_EQ(ring.size_approx(), 0u);
  }
  EXPECT_EQ(ring.drops(), 100u);
}

TEST(Mailbox, EmptyUntilPublished) {
  Mailbox<Item> box;
  Item out{5, 5.0};
  EXPECT_FALSE(box.fetch(out));
  EXPECT_EQ(out.seq, 5u);
  box.publish({1, 1.5});
  ASSERT_TRUE(box.fetch(out));
  EXPECT_EQ(out.seq, 1u);
  EXPECT_EQ(out.value, 1.5);
  EXPECT_FALSE(box.fetch(out));  // nothing new
  EXPECT_EQ(out.seq, 1u);
}

TEST(Mailbox, ReaderGetsTheNewestAndOverwritesAreCounted) {
  Mailbox<Item> box;
  box.publish({1, 1.0});
  box.publish({2, 2.0});
  box.publish({3, 3.0});
  Item out{};
  ASSERT_TRUE(box.fetch(out));
  EXPECT_EQ(out.seq, 3u);
  EXPECT_EQ(box.overwritten(), 2u);
  EXPECT_EQ(box.published(), 3u);
  // Alternating publish/fetch for many rounds: every slot is reused, no value is stale.
  for (std::uint64_t i = 4; i < 100; ++i) {
    box.publish({i, static_cast<double>(i)});
    ASSERT_TRUE(box.fetch(out));
    EXPECT_EQ(out.seq, i);
  }
  EXPECT_EQ(box.overwritten(), 2u);
}

}  // namespace
}  // namespace rtms::rt
