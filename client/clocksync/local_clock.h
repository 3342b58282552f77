// A node's local clock: CLOCK_MONOTONIC, optionally transformed by an injected offset and
// drift so tests and benchmarks know the ground truth (TESTING.md "Ground truth": all
// network namespaces share one physical clock, so the true offset between them is zero
// unless we inject one).
//
//   local = monotonic + offset + drift_ppm * 1e-6 * (monotonic - reference)
//
// With no injection it is the identity, which is what production nodes use. Everything a
// node stamps (clock-sync t1/t4, sim frame host times, trigger cut decisions) goes through
// the same LocalClock, exactly as a real laptop's crystal would affect all of them.
//
// Test hook: Step() jumps the clock at run time (readings taken after it are off by the
// step, as a clock set by hand would be), for the fault matrix's clock step inside a running
// node (`[session] clock_step_file`, client/session/node_session.h). The node's clock sync
// must notice it (ClockSyncClient::steps()).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::clocksync {

struct LocalClockOptions {
  /// Added to CLOCK_MONOTONIC (at `reference`). Tests use e.g. -37 ms, +12 ms, +250 ms.
  Duration offset{0};
  /// Rate error of the local clock in parts per million (+80 = runs 80 us/s fast).
  double drift_ppm = 0;
  /// CLOCK_MONOTONIC instant where the drift term is zero; invalid = when constructed.
  MonotonicTime reference;

  /// |drift| <= 1000 ppm, |offset| <= 1 day.
  Status Check() const;
};

class LocalClock {
 public:
  LocalClock() : LocalClock(LocalClockOptions{}) {}
  explicit LocalClock(LocalClockOptions options);

  /// The local reading at the true CLOCK_MONOTONIC instant `monotonic`.
  MonotonicTime FromMonotonic(MonotonicTime monotonic) const;
  /// The true CLOCK_MONOTONIC instant of a local reading (inverse of FromMonotonic).
  MonotonicTime ToMonotonic(MonotonicTime local) const;
  MonotonicTime Now() const { return FromMonotonic(NowMonotonic()); }
  /// local - monotonic at the true instant `monotonic` (the injected error).
  Duration InjectedOffsetAt(MonotonicTime monotonic) const {
    return FromMonotonic(monotonic) - monotonic;
  }

  bool is_identity() const {
    return options_.offset.count() == 0 && options_.drift_ppm == 0 && stepped_ns_.load() == 0;
  }
  const LocalClockOptions& options() const { return options_; }

  /// Test hook: every reading from now on is `delta` later (negative: earlier) than before.
  /// Thread-safe against concurrent readers. Steps add up; |total| <= 1 day.
  Status Step(Duration delta);
  /// The sum of all Step()s so far.
  Duration stepped() const { return Nanoseconds(stepped_ns_.load()); }

 private:
  LocalClockOptions options_;
  std::atomic<std::int64_t> stepped_ns_{0};
};

}  // namespace swimcap::clocksync
