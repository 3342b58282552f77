#include "common/clock/clock_sync.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

namespace swimcap::clock {

bool SyncSample::Plausible() const {
  if (!t1.valid() || !t2.valid() || !t3.valid() || !t4.valid()) return false;
  if (t4 < t1 || t3 < t2) return false;
  // Rtt() and Offset() subtract and add the stamps; refuse stamps whose arithmetic would
  // overflow int64 (only a corrupt file or forged reply gets there) before computing them.
  std::int64_t up = 0, held = 0, a = 0, b = 0, sum = 0;
  if (__builtin_sub_overflow(t4.ns(), t1.ns(), &up) || __builtin_sub_overflow(t3.ns(), t2.ns(), &held) ||
      __builtin_sub_overflow(t2.ns(), t1.ns(), &a) || __builtin_sub_overflow(t3.ns(), t4.ns(), &b) ||
      __builtin_add_overflow(a, b, &sum)) {
    return false;
  }
  return up - held >= 0;
}

SessionTime ClockMapping::ToSession(MonotonicTime local) const {
  const std::int64_t since_ref = local.ns() - reference.ns();
  const auto drift_ns = static_cast<std::int64_t>(std::llround(drift * static_cast<double>(since_ref)));
  return SessionTime::FromNs(local.ns() + offset.count() + drift_ns);
}

Duration ClockMapping::UncertaintyAt(MonotonicTime local) const {
  if (!local.valid() || !fit_begin.valid() || !fit_end.valid()) return uncertainty;
  std::int64_t outside = 0;
  if (local < fit_begin) outside = fit_begin.ns() - local.ns();
  if (local > fit_end) outside = local.ns() - fit_end.ns();
  const double grow = drift_bound * static_cast<double>(outside);
  // Saturate rather than overflow for absurd distances (a corrupt timestamp).
  if (!(grow < 4e18)) return Duration::max();
  return uncertainty + Duration(static_cast<std::int64_t>(std::llround(grow)));
}

MonotonicTime ClockMapping::ToLocal(SessionTime session) const {
  // session = ref + s + offset + drift * s, with s = local - ref
  const std::int64_t u = session.ns() - offset.count() - reference.ns();
  const auto s = static_cast<std::int64_t>(std::llround(static_cast<double>(u) / (1.0 + drift)));
  return MonotonicTime::FromNs(reference.ns() + s);
}

std::string ClockMapping::ToString() const {
  if (!valid()) return "no estimate";
  return fmt::format("offset {} +- {}, drift {:+.2f} ppm (n={})", FormatDuration(offset),
                     FormatDuration(uncertainty), DriftPpm(), samples_used);
}

Status EstimatorOptions::Check() const {
  if (window <= Duration::zero())
    return MakeError(ErrorCode::kInvalidArgument, "clock sync window must be positive");
  if (rtt_factor < 1.0)
    return MakeError(ErrorCode::kInvalidArgument, "rtt_factor must be >= 1 (got {})", rtt_factor);
  if (rtt_slack < Duration::zero())
    return MakeError(ErrorCode::kInvalidArgument, "rtt_slack must be >= 0");
  if (max_drift_ppm <= 0)
    return MakeError(ErrorCode::kInvalidArgument, "max_drift_ppm must be positive");
  return OkStatus();
}

ClockMapping FitSamples(std::span<const SyncSample> samples, const EstimatorOptions& options) {
  ClockMapping m;
  if (samples.empty()) return m;

  // Work relative to the first sample so doubles keep nanosecond precision.
  const std::int64_t x0 = samples.front().Midpoint().ns();
  const std::int64_t y0 = samples.front().Offset().count();
  double sw = 0, sx = 0, sy = 0;
  std::int64_t best_rtt = std::numeric_limits<std::int64_t>::max();
  std::int64_t x_min = std::numeric_limits<std::int64_t>::max();
  std::int64_t x_max = std::numeric_limits<std::int64_t>::min();
  std::vector<double> xs, ys, ws;
  xs.reserve(samples.size());
  ys.reserve(samples.size());
  ws.reserve(samples.size());
  for (const SyncSample& s : samples) {
    const std::int64_t rtt = s.Rtt().count();
    best_rtt = std::min(best_rtt, rtt);
    const double half = std::max(1000.0, 0.5 * static_cast<double>(rtt));  // floor: 1 us
    const double w = 1.0 / (half * half);
    const double x = static_cast<double>(s.Midpoint().ns() - x0);
    const double y = static_cast<double>(s.Offset().count() - y0);
    x_min = std::min(x_min, s.Midpoint().ns());
    x_max = std::max(x_max, s.Midpoint().ns());
    xs.push_back(x);
    ys.push_back(y);
    ws.push_back(w);
    sw += w;
    sx += w * x;
    sy += w * y;
  }
  const double mx = sx / sw;
  const double my = sy / sw;
  double slope = 0;
  double sxx = 0;
  bool drift_fitted = false;
  if (samples.size() >= 3 && Duration(x_max - x_min) >= options.min_drift_span) {
    double sxy = 0;
    for (std::size_t i = 0; i < xs.size(); ++i) {
      sxx += ws[i] * (xs[i] - mx) * (xs[i] - mx);
      sxy += ws[i] * (xs[i] - mx) * (ys[i] - my);
    }
    if (sxx > 0) {
      slope = sxy / sxx;
      drift_fitted = true;
    }
    if (std::abs(slope) * 1e6 > options.max_drift_ppm) {  // implausible: offset only
      slope = 0;
      drift_fitted = false;
    }
  }
  double sr = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    const double r = ys[i] - (my + slope * (xs[i] - mx));
    sr += ws[i] * r * r;
  }
  const double residual_rms = std::sqrt(sr / sw);
  if (drift_fitted) {
    // Weights are 1/(rtt/2)^2, a bound rather than a variance: take the larger of the
    // weighted residual variance and 1 (residuals as large as the bounds) per unit weight.
    const double dof = static_cast<double>(samples.size() - 2);
    const double unit_variance = std::max(1.0, sr / dof);
    m.drift_bound = 3.0 * std::sqrt(unit_variance / sxx) + ClockMapping::kDriftWander;
  } else {
    m.drift_bound = options.max_drift_ppm * 1e-6;
  }
  m.fit_begin = MonotonicTime::FromNs(x_min);
  m.fit_end = MonotonicTime::FromNs(x_max);

