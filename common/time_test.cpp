#include "common/time.h"

#include <gtest/gtest.h>

namespace swimcap {
namespace {

TEST(TimeTest, DefaultIsInvalid) {
  MonotonicTime t;
  EXPECT_FALSE(t.valid());
  EXPECT_EQ(t.ns(), kInvalidTimeNs);
  EXPECT_TRUE(MonotonicTime::FromNs(0).valid());
}

TEST(TimeTest, ArithmeticIsExactInNanoseconds) {
  const auto a = SessionTime::FromNs(1'700'000'000'123'456'789);
  const auto b = a + Microseconds(40'000) + Nanoseconds(1);
  EXPECT_EQ((b - a).count(), 40'000'001);
  EXPECT_EQ((b - Milliseconds(40)).ns(), a.ns() + 1);
  EXPECT_LT(a, b);
}

TEST(TimeTest, MonotonicAdvances) {
  const auto a = NowMonotonic();
  const auto b = NowMonotonic();
  EXPECT_TRUE(a.valid());
  EXPECT_GE((b - a).count(), 0);
}

TEST(TimeTest, FramePeriodOfCommonRates) {
  EXPECT_EQ(FramePeriod(25, 1), Milliseconds(40));
  EXPECT_EQ(FramePeriod(50, 1), Milliseconds(20));
  EXPECT_EQ(FramePeriod(30000, 1001).count(), 33'366'667);
}

TEST(TimeTest, FormatsDurationsWithUnits) {
  EXPECT_EQ(FormatDuration(Nanoseconds(850)), "850 ns");
  EXPECT_EQ(FormatDuration(Microseconds(12) + Nanoseconds(345)), "12.345 us");
  EXPECT_EQ(FormatDuration(Milliseconds(-3) - Microseconds(200)), "-3.200 ms");
  EXPECT_EQ(FormatDuration(Seconds(4)), "4.000 s");
}

TEST(TimeTest, FormatsIso8601) {
  EXPECT_EQ(FormatIso8601(RealtimeTime::FromNs(0)), "1970-01-01T00:00:00.000Z");
  EXPECT_EQ(FormatIso8601(RealtimeTime::FromNs(1'781'000'000'123'000'000)),
            "2026-06-09T10:13:20.123Z");
  EXPECT_EQ(FormatIso8601(RealtimeTime::Invalid()), "invalid");
}

}  // namespace
}  // namespace swimcap
