#include "capture/backends/support/sequence_tracker.h"

#include <gtest/gtest.h>

namespace swimcap::capture::backends {
namespace {

TEST(SequenceTracker, ConsecutiveFramesHaveNoDrops) {
  SequenceTracker t(std::uint64_t{1} << 32);
  for (std::uint64_t raw = 100; raw < 110; ++raw) {
    const auto s = t.Next(raw);
    EXPECT_EQ(s.sequence, raw - 100);
    EXPECT_EQ(s.dropped_before, 0u);
    EXPECT_FALSE(s.duplicate);
    EXPECT_FALSE(s.discontinuity);
  }
  EXPECT_EQ(t.total_dropped(), 0u);
}

TEST(SequenceTracker, GapIsCountedAsDrops) {
  SequenceTracker t(std::uint64_t{1} << 32);
  t.Next(7);
  const auto s = t.Next(11);
  EXPECT_EQ(s.sequence, 4u);
  EXPECT_EQ(s.dropped_before, 3u);
  EXPECT_EQ(t.total_dropped(), 3u);
}

TEST(SequenceTracker, V4l2SequenceWrapsAt32Bits) {
  SequenceTracker t(std::uint64_t{1} << 32);
  t.Next(0xFFFFFFFEu);
  auto s = t.Next(0xFFFFFFFFu);
  EXPECT_EQ(s.sequence, 1u);
  s = t.Next(1);  // 0 lost across the wrap
  EXPECT_EQ(s.sequence, 3u);
  EXPECT_EQ(s.dropped_before, 1u);
  EXPECT_FALSE(s.discontinuity);
}

TEST(SequenceTracker, GigeSixteenBitIdsSkipZero) {
  // GigE Vision 1.x: block ids 1..65535, 0 is never used, so 65535 -> 1 is consecutive.
  SequenceTracker t(65535, 1);
  t.Next(65534);
  auto s = t.Next(65535);
  EXPECT_EQ(s.dropped_before, 0u);
  s = t.Next(1);
  EXPECT_EQ(s.sequence, 2u);
  EXPECT_EQ(s.dropped_before, 0u);
  s = t.Next(3);
  EXPECT_EQ(s.dropped_before, 1u);
  // 0 is outside the range: a discontinuity, never a silent value.
  s = t.Next(0);
  EXPECT_TRUE(s.discontinuity);
  EXPECT_EQ(s.sequence, 4u);  // keeps the previous frame's sequence
  EXPECT_EQ(t.Next(4).sequence, 5u);
}

TEST(SequenceTracker, DuplicateAndBackwards) {
  SequenceTracker t(0);
  t.Next(1000);
  auto s = t.Next(1000);
  EXPECT_TRUE(s.duplicate);
  EXPECT_EQ(s.sequence, 0u);
  s = t.Next(1001);
  EXPECT_EQ(s.sequence, 1u);
  // A stale id from the past (seen with the fake camera under packet loss): flagged, given
  // the previous sequence, and the history is kept.
  s = t.Next(990);
  EXPECT_TRUE(s.discontinuity);
  EXPECT_EQ(s.sequence, 1u);
  s = t.Next(1003);
  EXPECT_FALSE(s.discontinuity);
  EXPECT_EQ(s.sequence, 3u);
  EXPECT_EQ(s.dropped_before, 1u);
  EXPECT_EQ(t.total_dropped(), 1u);
}

TEST(SequenceTracker, CounterRestartIsFollowedAfterThreeInARow) {
  SequenceTracker t(0);
  t.Next(1000);
  EXPECT_TRUE(t.Next(5).discontinuity);
  EXPECT_TRUE(t.Next(6).discontinuity);
  auto s = t.Next(7);  // third consecutive id on the new track: the camera restarted
  EXPECT_TRUE(s.discontinuity);
  EXPECT_EQ(s.sequence, 1u);
  s = t.Next(8);
  EXPECT_FALSE(s.discontinuity);
  EXPECT_EQ(s.sequence, 2u);
  EXPECT_EQ(s.dropped_before, 0u);
}

TEST(SequenceTracker, HugeGapIsClampedNotTruncated) {
  SequenceTracker t(0);
  t.Next(0);
  const auto s = t.Next(std::uint64_t{1} << 40);
  EXPECT_EQ(s.dropped_before, 0xFFFFFFFFu);
  EXPECT_EQ(t.total_dropped(), (std::uint64_t{1} << 40) - 1);
}

TEST(SequenceTracker, ForwardDistance) {
  EXPECT_EQ(SequenceTracker::ForwardDistance(10, 12, 16), 2u);
  EXPECT_EQ(SequenceTracker::ForwardDistance(15, 1, 16), 2u);
  EXPECT_EQ(SequenceTracker::ForwardDistance(~std::uint64_t{0}, 1, 0), 2u);
}

TEST(SequenceTracker, ResetStartsANewStream) {
  SequenceTracker t(0);
  t.Next(1);
  t.Next(5);
  t.Reset();
  EXPECT_FALSE(t.started());
  EXPECT_EQ(t.Next(77).sequence, 0u);
  EXPECT_EQ(t.total_dropped(), 0u);
}

}  // namespace
}  // namespace swimcap::capture::backends