  m.reference = MonotonicTime::FromNs(x0 + static_cast<std::int64_t>(std::llround(mx)));
  m.offset = Duration(y0 + static_cast<std::int64_t>(std::llround(my)));
  m.drift = slope;
  m.uncertainty = Duration(best_rtt / 2 + static_cast<std::int64_t>(std::llround(2 * residual_rms)));
  m.samples_used = samples.size();
  return m;
}

ClockEstimator::ClockEstimator(EstimatorOptions options) : options_(options) {}

bool ClockEstimator::AddBurst(std::span<const SyncSample> burst) {
  const SyncSample* best = nullptr;
  for (const SyncSample& s : burst) {
    if (!s.Plausible()) {
      ++rejected_;
      continue;
    }
    if (best == nullptr || s.Rtt() < best->Rtt()) best = &s;
  }
  if (best == nullptr) return false;
  history_.push_back(*best);
  window_.push_back(*best);
  const MonotonicTime newest = best->Midpoint();
  while (!window_.empty() && newest - window_.front().Midpoint() > options_.window) {
    window_.pop_front();
  }
  Refit();
  return true;
}

void ClockEstimator::Refit() {
  Duration best = Duration::max();
  for (const SyncSample& s : window_) best = std::min(best, s.Rtt());
  const auto limit = Duration(static_cast<std::int64_t>(static_cast<double>(best.count()) * options_.rtt_factor)) +
                     options_.rtt_slack;
  std::vector<SyncSample> used;
  for (const SyncSample& s : window_) {
    if (s.Rtt() <= limit) used.push_back(s);
  }
  mapping_ = FitSamples(used, options_);
}

ClockMapping FitOffline(std::span<const SyncSample> samples, const EstimatorOptions& options) {
  std::vector<SyncSample> sorted;
  for (const SyncSample& s : samples) {
    if (s.Plausible()) sorted.push_back(s);
  }
  std::sort(sorted.begin(), sorted.end(),
            [](const SyncSample& a, const SyncSample& b) { return a.t1 < b.t1; });
  // Filter against the best RTT in a neighbourhood, so a loaded stretch of the take does
  // not disqualify everything around it and an idle stretch does not admit outliers.
  const Duration half_span = std::min(options.window / 2, Seconds(5));
  std::vector<SyncSample> used;
  std::size_t lo = 0, hi = 0;
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    const MonotonicTime t = sorted[i].t1;
    while (sorted[lo].t1 < t - half_span) ++lo;
    while (hi < sorted.size() && sorted[hi].t1 <= t + half_span) ++hi;
    Duration best = Duration::max();
    for (std::size_t j = lo; j < hi; ++j) best = std::min(best, sorted[j].Rtt());
    const auto limit =
        Duration(static_cast<std::int64_t>(static_cast<double>(best.count()) * options.rtt_factor)) +
        options.rtt_slack;
    if (sorted[i].Rtt() <= limit) used.push_back(sorted[i]);
  }
  return FitSamples(used, options);
}

}  // namespace swimcap::clock
