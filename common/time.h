// swimcap time: one type, int64 nanoseconds, with the clock named in the type.
//
// A Time<C> is a point on clock C; a Duration is a signed nanosecond count. Points on
// different clocks cannot be mixed by accident: mapping node-local monotonic time to the
// session timebase is an explicit step (client clock sync), never an implicit conversion.
// Subtract before converting: (a - b) stays exact in int64 where doubles would round.
//
// Clocks:
//   kMonotonic  CLOCK_MONOTONIC of this host (frame host timestamps, queues, timeouts).
//   kRealtime   CLOCK_REALTIME (wall clock; file names and logs only, never for sync).
//   kSession    the session timebase: the server's CLOCK_MONOTONIC (see DESIGN.md).
//   kDevice     a camera's own clock (GigE tick counter, sim clock); epoch and rate are
//               the device's, only differences within one device are meaningful.
#pragma once

#include <chrono>
#include <compare>
#include <cstdint>
#include <limits>
#include <string>

namespace swimcap {

enum class Clock : std::uint8_t { kMonotonic, kRealtime, kSession, kDevice };

const char* ClockName(Clock clock);

/// Signed nanoseconds. std::chrono::nanoseconds is int64 on every supported platform.
using Duration = std::chrono::nanoseconds;
static_assert(sizeof(Duration::rep) == 8);

inline constexpr std::int64_t kInvalidTimeNs = std::numeric_limits<std::int64_t>::min();

template <Clock C>
class Time {
 public:
  static constexpr Clock kClock = C;

  /// The invalid time (kInvalidTimeNs): "this frame has no device timestamp".
  constexpr Time() = default;
  static constexpr Time FromNs(std::int64_t ns) { return Time(ns); }
  static constexpr Time Invalid() { return Time(); }

  constexpr std::int64_t ns() const { return ns_; }
  constexpr bool valid() const { return ns_ != kInvalidTimeNs; }
  constexpr explicit operator bool() const { return valid(); }

  constexpr Time operator+(Duration d) const { return Time(ns_ + d.count()); }
  constexpr Time operator-(Duration d) const { return Time(ns_ - d.count()); }
  constexpr Time& operator+=(Duration d) { ns_ += d.count(); return *this; }
  constexpr Time& operator-=(Duration d) { ns_ -= d.count(); return *this; }
  constexpr Duration operator-(Time other) const { return Duration(ns_ - other.ns_); }
  constexpr auto operator<=>(const Time&) const = default;

 private:
  constexpr explicit Time(std::int64_t ns) : ns_(ns) {}
  std::int64_t ns_ = kInvalidTimeNs;
};

using MonotonicTime = Time<Clock::kMonotonic>;
using RealtimeTime = Time<Clock::kRealtime>;
using SessionTime = Time<Clock::kSession>;
using DeviceTime = Time<Clock::kDevice>;

/// Reads CLOCK_MONOTONIC / CLOCK_REALTIME.
MonotonicTime NowMonotonic();
RealtimeTime NowRealtime();

constexpr Duration Nanoseconds(std::int64_t n) { return Duration(n); }
constexpr Duration Microseconds(std::int64_t n) { return Duration(n * 1000); }
constexpr Duration Milliseconds(std::int64_t n) { return Duration(n * 1000000); }
constexpr Duration Seconds(std::int64_t n) { return Duration(n * 1000000000); }

/// For display and statistics only (never in interfaces): seconds as double.
constexpr double ToSeconds(Duration d) { return static_cast<double>(d.count()) * 1e-9; }
constexpr double ToMilliseconds(Duration d) { return static_cast<double>(d.count()) * 1e-6; }
constexpr double ToMicroseconds(Duration d) { return static_cast<double>(d.count()) * 1e-3; }

/// Human-readable duration with a sensible unit: "850 ns", "12.345 us", "3.200 ms", "4.000 s".
std::string FormatDuration(Duration d);

/// ISO-8601 UTC with milliseconds, e.g. "2026-12-14T19:57:41.123Z" (logs, manifests).
std::string FormatIso8601(RealtimeTime t);

/// Frame period for a rate given as a rational (PAL: 25/1 -> 40 ms; NTSC 30000/1001).
constexpr Duration FramePeriod(std::int64_t rate_num, std::int64_t rate_den) {
  return Duration((std::int64_t{1000000000} * rate_den + rate_num / 2) / rate_num);
}

}  // namespace swimcap
