#include "processing/timing/frame_sets.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

#include "processing/io/csv.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::timing {

namespace rec = capture::recording;

void TimingOptions::Check() const {
  if (field_interval <= Duration{0})
    throw OptionsError("field-interval", fmt::format("must be > 0, got {} ns", field_interval.count()));
  if (max_residual <= Duration{0})
    throw OptionsError("max-residual", fmt::format("must be > 0, got {} ns", max_residual.count()));
  if (const Status s = estimator.Check(); !s) throw OptionsError("estimator", s.error().message);
}

namespace {

struct Stamp {
  std::int64_t sequence;
  std::int64_t time;  // session ns
};

/// The lower-envelope line of (sequence, time): below every point, minimizing the sum of
/// the distances above it. That sum is n * (mean time - line(mean sequence)), so the line
/// is the lower convex hull's support at the mean sequence: the hull edge spanning it.
/// Returns false (with why) when it cannot be fitted.
bool FitLowerEnvelope(std::vector<Stamp> stamps, Duration nominal_period, double& at_zero, double& slope,
                      std::string& why) {
  std::sort(stamps.begin(), stamps.end(),
            [](const Stamp& a, const Stamp& b) { return a.sequence != b.sequence ? a.sequence < b.sequence : a.time < b.time; });
  std::vector<Stamp> pts;
  for (const Stamp& p : stamps)
    if (pts.empty() || pts.back().sequence != p.sequence) pts.push_back(p);
  if (pts.size() < 3) {
    why = "fewer than 3 frames";
    return false;
  }
  const std::int64_t x0 = pts.front().sequence, y0 = pts.front().time;
  // Cross product sign of (b - a) x (c - a) in long double: times span up to hours of ns.
  auto cross = [&](const Stamp& a, const Stamp& b, const Stamp& c) {
    const long double abx = static_cast<long double>(b.sequence - a.sequence);
    const long double aby = static_cast<long double>(b.time - a.time);
    const long double acx = static_cast<long double>(c.sequence - a.sequence);
    const long double acy = static_cast<long double>(c.time - a.time);
    return abx * acy - aby * acx;
  };
  std::vector<Stamp> hull;
  for (const Stamp& p : pts) {
    while (hull.size() >= 2 && cross(hull[hull.size() - 2], hull.back(), p) <= 0) hull.pop_back();
    hull.push_back(p);
  }
  long double mean_x = 0;
  for (const Stamp& p : pts) mean_x += static_cast<long double>(p.sequence - x0);
  mean_x /= static_cast<long double>(pts.size());
  std::size_t e = 0;
  while (e + 2 < hull.size() && static_cast<long double>(hull[e + 1].sequence - x0) < mean_x) ++e;
  const Stamp& a = hull[e];
  const Stamp& b = hull[e + 1];
  slope = static_cast<double>(b.time - a.time) / static_cast<double>(b.sequence - a.sequence);
  const double nominal = static_cast<double>(nominal_period.count());
  if (!(slope > 0.9 * nominal && slope < 1.1 * nominal)) {
    why = fmt::format("fitted period {:.3f} ms is not within 10 % of the nominal {:.3f} ms", slope * 1e-6, nominal * 1e-6);
    return false;
  }
  at_zero = static_cast<double>(a.time - y0) - slope * static_cast<double>(a.sequence - x0);
  return true;
}

}  // namespace

