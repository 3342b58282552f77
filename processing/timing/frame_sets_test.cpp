// Timing on frames.csv files synthesized from a known model: two nodes (one with a clock
// offset of 1.234 s and 30 ppm drift, recorded with a wrong online mapping), three
// free-running interlaced cameras with their own phases and frame-rate errors, drops.
// The frame sets must pick the truly nearest field, with residuals within 0.1 ms of the
// truth; cross-correlation must recover an injected 7 ms converter delay within 2 ms.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <unistd.h>

#include <gtest/gtest.h>

#include "capture/recording/sidecar/manifest.h"
#include "processing/io/input_error.h"
#include "processing/timing/frame_sets.h"

namespace swimcap::processing::timing {
namespace {

namespace rec = capture::recording;

struct Node {
  std::int64_t offset_ns = 0;  // local - session at session time 0
  double drift = 0;            // d(local - session)/d(session)
  std::int64_t Local(std::int64_t session_ns) const {
    return session_ns + offset_ns + std::llround(drift * static_cast<double>(session_ns));
  }
};

struct CameraModelT {
  std::string name;
  Node node;
  std::int64_t start_ns = 0;  // session time of frame 0's first field
  double rate_error = 0;      // frame period = 40 ms * (1 + rate_error)
  std::vector<std::int64_t> drops;  // frame numbers lost on the device
  std::int64_t online_error_ns = 0; // error of the recorder's session_ns
  std::int64_t True(std::int64_t k) const {
    return start_ns + std::llround(static_cast<double>(k) * 40e6 * (1 + rate_error));
  }
};

constexpr int kFrames = 300;  // 12 s

CameraTimeline Synthesize(const CameraModelT& m, bool with_samples) {
  CameraTimeline t;
  t.name = m.name;
  std::int64_t index = 0;
  for (int k = 0; k < kFrames; ++k) {
    rec::FrameRecord r;
    r.sequence = static_cast<std::uint64_t>(k);
    if (std::find(m.drops.begin(), m.drops.end(), k) != m.drops.end()) {
      r.status = rec::FrameStatus::kDroppedDevice;
      r.index = -1;
      r.host_ns = r.session_ns = kInvalidTimeNs;
      t.frames.push_back(r);
      continue;
    }
    r.index = index++;
    const std::int64_t s = m.True(k);
    r.host_ns = m.node.Local(s);
    r.session_ns = s + m.online_error_ns;
    t.frames.push_back(r);
  }
  if (with_samples) {
    // Exchanges every 0.5 s over the take plus a second either side, 80 us each way.
    for (std::int64_t s = -Seconds(1).count(); s < Seconds(14).count(); s += Milliseconds(500).count()) {
      const std::int64_t path = 80000;
      t.clock_samples.push_back({MonotonicTime::FromNs(m.node.Local(s - path)), SessionTime::FromNs(s),
                                 SessionTime::FromNs(s + 20000), MonotonicTime::FromNs(m.node.Local(s + 20000 + path))});
    }
  }
  return t;
}

std::vector<CameraModelT> Models() {
  const Node a{0, 0}, b{1234000000, 30e-6};
  return {
      {"lat-1", a, Milliseconds(1000).count() + 3100000, 0, {}, 0},
      {"lat-2", b, Milliseconds(1000).count() + 12700000, 40e-6, {57, 58}, 2500000},
      {"bottom-1", b, Milliseconds(1000).count() + 31400000, -25e-6, {200}, 2500000},
  };
}

// The truth: nearest true field of camera m to `instant` (frame number k, field f).
struct Truth {
  std::int64_t k = -1;
  int field = 0;
  std::int64_t residual = 0;
  std::int64_t margin = 0;  // distance to the runner-up: ties are not a fair question
};
Truth Nearest(const CameraModelT& m, std::int64_t instant) {
  std::vector<std::pair<std::int64_t, std::pair<std::int64_t, int>>> c;
  for (int k = 0; k < kFrames; ++k) {
    if (std::find(m.drops.begin(), m.drops.end(), k) != m.drops.end()) continue;
    for (int f = 0; f < 2; ++f) c.push_back({m.True(k) + f * Milliseconds(20).count() - instant, {k, f}});
  }
  std::sort(c.begin(), c.end(), [](auto& x, auto& y) { return std::abs(x.first) < std::abs(y.first); });
  return {c[0].second.first, c[0].second.second, c[0].first, std::abs(c[1].first) - std::abs(c[0].first)};
}

std::int64_t MediaIndex(const CameraModelT& m, std::int64_t k) {
  std::int64_t dropped_before = 0;
  for (std::int64_t d : m.drops) dropped_before += d < k ? 1 : 0;
  return k - dropped_before;
}

TEST(TimingTest, FrameSetsPickTheTrulyNearestFields) {
  const std::vector<CameraModelT> models = Models();
  std::vector<CameraTimeline> cams;
  for (const auto& m : models) cams.push_back(Synthesize(m, true));
  TimingOptions options;
  const TimingResult result = BuildFrameSets(cams, options);
  ASSERT_GT(result.sets.size(), 500u);
  std::printf("%s", FormatReport(result).c_str());
  std::int64_t checked = 0, worst = 0, missing = 0;
  for (const FrameSet& set : result.sets)
    for (std::size_t c = 0; c < models.size(); ++c) {
      const Truth truth = Nearest(models[c], set.instant.ns());
      const FieldRef& got = set.cameras[c];
      worst = std::max(worst, std::abs(got.residual.count() - truth.residual));
      EXPECT_NEAR(static_cast<double>(got.residual.count()), static_cast<double>(truth.residual), 1e5)
          << models[c].name << " set " << set.index;
      if (truth.margin < 200000) continue;  // within 0.2 ms of a tie
      ++checked;
      if (std::abs(truth.residual) > options.max_residual.count()) {  // only a drop does this
        EXPECT_EQ(got.frame, -1) << models[c].name << " set " << set.index;
        ++missing;
        continue;
      }
      EXPECT_EQ(got.frame, MediaIndex(models[c], truth.k)) << models[c].name << " set " << set.index;
      EXPECT_EQ(got.field, truth.field) << models[c].name << " set " << set.index;
    }
  EXPECT_GT(checked, 1500);
  EXPECT_EQ(missing, result.cameras[1].missing_sets + result.cameras[2].missing_sets);
  EXPECT_GT(missing, 0);
  std::printf("max |residual - truth| = %.3f us over %lld camera fields\n", worst * 1e-3,
              static_cast<long long>(checked));
  // Report: phases, drops and their effect.
  EXPECT_EQ(result.cameras[1].dropped_frames, 2);
  EXPECT_EQ(result.cameras[2].dropped_frames, 1);
  EXPECT_EQ(result.cameras[0].dropped_frames, 0);
  EXPECT_EQ(result.cameras[0].displaced_sets, 0);
  // Each lost field leaves one output instant without a field within half an interval.
  EXPECT_EQ(result.cameras[1].displaced_sets + result.cameras[1].missing_sets, 4);
  EXPECT_EQ(result.cameras[2].displaced_sets + result.cameras[2].missing_sets, 2);
  EXPECT_NEAR(ToMilliseconds(result.cameras[0].phase), 3.1, 0.1);
  EXPECT_LE(result.cameras[0].max_abs_residual, Milliseconds(10));
  EXPECT_NE(result.cameras[1].clock.find("refit"), std::string::npos);

  // CSV has one line per set plus the header, with every camera's three columns.
  const std::string csv = FrameSetsCsv(cams, result);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), static_cast<long>(result.sets.size() + 1));
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "set,instant_ns,lat-1_frame,lat-1_field,lat-1_residual_ns,lat-2_frame,lat-2_field,lat-2_residual_ns,"
            "bottom-1_frame,bottom-1_field,bottom-1_residual_ns");
}

