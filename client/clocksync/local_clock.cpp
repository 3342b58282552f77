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

Status LocalClock::Step(Duration delta) {
  const std::int64_t total = stepped_ns_.load() + delta.count();
  if (delta > Seconds(86400) || delta < -Seconds(86400) || total > Seconds(86400).count() ||
      total < -Seconds(86400).count()) {
    return MakeError(ErrorCode::kInvalidArgument, "clock step {} would leave the clock stepped by more than 1 day",
                     FormatDuration(delta));
  }
  stepped_ns_.fetch_add(delta.count());
  return OkStatus();
}

MonotonicTime LocalClock::FromMonotonic(MonotonicTime monotonic) const {
  const Duration offset = options_.offset + Nanoseconds(stepped_ns_.load());
  if (options_.drift_ppm == 0) return monotonic + offset;
  const double since = static_cast<double>((monotonic - options_.reference).count());
  const auto drift = static_cast<std::int64_t>(std::llround(since * options_.drift_ppm * 1e-6));
  return monotonic + offset + Nanoseconds(drift);
}

MonotonicTime LocalClock::ToMonotonic(MonotonicTime local_reading) const {
  // The steps are not part of the drift term: take them off first.
  const MonotonicTime local = local_reading - Nanoseconds(stepped_ns_.load());
  // local - reference_local = (mono - reference) * (1 + d)
  const MonotonicTime reference_local = options_.reference + options_.offset;
  if (options_.drift_ppm == 0) return local - options_.offset;
  const double since = static_cast<double>((local - reference_local).count());
  const auto mono_since = static_cast<std::int64_t>(std::llround(since / (1.0 + options_.drift_ppm * 1e-6)));
  return options_.reference + Nanoseconds(mono_since);
}

}  // namespace swimcap::clocksync
