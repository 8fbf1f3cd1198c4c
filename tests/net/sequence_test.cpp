// The session and sequence rule: strictly newer within a session; duplicates, late and
// old datagrams refused; loss and reordering counted; restarts and retired sessions.

#include "rtms/net/sequence.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>
#include <vector>

namespace rtms::net {
namespace {

using V = SequenceVerdict;
constexpr std::uint64_t kS = 0xABCD;

TEST(Sequence, InOrderStreamIsAcceptedWithNoLoss) {
  SequenceTracker t;
  EXPECT_EQ(t.check(kS, 1), V::kNewSession);
  for (std::uint64_t s = 2; s <= 1000; ++s) ASSERT_EQ(t.check(kS, s), V::kAccept) << s;
  EXPECT_EQ(t.lost(), 0u);
  EXPECT_EQ(t.reordered(), 0u);
  EXPECT_EQ(t.session_changes(), 0u);
  EXPECT_EQ(t.newest_seq(), 1000u);
}

TEST(Sequence, GapsAreLostAndLateArrivalsAreReorderedNotLost) {
  SequenceTracker t;
  t.check(kS, 10);
  EXPECT_EQ(t.check(kS, 14), V::kAccept);  // 11, 12, 13 missing
  EXPECT_EQ(t.lost(), 3u);
  EXPECT_EQ(t.check(kS, 12), V::kOld);  // late: refused, but it was not lost
  EXPECT_EQ(t.lost(), 2u);
  EXPECT_EQ(t.reordered(), 1u);
  EXPECT_EQ(t.check(kS, 12), V::kDuplicate);  // the late one again
  EXPECT_EQ(t.check(kS, 14), V::kDuplicate);  // the newest again
  EXPECT_EQ(t.check(kS, 10), V::kDuplicate);  // an accepted one again
  EXPECT_EQ(t.lost(), 2u);
  EXPECT_EQ(t.reordered(), 1u);
}

TEST(Sequence, NumbersBeforeTheFirstSeenAreOldNotReordered) {
  SequenceTracker t;
  t.check(kS, 5000);  // joined a running stream
  EXPECT_EQ(t.check(kS, 4999), V::kOld);
  EXPECT_EQ(t.reordered(), 0u);
  EXPECT_EQ(t.lost(), 0u);
}

TEST(Sequence, BeyondTheWindowIsOldAndTheWindowForgetsWhatSlidOut) {
  SequenceTracker t;
  t.check(kS, 1);
  for (std::uint64_t s = 2; s <= 3000; ++s) t.check(kS, s);
  EXPECT_EQ(t.check(kS, 3000 - SequenceTracker::kWindow), V::kOld);
  EXPECT_EQ(t.check(kS, 3000 - SequenceTracker::kWindow + 1), V::kDuplicate);
  // A jump of more than the window: every slot is reused, none may read as seen.
  EXPECT_EQ(t.check(kS, 3000 + 5000), V::kAccept);
  EXPECT_EQ(t.lost(), 4999u);
  EXPECT_EQ(t.check(kS, 3000 + 5000 - 1), V::kOld);
  EXPECT_EQ(t.reordered(), 1u);
  EXPECT_EQ(t.lost(), 4998u);
  // A jump of exactly one window minus one keeps the slot of the old newest.
  SequenceTracker u;
  u.check(kS, 1);
  EXPECT_EQ(u.check(kS, SequenceTracker::kWindow), V::kAccept);
  EXPECT_EQ(u.check(kS, 1), V::kDuplicate);
  EXPECT_EQ(u.check(kS, 2), V::kOld);
  EXPECT_EQ(u.reordered(), 1u);
}

TEST(Sequence, ANewSessionRestartsAndTheOldOneIsRetired) {
  SequenceTracker t;
  t.check(kS, 1);
  t.check(kS, 500);
  EXPECT_EQ(t.check(kS + 1, 1), V::kNewSession);  // master restarted
  EXPECT_EQ(t.session_id(), kS + 1);
  EXPECT_EQ(t.session_changes(), 1u);
  EXPECT_EQ(t.check(kS + 1, 2), V::kAccept);
  // A late or replayed datagram of the old session cannot take the stream back.
  EXPECT_EQ(t.check(kS, 501), V::kOld);
  EXPECT_EQ(t.session_id(), kS + 1);
  EXPECT_EQ(t.check(kS + 1, 3), V::kAccept);
  EXPECT_EQ(t.lost(), 498u);  // the first session's gap stays counted
}

TEST(Sequence, OnlyTheLastRetiredSessionsAreRemembered) {
  SequenceTracker t;
  t.check(1000, 1);
  for (std::uint64_t s = 1; s <= SequenceTracker::kRetiredSessions; ++s) t.check(1000 + s, 1);
  // 1000 … 1000+7 are retired now (8 of them), 1008 is current.
  for (std::uint64_t s = 0; s < SequenceTracker::kRetiredSessions; ++s) {
    EXPECT_EQ(t.check(1000 + s, 99), V::kOld) << s;
  }
  t.check(2000, 1);  // retires 1008, pushing out 1000
  EXPECT_EQ(t.check(1000, 99), V::kNewSession);
}

// Property: over seeded random schedules of losses, duplicates and swaps, the counters
// equal what the schedule did, and exactly the first copy of each number is taken.
TEST(Sequence, CountersMatchSeededRandomSchedules) {
  std::mt19937_64 rng(11);
  for (int round = 0; round < 200; ++round) {
    std::vector<std::uint64_t> arrivals;
    std::uint64_t dropped = 0, dups = 0, swaps = 0;
    constexpr std::uint64_t kN = 2000;
    for (std::uint64_t s = 1; s <= kN; ++s) {
      const auto r = rng() % 100;
      if (s > 1 && s < kN && r < 5) {
        ++dropped;
      } else if (r < 8) {
        arrivals.push_back(s);
        arrivals.push_back(s);
        ++dups;
      } else if (s > 1 && s + 1 < kN && r < 11) {
        arrivals.push_back(s + 1);  // s arrives after its successor
        arrivals.push_back(s);
        ++swaps;
        ++s;
      } else {
        arrivals.push_back(s);
      }
    }
    SequenceTracker t;
    std::uint64_t accepted = 0, dup_verdicts = 0, old_verdicts = 0;
    for (std::uint64_t s : arrivals) {
      switch (t.check(kS, s)) {
        case V::kAccept:
        case V::kNewSession:
          ++accepted;
          break;
        case V::kDuplicate:
          ++dup_verdicts;
          break;
        case V::kOld:
          ++old_verdicts;
          break;
      }
    }
    ASSERT_EQ(accepted, kN - dropped - swaps) << round;
    ASSERT_EQ(dup_verdicts, dups) << round;
    ASSERT_EQ(old_verdicts, swaps) << round;
    ASSERT_EQ(t.reordered(), swaps) << round;
    ASSERT_EQ(t.lost(), dropped) << round;
  }
}

}  // namespace
}  // namespace rtms::net