TEST(TimingTest, WithoutSamplesTheRecordedSessionTimesAreUsed) {
  std::vector<CameraModelT> models = Models();
  std::vector<CameraTimeline> cams;
  for (const auto& m : models) cams.push_back(Synthesize(m, false));
  const TimingResult result = BuildFrameSets(cams, TimingOptions{});
  EXPECT_EQ(result.cameras[1].clock.rfind("as recorded", 0), 0u) << result.cameras[1].clock;
  // lat-2's session_ns are 2.5 ms late: its residuals carry that error.
  int checked = 0;
  for (const FrameSet& set : result.sets) {
    const Truth truth = Nearest(models[1], set.instant.ns());
    if (truth.margin < 6000000) continue;  // the 2.5 ms error may pick the other field here
    ++checked;
    EXPECT_NEAR(static_cast<double>(set.cameras[1].residual.count()), truth.residual + 2.5e6, 1e5);
  }
  EXPECT_GT(checked, 100);
}

TEST(TimingTest, FrameClockFitRemovesLateTimestamps) {
  // Host timestamps late by a one-sided random delay (scheduling, transfer: exponential,
  // mean 1.5 ms, capped at 15 ms), a 30 ppm node clock drift and a dropped frame; the
  // fitted frame clock must put every frame back on its true instant.
  CameraModelT m = Models()[1];
  m.drops = {40};
  CameraTimeline cam = Synthesize(m, true);
  std::mt19937_64 rng(11);
  std::exponential_distribution<double> late(1.0 / 1.5e6);
  for (rec::FrameRecord& r : cam.frames)
    if (r.index >= 0) r.host_ns += std::llround(std::min(late(rng), 15e6));
  TimingOptions options;
  FrameClockFit fit;
  std::string clock;
  const std::vector<FieldTime> fitted = FieldTimes(cam, options, &clock, &fit);
  options.fit_frame_clock = false;
  const std::vector<FieldTime> raw = FieldTimes(cam, options);
  ASSERT_TRUE(fit.fitted) << fit.why_not;
  ASSERT_EQ(fitted.size(), raw.size());
  std::int64_t worst_fit = 0, worst_raw = 0;
  for (std::size_t i = 0; i < fitted.size(); ++i) {
    std::int64_t k = 0;  // frame number of media index fitted[i].frame
    while (MediaIndex(m, k) != fitted[i].frame || std::find(m.drops.begin(), m.drops.end(), k) != m.drops.end()) ++k;
    const std::int64_t truth = m.True(k) + fitted[i].field * Milliseconds(20).count();
    worst_fit = std::max(worst_fit, std::abs(fitted[i].time.ns() - truth));
    worst_raw = std::max(worst_raw, std::abs(raw[i].time.ns() - truth));
  }
  std::printf("frame clock fit: worst error %.1f us (raw timestamps %.1f us), late by %.3f ms mean, %.3f ms max; %s\n",
              worst_fit * 1e-3, worst_raw * 1e-3, ToMilliseconds(fit.late_mean), ToMilliseconds(fit.late_max),
              clock.c_str());
  EXPECT_LT(worst_fit, 20000);  // the fit's own error: the earliest frames' lateness (~us)
  EXPECT_GT(worst_raw, 5000000);
  EXPECT_NEAR(ToMilliseconds(fit.late_mean), 1.5, 0.3);
  EXPECT_NEAR(fit.period_ns, 40e6 * (1 + 40e-6), 20.0);  // the camera's rate error, in session time
  // A timestamp delay moves every field by it.
  options.fit_frame_clock = true;
  options.timestamp_delay = Milliseconds(42);
  EXPECT_EQ((fitted[5].time - FieldTimes(cam, options)[5].time), Milliseconds(42));
  // Too few frames: no fit, said so.
  CameraTimeline two = cam;
  two.frames.resize(2);
  FrameClockFit none;
  FieldTimes(two, TimingOptions{}, nullptr, &none);
  EXPECT_FALSE(none.fitted);
  EXPECT_EQ(none.why_not, "fewer than 3 frames");
}

