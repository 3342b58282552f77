#include "common/clock/clock_sync.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace swimcap::clock {
namespace {

// A simulated client whose local clock runs with a given offset and drift relative to the
// session clock: session - local = offset0 + drift * session (true time = session time).
struct SimulatedLink {
  double offset0_ns;
  double drift;  // dimensionless
  double base_forward_ns = 40'000;
  double base_return_ns = 30'000;  // asymmetric path: biases every sample by 5 us
  double jitter_mean_ns = 300'000;
  double spike_probability = 0.05;
  double spike_ns = 20'000'000;
  std::mt19937_64 rng{42};

  double LocalAt(double session_ns) const { return session_ns - (offset0_ns + drift * session_ns); }
  double TrueOffsetAtLocal(double local_ns) const {
    // invert local = s - o0 - d s  ->  s = (local + o0) / (1 - d)
    const double s = (local_ns + offset0_ns) / (1.0 - drift);
    return s - local_ns;
  }
  double Delay(double base) {
    std::exponential_distribution<double> jitter(1.0 / jitter_mean_ns);
    std::bernoulli_distribution spike(spike_probability);
    return base + jitter(rng) + (spike(rng) ? spike_ns : 0.0);
  }
  SyncSample Exchange(double session_send_ns) {
    const double s1 = session_send_ns;
    const double s2 = s1 + Delay(base_forward_ns);
    const double s3 = s2 + 15'000;  // server turnaround
    const double s4 = s3 + Delay(base_return_ns);
    return SyncSample{MonotonicTime::FromNs(std::llround(LocalAt(s1))),
                      SessionTime::FromNs(std::llround(s2)), SessionTime::FromNs(std::llround(s3)),
                      MonotonicTime::FromNs(std::llround(LocalAt(s4)))};
  }
};

TEST(ClockSyncTest, SampleArithmetic) {
  // local = session - 1 ms; 100 us each way; 10 us turnaround.
  SyncSample s{MonotonicTime::FromNs(1'000'000), SessionTime::FromNs(2'100'000),
               SessionTime::FromNs(2'110'000), MonotonicTime::FromNs(1'210'000)};
  EXPECT_EQ(s.Rtt(), Microseconds(200));
  EXPECT_EQ(s.Offset(), Milliseconds(1));
  EXPECT_TRUE(s.Plausible());
  SyncSample reversed = s;
  reversed.t4 = MonotonicTime::FromNs(999'000);
  EXPECT_FALSE(reversed.Plausible());
  // In order, but 2^63 apart: Rtt() would overflow (found by fuzz_clock_samples).
  SyncSample huge{MonotonicTime::FromNs(-9'223'372'036'854'770'808), SessionTime::FromNs(0),
                  SessionTime::FromNs(0), MonotonicTime::FromNs(54'775'808)};
  EXPECT_FALSE(huge.Plausible());
}

TEST(ClockSyncTest, MappingRoundTrips) {
  ClockMapping m;
  m.reference = MonotonicTime::FromNs(5'000'000'000);
  m.offset = Milliseconds(-37);
  m.drift = 80e-6;
  m.samples_used = 1;
  for (std::int64_t t : {0LL, 5'000'000'000LL, 123'456'789'012LL}) {
    const auto local = MonotonicTime::FromNs(t);
    EXPECT_NEAR(static_cast<double>(m.ToLocal(m.ToSession(local)).ns()), static_cast<double>(t), 1.0);
  }
  EXPECT_EQ(m.ToSession(m.reference).ns(), m.reference.ns() - 37'000'000);
}

struct Case {
  double offset_ms;
  double drift_ppm;
};

class ClockSyncRecovery : public ::testing::TestWithParam<Case> {};

TEST_P(ClockSyncRecovery, RecoversInjectedOffsetAndDrift) {
  const Case c = GetParam();
  SimulatedLink link{c.offset_ms * 1e6, c.drift_ppm * 1e-6};
  ClockEstimator estimator;
  std::vector<SyncSample> all;
  const double start = 1000e9;
  for (int burst = 0; burst < 30; ++burst) {
    std::vector<SyncSample> samples;
    for (int k = 0; k < 8; ++k) samples.push_back(link.Exchange(start + burst * 1e9 + k * 2e6));
    all.insert(all.end(), samples.begin(), samples.end());
    ASSERT_TRUE(estimator.AddBurst(samples));
  }
  const ClockMapping online = estimator.mapping();
  const ClockMapping offline = FitOffline(all);
  for (const ClockMapping* m : {&online, &offline}) {
    ASSERT_TRUE(m->valid());
    // Error of the mapped time at a few instants inside the fitted span.
    for (double s : {start + 2e9, start + 15e9, start + 29e9}) {
      const double local = link.LocalAt(s);
      const double mapped = static_cast<double>(m->ToSession(MonotonicTime::FromNs(std::llround(local))).ns());
      const double err = mapped - s;
      EXPECT_LT(std::abs(err), 100'000.0) << m->ToString();                       // goal: <= 100 us
      EXPECT_LE(std::abs(err), static_cast<double>(m->uncertainty.count()) + 1.0) << m->ToString();
    }
    EXPECT_NEAR(m->DriftPpm(), c.drift_ppm, 2.0) << m->ToString();             // goal: <= 2 ppm
  }
}

INSTANTIATE_TEST_SUITE_P(InjectedFaults, ClockSyncRecovery,
                         ::testing::Values(Case{-37, 0}, Case{12, 80}, Case{250, -80}, Case{0, 200}));

TEST(ClockSyncTest, ShortSpanFitsOffsetOnly) {
  SimulatedLink link{5e6, 50e-6};
  EstimatorOptions options;
  ClockEstimator estimator(options);
  std::vector<SyncSample> burst;
  for (int k = 0; k < 8; ++k) burst.push_back(link.Exchange(1e9 + k * 1e6));
  ASSERT_TRUE(estimator.AddBurst(burst));
  EXPECT_EQ(estimator.mapping().drift, 0.0);
  EXPECT_EQ(estimator.mapping().samples_used, 1u);
  EXPECT_NEAR(static_cast<double>(estimator.mapping().offset.count()), 5e6 + 50e-6 * 1e9, 200'000);
}

// A node cut off from the clock sync keeps mapping with its last fit. Its stated bound
// must grow with the time since the last sample, so it still holds 60 s later: with the
// drift fitted (30 s of bursts) and without (2 s of bursts, drift unknown).
TEST(ClockSyncTest, UncertaintyGrowsOutsideTheFittedSpan) {
  for (const int bursts : {30, 2}) {
    for (const double drift_ppm : {-80.0, 200.0}) {
      SimulatedLink link{12e6, drift_ppm * 1e-6};
      ClockEstimator estimator;
      const double start = 1000e9;
      for (int burst = 0; burst < bursts; ++burst) {
        std::vector<SyncSample> samples;
        for (int k = 0; k < 8; ++k) samples.push_back(link.Exchange(start + burst * 1e9 + k * 2e6));
        ASSERT_TRUE(estimator.AddBurst(samples));
      }
      const ClockMapping& m = estimator.mapping();
      SCOPED_TRACE(::testing::Message() << bursts << " bursts, " << drift_ppm << " ppm: " << m.ToString()
                                        << ", drift bound " << m.drift_bound * 1e6 << " ppm");
      ASSERT_TRUE(m.fit_begin.valid() && m.fit_end.valid());
      EXPECT_EQ(m.UncertaintyAt(m.fit_begin + (m.fit_end - m.fit_begin) / 2), m.uncertainty);
      if (bursts == 2) {
        EXPECT_EQ(m.drift_bound, EstimatorOptions{}.max_drift_ppm * 1e-6);
      }
      Duration previous = m.uncertainty;
      for (const double after_s : {1.0, 10.0, 60.0}) {
        const double s = start + (bursts - 1) * 1e9 + after_s * 1e9;
        const auto local = MonotonicTime::FromNs(std::llround(link.LocalAt(s)));
        const double err = static_cast<double>(m.ToSession(local).ns()) - s;
        const Duration bound = m.UncertaintyAt(local);
        EXPECT_LE(std::abs(err), static_cast<double>(bound.count())) << after_s << " s after the last sample";
        EXPECT_GT(bound, previous);
        previous = bound;
      }
      // The fitted case must stay useful: well under a millisecond a minute later.
      if (bursts == 30) {
        EXPECT_LT(previous, Microseconds(800));
      }
    }
  }
}

TEST(ClockSyncTest, ImplausibleSamplesAreRejected) {
  ClockEstimator estimator;
  SyncSample bad{MonotonicTime::FromNs(10), SessionTime::FromNs(5), SessionTime::FromNs(4),
                 MonotonicTime::FromNs(20)};
  EXPECT_FALSE(estimator.AddBurst(std::span<const SyncSample>(&bad, 1)));
  EXPECT_EQ(estimator.rejected(), 1u);
  EXPECT_FALSE(estimator.mapping().valid());
}

TEST(ClockSyncTest, OptionsCheck) {
  EstimatorOptions o;
  EXPECT_TRUE(o.Check().ok());
  o.rtt_factor = 0.5;
  EXPECT_FALSE(o.Check().ok());
}

}  // namespace
}  // namespace swimcap::clock
