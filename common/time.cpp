#include "common/time.h"

#include <ctime>

#include <fmt/format.h>

namespace swimcap {

namespace {
std::int64_t ReadClock(clockid_t id) {
  timespec ts{};
  ::clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}
}  // namespace

const char* ClockName(Clock clock) {
  switch (clock) {
    case Clock::kMonotonic: return "monotonic";
    case Clock::kRealtime: return "realtime";
    case Clock::kSession: return "session";
    case Clock::kDevice: return "device";
  }
  return "unknown";
}

MonotonicTime NowMonotonic() { return MonotonicTime::FromNs(ReadClock(CLOCK_MONOTONIC)); }
RealtimeTime NowRealtime() { return RealtimeTime::FromNs(ReadClock(CLOCK_REALTIME)); }

std::string FormatDuration(Duration d) {
  const std::int64_t ns = d.count();
  const std::int64_t mag = ns < 0 ? -ns : ns;
  if (mag < 1000) return fmt::format("{} ns", ns);
  if (mag < 1000000) return fmt::format("{:.3f} us", static_cast<double>(ns) * 1e-3);
  if (mag < 1000000000) return fmt::format("{:.3f} ms", static_cast<double>(ns) * 1e-6);
  return fmt::format("{:.3f} s", static_cast<double>(ns) * 1e-9);
}

std::string FormatIso8601(RealtimeTime t) {
  if (!t.valid()) return "invalid";
  std::int64_t ns = t.ns();
  std::int64_t secs = ns / 1000000000;
  std::int64_t rem = ns % 1000000000;
  if (rem < 0) {
    rem += 1000000000;
    --secs;
  }
  const std::time_t tt = static_cast<std::time_t>(secs);
  std::tm tm{};
  ::gmtime_r(&tt, &tm);
  return fmt::format("{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:03}Z", tm.tm_year + 1900, tm.tm_mon + 1,
                     tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, rem / 1000000);
}

}  // namespace swimcap
