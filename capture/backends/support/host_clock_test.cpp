#include "capture/backends/support/host_clock.h"

#include <time.h>

#include <gtest/gtest.h>

namespace swimcap::capture::backends {
namespace {

std::int64_t Now(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

TEST(HostClock, PairIsTightAndConsistent) {
  const auto pair = SampleClockPair();
  EXPECT_GE(pair.bracket_ns, 0);
  EXPECT_LT(pair.bracket_ns, 50000000);  // a descheduled read, not a wrong clock
  EXPECT_NEAR(static_cast<double>(pair.monotonic_ns), static_cast<double>(Now(CLOCK_MONOTONIC)), 1e9);
  EXPECT_NEAR(static_cast<double>(pair.realtime_ns), static_cast<double>(Now(CLOCK_REALTIME)), 1e9);
}

TEST(HostClock, RealtimeInstantMapsToMonotonic) {
  // A realtime stamp taken "now" lands on monotonic "now" (within scheduling noise).
  const std::int64_t real = Now(CLOCK_REALTIME);
  const std::int64_t mono = Now(CLOCK_MONOTONIC);
  const auto pair = SampleClockPair();
  const auto mapped = RealtimeToMonotonic(real, pair);
  EXPECT_NEAR(static_cast<double>(mapped.ns()), static_cast<double>(mono), 5e6);
}

TEST(HostClock, OffsetArithmeticIsExact) {
  ClockPair pair{1000, 1700000000123456789, 10};
  EXPECT_EQ(RealtimeToMonotonic(1700000000123456789 - 400, pair).ns(), 600);
  EXPECT_EQ(RealtimeToMonotonic(1700000000123456789 + 5, pair).ns(), 1005);
  EXPECT_EQ(TimevalToNs(12, 345678), 12345678000);
}

}  // namespace
}  // namespace swimcap::capture::backends
