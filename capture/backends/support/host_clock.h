// Host-clock helpers shared by the backends: every frame's host_time is CLOCK_MONOTONIC
// (DESIGN.md "Time"), but libraries hand us other clocks (Aravis stamps buffers with
// g_get_real_time(), i.e. CLOCK_REALTIME in microseconds; old V4L2 drivers use
// gettimeofday()). Convert with an offset sampled close to the conversion, so a wall-clock
// step (NTP, operator) moves at most the frames stamped across it.
#pragma once

#include <cstdint>

#include "common/time.h"

namespace swimcap::capture::backends {

/// CLOCK_MONOTONIC and CLOCK_REALTIME read at (nearly) the same instant.
struct ClockPair {
  std::int64_t monotonic_ns = 0;
  std::int64_t realtime_ns = 0;
  /// Width of the monotonic bracket around the realtime read: the pair's uncertainty.
  std::int64_t bracket_ns = 0;
};

/// Reads monotonic, realtime, monotonic a few times and keeps the tightest bracket.
ClockPair SampleClockPair();

/// A CLOCK_REALTIME instant expressed on CLOCK_MONOTONIC using the pair's offset.
MonotonicTime RealtimeToMonotonic(std::int64_t realtime_ns, const ClockPair& pair);

/// struct timeval / timespec parts to nanoseconds (no overflow for any real clock).
constexpr std::int64_t TimevalToNs(std::int64_t seconds, std::int64_t microseconds) {
  return seconds * 1000000000 + microseconds * 1000;
}

}  // namespace swimcap::capture::backends
