#include "client/clocksync/local_clock.h"

#include <cmath>

namespace swimcap::clocksync {

Status LocalClockOptions::Check() const {
  if (!std::isfinite(drift_ppm) || std::abs(drift_ppm) > 1000) {
    return MakeError(ErrorCode::kInvalidArgument, "clock drift_ppm {} must be within +-1000",
                     drift_ppm);
  }
  if (offset > Seconds(86400) || offset < -Seconds(86400)) {
    return MakeError(ErrorCode::kInvalidArgument, "clock offset {} must be within +-1 day",
                     FormatDuration(offset));
  }
  return OkStatus();
}

LocalClock::LocalClock(LocalClockOptions options) : options_(options) {
  if (!options_.reference.valid()) options_.reference = NowMonotonic();
}

MonotonicTime LocalClock::FromMonotonic(MonotonicTime monotonic) const {
  if (options_.drift_ppm == 0) return monotonic + options_.offset;
  const double since = static_cast<double>((monotonic - options_.reference).count());
  const auto drift = static_cast<std::int64_t>(std::llround(since * options_.drift_ppm * 1e-6));
  return monotonic + options_.offset + Nanoseconds(drift);
}

MonotonicTime LocalClock::ToMonotonic(MonotonicTime local) const {
  // local - reference_local = (mono - reference) * (1 + d)
  const MonotonicTime reference_local = options_.reference + options_.offset;
  if (options_.drift_ppm == 0) return local - options_.offset;
  const double since = static_cast<double>((local - reference_local).count());
  const auto mono_since = static_cast<std::int64_t>(std::llround(since / (1.0 + options_.drift_ppm * 1e-6)));
  return options_.reference + Nanoseconds(mono_since);
}

}  // namespace swimcap::clocksync