std::vector<FieldTime> FieldTimes(const CameraTimeline& camera, const TimingOptions& options,
                                  std::string* clock_description, FrameClockFit* fit) {
  std::optional<clock::ClockMapping> mapping;
  if (options.refit_clocks && !camera.clock_samples.empty()) {
    clock::ClockMapping m = clock::FitOffline(camera.clock_samples, options.estimator);
    if (m.valid()) mapping = m;
  }
  const int fields = camera.interlaced ? 2 : 1;
  const Duration half = camera.frame_period / 2;
  // Session time of every frame's timestamp (refit mapping of host_ns, else session_ns).
  std::vector<const rec::FrameRecord*> records;
  std::vector<Stamp> stamps;
  std::vector<std::size_t> stamp_part_begin;  // where each part's stamps start
  std::size_t part = 0;
  for (std::size_t i = 0; i < camera.frames.size(); ++i) {
    while (part < camera.part_begin.size() && camera.part_begin[part] <= i) {
      stamp_part_begin.push_back(stamps.size());
      ++part;
    }
    const rec::FrameRecord& r = camera.frames[i];
    if (!rec::InMedia(r.status)) continue;
    std::int64_t t = kInvalidTimeNs;
    if (mapping && r.host_ns != kInvalidTimeNs)
      t = mapping->ToSession(MonotonicTime::FromNs(r.host_ns)).ns();
    else
      t = r.session_ns;
    if (t == kInvalidTimeNs)
      throw InputError(camera.name + ".frames.csv", fmt::format("frame {}", r.index),
                       mapping ? "no host_ns or session_ns to place it in time" : "no session_ns (and no clock samples)");
    records.push_back(&r);
    stamps.push_back({static_cast<std::int64_t>(r.sequence), t});
  }
  FrameClockFit local_fit;
  FrameClockFit& f = fit ? *fit : local_fit;
  f = FrameClockFit{};
  // One line per part (the camera reopened: sequence and phase start afresh).
  if (stamp_part_begin.empty() || stamp_part_begin.front() != 0) stamp_part_begin.insert(stamp_part_begin.begin(), 0);
  stamp_part_begin.push_back(stamps.size());
  double sum = 0, period_sum = 0;
  std::int64_t worst = 0;
  std::size_t fitted_stamps = 0;
  int fitted_parts = 0, parts = 0;
  for (std::size_t p = 0; p + 1 < stamp_part_begin.size(); ++p) {
    if (stamp_part_begin[p] >= stamp_part_begin[p + 1]) continue;
    ++parts;
    const auto begin = stamps.begin() + static_cast<std::ptrdiff_t>(stamp_part_begin[p]);
    const auto end = stamps.begin() + static_cast<std::ptrdiff_t>(stamp_part_begin[p + 1]);
    std::vector<Stamp> part_stamps(begin, end);
    double at_zero = 0, slope = 0;
    std::string why_not;
    if (!options.fit_frame_clock || !FitLowerEnvelope(part_stamps, camera.frame_period, at_zero, slope, why_not)) {
      if (f.why_not.empty()) f.why_not = why_not;
      continue;
    }
    ++fitted_parts;
    period_sum += slope;
    // The origin FitLowerEnvelope used: the first point in (sequence, time) order.
    const Stamp origin = *std::min_element(part_stamps.begin(), part_stamps.end(), [](const Stamp& a, const Stamp& b) {
      return a.sequence != b.sequence ? a.sequence < b.sequence : a.time < b.time;
    });
    const std::int64_t x0 = origin.sequence, y0 = origin.time;
    for (auto s = begin; s != end; ++s) {
      const std::int64_t line = y0 + std::llround(at_zero + slope * static_cast<double>(s->sequence - x0));
      const std::int64_t late = s->time - line;
      sum += static_cast<double>(late);
      worst = std::max(worst, late);
      s->time = line;
      ++fitted_stamps;
    }
  }
  // Fitted when every part was (a part that cannot be fitted keeps its timestamps).
  if (fitted_parts > 0 && fitted_parts == parts) {
    f.fitted = true;
    f.why_not.clear();
    f.period_ns = period_sum / fitted_parts;
    f.late_mean = Duration(std::llround(sum / static_cast<double>(fitted_stamps)));
    f.late_max = Duration(worst);
  }
  if (clock_description) {
    *clock_description = mapping ? "refit: " + mapping->ToString() : std::string("as recorded");
    if (f.fitted)
      *clock_description += fmt::format("; frame clock {:.4f} ms", f.period_ns * 1e-6);
    else if (options.fit_frame_clock)
      *clock_description += "; no frame clock fit (" + f.why_not + ")";
  }
  const Duration shift = camera.delay + options.timestamp_delay;
  std::vector<FieldTime> out;
  out.reserve(records.size() * static_cast<std::size_t>(fields));
  for (std::size_t i = 0; i < records.size(); ++i) {
    const SessionTime first = SessionTime::FromNs(stamps[i].time) - shift;
    for (int k = 0; k < fields; ++k) out.push_back({records[i]->index, k, first + half * k});
  }
  return out;
}

