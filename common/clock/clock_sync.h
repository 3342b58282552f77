// Mapping a node's CLOCK_MONOTONIC to the session timebase (the server's CLOCK_MONOTONIC)
// from NTP-style exchanges (RFC 5905 section 8 on-wire arithmetic, without its
// clock-discipline loop: we never steer the host clock, we only map timestamps).
//
// One exchange: the client stamps t1 (send) and t4 (receive) on its local clock, the
// server stamps t2 (receive) and t3 (send) in session time. Then
//   rtt    = (t4 - t1) - (t3 - t2)
//   offset = ((t2 - t1) + (t3 - t4)) / 2      (session - local, at the exchange midpoint)
// and the true offset lies within offset +- rtt/2 whatever the path asymmetry.
//
// The estimator keeps the lowest-RTT sample of each burst (queueing only ever adds delay,
// so the fastest exchange is the least biased), fits offset + drift by weighted least
// squares over a sliding window, and states an uncertainty: the best sample's rtt/2 bound
// combined with the fit's own error. The same fit over all of a take's samples
// (FitOffline) is what the processor uses: more samples on both sides of every frame.
#pragma once

#include <cstddef>
#include <deque>
#include <span>
#include <string>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::clock {

struct SyncSample {
  MonotonicTime t1;  ///< client send, local clock
  SessionTime t2;    ///< server receive, session clock
  SessionTime t3;    ///< server send, session clock
  MonotonicTime t4;  ///< client receive, local clock

  Duration Rtt() const { return (t4 - t1) - (t3 - t2); }
  /// session - local at the exchange midpoint.
  Duration Offset() const {
    return Duration(((t2.ns() - t1.ns()) + (t3.ns() - t4.ns())) / 2);
  }
  MonotonicTime Midpoint() const { return t1 + (t4 - t1) / 2; }
  /// A sample whose stamps are out of order is a bug or a forged reply; never fit it.
  bool Plausible() const;
};

/// session = local + offset + drift * (local - reference)
struct ClockMapping {
  MonotonicTime reference;       ///< local time at which `offset` applies
  Duration offset{0};            ///< session - local at `reference`
  double drift = 0;              ///< d(session - local)/d(local), dimensionless (1e-6 = 1 ppm)
  Duration uncertainty{0};       ///< bound on |mapped - true| within the fitted samples' span
  std::size_t samples_used = 0;  ///< 0 = no estimate yet (identity mapping, unknown error)
  /// Local times of the first and last fitted sample: between them the error is bounded by
  /// `uncertainty`; outside, the mapping extrapolates and its error grows (UncertaintyAt).
  MonotonicTime fit_begin;
  MonotonicTime fit_end;
  /// Bound on |fitted drift - true drift| (dimensionless): three standard errors of the
  /// fitted slope plus kDriftWander, or EstimatorOptions::max_drift_ppm when no drift was
  /// fitted (too short a span, too few samples, or an implausible slope).
  double drift_bound = 0;

  /// Allowance for a crystal's drift changing over a take (temperature): 1 ppm.
  static constexpr double kDriftWander = 1e-6;

  bool valid() const { return samples_used > 0; }
  /// The bound on |ToSession(local) - true session time|: `uncertainty` inside the fitted
  /// span, plus drift_bound x the distance to it outside (a node cut off from the clock
  /// sync states a growing uncertainty instead of its last fit's).
  Duration UncertaintyAt(MonotonicTime local) const;
  SessionTime ToSession(MonotonicTime local) const;
  MonotonicTime ToLocal(SessionTime session) const;
  double DriftPpm() const { return drift * 1e6; }
  std::string ToString() const;  ///< "offset -37.012 ms +- 45.000 us, drift +12.3 ppm (n=40)"

  static ClockMapping Identity() { return {}; }
};

struct EstimatorOptions {
  /// Only samples newer than this (local time) take part in the online fit.
  Duration window = Seconds(60);
  /// Samples with an RTT above best_rtt * rtt_factor + rtt_slack are ignored.
  double rtt_factor = 2.0;
  Duration rtt_slack = Microseconds(200);
  /// Below this span of samples drift is not fitted (kept at 0 or at the previous value).
  Duration min_drift_span = Seconds(4);
  /// Drift beyond this magnitude is rejected as implausible for a crystal (ppm).
  double max_drift_ppm = 500;

  Status Check() const;
};

class ClockEstimator {
 public:
  explicit ClockEstimator(EstimatorOptions options = {});

  /// Adds the exchanges of one burst; only the lowest-RTT plausible one is kept.
  /// Returns false if none was plausible.
  bool AddBurst(std::span<const SyncSample> burst);
  /// The current mapping (refitted on every AddBurst).
  const ClockMapping& mapping() const { return mapping_; }
  /// Every burst-best sample seen, for saving with the take.
  const std::vector<SyncSample>& history() const { return history_; }
  std::size_t rejected() const { return rejected_; }

 private:
  void Refit();

  EstimatorOptions options_;
  std::deque<SyncSample> window_;
  std::vector<SyncSample> history_;
  ClockMapping mapping_;
  std::size_t rejected_ = 0;
};

/// Fits one mapping over all samples of a take (same filtering as online, no window).
/// `samples` may contain every exchange, not only burst winners.
ClockMapping FitOffline(std::span<const SyncSample> samples, const EstimatorOptions& options = {});

/// Weighted least-squares fit of the given samples (no filtering); exposed for tests.
ClockMapping FitSamples(std::span<const SyncSample> samples, const EstimatorOptions& options);

}  // namespace swimcap::clock
