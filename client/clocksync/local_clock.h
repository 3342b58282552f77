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
#pragma once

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

  bool is_identity() const { return options_.offset.count() == 0 && options_.drift_ppm == 0; }
  const LocalClockOptions& options() const { return options_; }

 private:
  LocalClockOptions options_;
};

}  // namespace swimcap::clocksync