namespace {

std::int64_t FloorDiv(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

}  // namespace

TimingResult BuildFrameSets(const std::vector<CameraTimeline>& cameras, const TimingOptions& options) {
  options.Check();
  if (cameras.empty()) throw InputError("", "", "timing: no camera");
  std::vector<std::vector<FieldTime>> fields;
  TimingResult result;
  SessionTime begin = SessionTime::FromNs(std::numeric_limits<std::int64_t>::min() + 1);
  SessionTime end = SessionTime::FromNs(std::numeric_limits<std::int64_t>::max());
  for (const CameraTimeline& cam : cameras) {
    CameraTimingReport report;
    report.name = cam.name;
    FrameClockFit fit;
    fields.push_back(FieldTimes(cam, options, &report.clock, &fit));
    report.frame_clock_fit = fit.fitted;
    report.timestamp_late_mean = fit.late_mean;
    report.timestamp_late_max = fit.late_max;
    std::vector<FieldTime>& f = fields.back();
    if (f.empty()) throw InputError(cam.name + ".frames.csv", "", "no frame in the media");
    std::stable_sort(f.begin(), f.end(), [](const FieldTime& a, const FieldTime& b) { return a.time < b.time; });
    report.fields = static_cast<std::int64_t>(f.size());
    for (const rec::FrameRecord& r : cam.frames)
      if (r.status != rec::FrameStatus::kWritten) report.dropped_frames += r.count;
    begin = std::max(begin, f.front().time);
    end = std::min(end, f.back().time);
    result.cameras.push_back(report);
  }
  if (end < begin)
    throw InputError("", "", fmt::format("timing: the cameras do not overlap in time (latest start {} ns after "
                                         "earliest end)", (begin - end).count()));
  // Grid aligned to multiples of the interval in session time, so takes of one session
  // share instants.
  const std::int64_t step = options.field_interval.count();
  const std::int64_t first_k = -FloorDiv(-begin.ns(), step);  // ceil
  const std::int64_t last_k = FloorDiv(end.ns(), step);
  std::vector<std::size_t> cursor(cameras.size(), 0);
  std::vector<std::vector<std::int64_t>> residuals(cameras.size());
  for (std::int64_t k = first_k; k <= last_k; ++k) {
    FrameSet set;
    set.index = k - first_k;
    set.instant = SessionTime::FromNs(k * step);
    for (std::size_t c = 0; c < cameras.size(); ++c) {
      const std::vector<FieldTime>& f = fields[c];
      std::size_t& i = cursor[c];
      while (i + 1 < f.size() && f[i + 1].time <= set.instant) ++i;
      std::size_t best = i;
      if (i + 1 < f.size() && (f[i + 1].time - set.instant) < (set.instant - f[i].time)) best = i + 1;
      FieldRef ref;
      ref.residual = f[best].time - set.instant;
      CameraTimingReport& rep = result.cameras[c];
      if (std::abs(ref.residual.count()) > options.max_residual.count()) {
        ++rep.missing_sets;
      } else {
        ref.frame = f[best].frame;
        ref.field = f[best].field;
        residuals[c].push_back(ref.residual.count());
        if (2 * std::abs(ref.residual.count()) > step) ++rep.displaced_sets;
      }
      set.cameras.push_back(ref);
    }
    result.sets.push_back(std::move(set));
  }
  for (std::size_t c = 0; c < cameras.size(); ++c) {
    std::vector<std::int64_t>& r = residuals[c];
    CameraTimingReport& rep = result.cameras[c];
    if (r.empty()) continue;
    double sum = 0;
    std::int64_t worst = 0;
    for (std::int64_t v : r) sum += std::abs(static_cast<double>(v)), worst = std::max(worst, std::abs(v));
    rep.mean_abs_residual = Duration(static_cast<std::int64_t>(std::llround(sum / static_cast<double>(r.size()))));
    rep.max_abs_residual = Duration(worst);
    std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2), r.end());
    rep.phase = Duration(r[r.size() / 2]);
  }
  return result;
}

std::string FrameSetsCsv(const std::vector<CameraTimeline>& cameras, const TimingResult& result) {
  std::string out = "set,instant_ns";
  for (const CameraTimeline& c : cameras) out += fmt::format(",{0}_frame,{0}_field,{0}_residual_ns", c.name);
  out += '\n';
  for (const FrameSet& s : result.sets) {
    out += fmt::format("{},{}", s.index, s.instant.ns());
    for (const FieldRef& f : s.cameras) {
      if (f.frame < 0)
        out += fmt::format(",-1,,{}", f.residual.count());
      else
        out += fmt::format(",{},{},{}", f.frame, f.field, f.residual.count());
    }
    out += '\n';
  }
  return out;
}

