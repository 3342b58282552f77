#include "capture/backends/support/host_clock.h"

#include <time.h>

#include <limits>

namespace swimcap::capture::backends {

namespace {
std::int64_t Read(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}
}  // namespace

ClockPair SampleClockPair() {
  ClockPair best;
  best.bracket_ns = std::numeric_limits<std::int64_t>::max();
  for (int i = 0; i < 3; ++i) {
    const std::int64_t before = Read(CLOCK_MONOTONIC);
    const std::int64_t real = Read(CLOCK_REALTIME);
    const std::int64_t after = Read(CLOCK_MONOTONIC);
    if (after - before < best.bracket_ns) {
      best.monotonic_ns = before + (after - before) / 2;
      best.realtime_ns = real;
      best.bracket_ns = after - before;
    }
  }
  return best;
}

MonotonicTime RealtimeToMonotonic(std::int64_t realtime_ns, const ClockPair& pair) {
  // Subtract first (STYLE.md habit 4): both differences are small and exact in int64.
  return MonotonicTime::FromNs(pair.monotonic_ns + (realtime_ns - pair.realtime_ns));
}

}  // namespace swimcap::capture::backends