TEST(TimingTest, BadInputIsNamed) {
  CameraTimeline empty;
  empty.name = "lat-9";
  try {
    BuildFrameSets({empty}, TimingOptions{});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "lat-9.frames.csv");
  }
  TimingOptions bad;
  bad.field_interval = Duration{0};
  EXPECT_THROW(bad.Check(), OptionsError);
  EXPECT_THROW(ParseClockSamplesCsv("1,1,100,x,60,200,0,0,1\n", "n1/clock_samples.csv"), InputError);
  EXPECT_THROW(ParseClockSamplesCsv("1,1,300,50,60,200,0,0,1\n", "n1/clock_samples.csv"), InputError);  // t4 < t1
  const auto ok = ParseClockSamplesCsv(
      "sequence,burst,t1_local_ns,t2_session_ns,t3_session_ns,t4_local_ns,rtt_ns,offset_ns,burst_best\n"
      "1,1,100,5000000000000150,5000000000000160,200,90,0,1\n",
      "n1/clock_samples.csv");
  ASSERT_EQ(ok.size(), 1u);
  EXPECT_EQ(ok[0].t2.ns(), 5000000000000150);
}

TEST(TimingTest, CrossCorrelationRecoversAConverterDelay) {
  // Motion signal: a swimmer's silhouette area, a sum of stroke harmonics with noise.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 2 * M_PI);
  std::vector<std::pair<double, double>> harmonics;
  for (int h = 1; h <= 6; ++h) harmonics.push_back({0.7 * h, u(rng)});
  auto motion = [&](double t) {
    double s = 0;
    for (auto [f, ph] : harmonics) s += std::sin(2 * M_PI * f * t + ph) / f;
    return s;
  };
  std::normal_distribution<double> noise(0, 0.01);
  // Two cameras in a frame-set result: values at each camera's own field times; the
  // second camera's timestamps are 7 ms late (its picture at t shows the world at t - 7 ms).
  std::vector<CameraModelT> models = Models();
  models[1].drops.clear();
  std::vector<CameraTimeline> cams = {Synthesize(models[0], true), Synthesize(models[1], true)};
  const TimingResult result = BuildFrameSets(cams, TimingOptions{});
  const Duration delay = Milliseconds(7);
  std::vector<double> ref, sig;
  for (const FrameSet& set : result.sets) {
    const double t = static_cast<double>(set.instant.ns()) * 1e-9;
    ref.push_back(motion(t + set.cameras[0].residual.count() * 1e-9) + noise(rng));
    sig.push_back(motion(t + (set.cameras[1].residual - delay).count() * 1e-9) + noise(rng));
  }
  const Duration lag = EstimateDelay(ref, sig, TimingOptions{}.field_interval, Milliseconds(200));
  // The samples sit at each camera's phase: the lag seen on the grid is delay minus the
  // phase difference, which the frame sets know.
  const Duration estimated = lag + (result.cameras[1].phase - result.cameras[0].phase);
  std::printf("injected delay 7.000 ms, estimated %.3f ms\n", ToMilliseconds(estimated));
  EXPECT_NEAR(ToMilliseconds(estimated), 7.0, 2.0);
  // Applying it moves the camera's residuals accordingly.
  cams[1].delay = estimated;
  const TimingResult corrected = BuildFrameSets(cams, TimingOptions{});
  EXPECT_NE(corrected.cameras[1].phase, result.cameras[1].phase);
  EXPECT_THROW(EstimateDelay(std::vector<double>(100, 1.0), std::vector<double>(100, 1.0), Milliseconds(20),
                             Milliseconds(200)),
               std::invalid_argument);
}