std::string FormatReport(const TimingResult& result) {
  std::string out =
      fmt::format("{} frame sets\n{:<12} {:>8} {:>8} {:>10} {:>10} {:>10} {:>8} {:>9} {:>10} {:>10}  clock\n",
                  result.sets.size(), "camera", "fields", "dropped", "phase_ms", "mean_ms", "max_ms", "missing",
                  "displaced", "late_ms", "late_max");
  for (const CameraTimingReport& c : result.cameras)
    out += fmt::format("{:<12} {:>8} {:>8} {:>10.3f} {:>10.3f} {:>10.3f} {:>8} {:>9} {:>10.3f} {:>10.3f}  {}\n", c.name,
                       c.fields, c.dropped_frames, ToMilliseconds(c.phase), ToMilliseconds(c.mean_abs_residual),
                       ToMilliseconds(c.max_abs_residual), c.missing_sets, c.displaced_sets,
                       ToMilliseconds(c.timestamp_late_mean), ToMilliseconds(c.timestamp_late_max), c.clock);
  return out;
}

std::vector<clock::SyncSample> ParseClockSamplesCsv(const std::string& text, const std::string& source) {
  const CsvTable table = ParseCsv(text, source,
                                  {"sequence", "burst", "t1_local_ns", "t2_session_ns", "t3_session_ns", "t4_local_ns",
                                   "rtt_ns", "offset_ns", "burst_best"});
  auto int64 = [&](const CsvRecord& r, std::size_t col) {
    const std::string& s = table.Text(r, col);
    std::int64_t v = 0;
    const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || p != s.data() + s.size())
      throw InputError(source, fmt::format("line {}: column '{}'", r.line, table.columns[col]),
                       fmt::format("expected an integer (ns), got '{}'", s));
    return v;
  };
  std::vector<clock::SyncSample> out;
  for (const CsvRecord& r : table.records) {
    clock::SyncSample s{MonotonicTime::FromNs(int64(r, 2)), SessionTime::FromNs(int64(r, 3)),
                        SessionTime::FromNs(int64(r, 4)), MonotonicTime::FromNs(int64(r, 5))};
    if (!s.Plausible())
      throw InputError(source, fmt::format("line {}", r.line), "timestamps out of order (t1 <= t4, t2 <= t3)");
    out.push_back(s);
  }
  return out;
}

Duration EstimateDelay(const std::vector<double>& reference, const std::vector<double>& signal, Duration interval,
                       Duration max_lag) {
  if (interval <= Duration{0}) throw std::invalid_argument("EstimateDelay: interval must be > 0");
  const int n = static_cast<int>(std::min(reference.size(), signal.size()));
  const int max_k = static_cast<int>(max_lag.count() / interval.count());
  if (max_k < 1 || n < 4 * max_k + 8)
    throw std::invalid_argument(fmt::format("EstimateDelay: {} samples are too few for a +-{} sample search", n, max_k));
  // Normalized correlation at lag k: signal[i + k] against reference[i].
  auto corr = [&](int k) {
    double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    int m = 0;
    for (int i = std::max(0, -k); i < n && i + k < n; ++i) {
      const double a = reference[static_cast<std::size_t>(i)], b = signal[static_cast<std::size_t>(i + k)];
      if (std::isnan(a) || std::isnan(b)) continue;
      sa += a, sb += b, saa += a * a, sbb += b * b, sab += a * b, ++m;
    }
    if (m < 3) return -2.0;
    const double va = saa - sa * sa / m, vb = sbb - sb * sb / m;
    if (va <= 0 || vb <= 0) return -2.0;
    return (sab - sa * sb / m) / std::sqrt(va * vb);
  };
  std::vector<double> c(static_cast<std::size_t>(2 * max_k + 1));
  int best = 0;
  for (int k = -max_k; k <= max_k; ++k) {
    c[static_cast<std::size_t>(k + max_k)] = corr(k);
    if (c[static_cast<std::size_t>(k + max_k)] > c[static_cast<std::size_t>(best + max_k)]) best = k;
  }
  if (c[static_cast<std::size_t>(best + max_k)] <= -2.0)
    throw std::invalid_argument("EstimateDelay: the signals are flat (no motion)");
  double frac = 0;
  if (best > -max_k && best < max_k) {
    const double y0 = c[static_cast<std::size_t>(best + max_k - 1)], y1 = c[static_cast<std::size_t>(best + max_k)],
                 y2 = c[static_cast<std::size_t>(best + max_k + 1)];
    const double den = y0 - 2 * y1 + y2;
    if (den < 0) frac = std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5);
  }
  return Duration(std::llround((best + frac) * static_cast<double>(interval.count())));
}

}  // namespace swimcap::processing::timing