TEST(TimingTest, ReadsATakeFolderOfNodes) {
  // Two node folders as the recorder writes them: manifest.json, <camera>.frames.csv and,
  // for node-b, clock_samples.csv (client/clocksync format).
  const auto take = std::filesystem::temp_directory_path() / ("swimcap_timing_" + std::to_string(::getpid()));
  const std::vector<CameraModelT> models = Models();
  const std::vector<std::pair<std::string, std::vector<int>>> nodes = {{"node-a", {0}}, {"node-b", {1, 2}}};
  for (const auto& [node, cams] : nodes) {
    const auto dir = take / node;
    std::filesystem::create_directories(dir);
    rec::Manifest m;
    m.take = "t1";
    m.node = node;
    m.state = "stopped";
    m.clock.mapping = "clock-sync";
    for (int c : cams) {
      const CameraTimeline t = Synthesize(models[static_cast<std::size_t>(c)], node == "node-b");
      rec::ManifestCamera mc;
      mc.name = t.name;
      mc.format = {"dv", 720, 576, 25, 1, "bottom-first"};
      mc.container = "dv", mc.codec = "dv", mc.status = "ok";
      mc.frames_csv = t.name + ".frames.csv";
      std::ofstream csv(dir / mc.frames_csv);
      csv << rec::FramesCsvHeader() << '\n';
      for (const rec::FrameRecord& r : t.frames) csv << rec::FormatFrameRecord(r);
      m.cameras.push_back(mc);
      if (node == "node-b" && c == 1) {
        std::ofstream samples(dir / "clock_samples.csv");
        samples << "sequence,burst,t1_local_ns,t2_session_ns,t3_session_ns,t4_local_ns,rtt_ns,offset_ns,burst_best\n";
        int i = 0;
        for (const clock::SyncSample& x : t.clock_samples)
          samples << i << ',' << i << ',' << x.t1.ns() << ',' << x.t2.ns() << ',' << x.t3.ns() << ',' << x.t4.ns()
                  << ',' << x.Rtt().count() << ',' << x.Offset().count() << ",1\n", ++i;
      }
    }
    ASSERT_TRUE(rec::WriteManifest((dir / "manifest.json").string(), m));
  }
  const std::vector<CameraTimeline> cams = ReadTakeTimelines(take.string());
  ASSERT_EQ(cams.size(), 3u);
  EXPECT_EQ(cams[0].name, "lat-1");
  EXPECT_EQ(cams[2].name, "bottom-1");
  EXPECT_TRUE(cams[1].interlaced);
  EXPECT_EQ(cams[1].frame_period, Milliseconds(40));
  EXPECT_TRUE(cams[0].clock_samples.empty());
  EXPECT_EQ(cams[2].clock_samples.size(), 30u);  // the node's samples serve both its cameras
  const TimingResult result = BuildFrameSets(cams, TimingOptions{});
  EXPECT_NE(result.cameras[2].clock.find("refit"), std::string::npos);
  EXPECT_NEAR(ToMilliseconds(result.cameras[0].phase), 3.1, 0.01);
  EXPECT_EQ(result.cameras[1].dropped_frames, 2);
  // A node folder alone works too; a folder without manifests is named in the error.
  EXPECT_EQ(ReadTakeTimelines((take / "node-b").string()).size(), 2u);
  std::filesystem::create_directories(take / "empty");
  try {
    ReadTakeTimelines((take / "empty").string());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.file().find("empty"), std::string::npos);
  }
  std::filesystem::remove_all(take);
}

}  // namespace
}  // namespace swimcap::processing::timing
