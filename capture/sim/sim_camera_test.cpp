#include "capture/sim/sim_camera.h"

#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>

#include <gtest/gtest.h>

#include "capture/sim/rigs.h"
#include "capture/sim/world.h"

namespace swimcap::sim {
namespace {

namespace fs = std::filesystem;
using capture::CameraEventType;
using capture::FieldOrder;
using capture::Format;
using capture::PixelFormat;

class CollectingSink : public capture::FrameSink {
 public:
  void OnFrame(capture::Frame&& frame) override {
    std::lock_guard lock(mutex_);
    frames_.push_back(std::move(frame));
    cv_.notify_all();
  }
  void OnEvent(const capture::CameraEvent& event) override {
    std::lock_guard lock(mutex_);
    events_.push_back(event);
    cv_.notify_all();
  }
  bool WaitFrames(std::size_t n) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, std::chrono::seconds(20), [&] { return frames_.size() >= n; });
  }
  bool WaitEvent(CameraEventType type) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, std::chrono::seconds(20), [&] {
      for (const auto& e : events_) if (e.type == type) return true;
      return false;
    });
  }
  std::vector<capture::Frame> frames() {
    std::lock_guard lock(mutex_);
    return frames_;
  }
  std::vector<capture::CameraEvent> events() {
    std::lock_guard lock(mutex_);
    return events_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<capture::Frame> frames_;
  std::vector<capture::CameraEvent> events_;
};

// A small rig (fast tests): one 160x128 underwater camera.
SimCameraConfig SmallConfig() {
  SimCameraConfig c;
  Intrinsics in;
  in.width = 160;
  in.height = 128;
  in.fx = in.fy = 130;
  in.cx = 79.5;
  in.cy = 63.5;
  in.k1 = -0.1;
  c.rig.volume = Eigen::AlignedBox3d(Eigen::Vector3d(-1, -0.5, -1.4), Eigen::Vector3d(1, 0.5, 0));
  c.rig.cameras.push_back(LookAtCamera("small", in, {0, -2.2, -0.6}, {0, 0, -0.7}));
  c.camera_name = "small";
  c.motion = "ball";
  c.edge_samples = 2;
  return c;
}

Format SmallFormat(PixelFormat pf = PixelFormat::kYuv420p) {
  return Format{pf, 160, 128, 25, 1, FieldOrder::kBottomFirst};
}

TEST(SimCamera, ClockModelAndFaultsAreGroundTruth) {
  SimCameraConfig config = SmallConfig();
  config.faults.drift_ppm = 800;
  config.faults.start_phase = Milliseconds(7);
  config.faults.device_offset = Seconds(1000);
  config.faults.host_offset = Milliseconds(3);
  config.faults.host_drift_ppm = 50;
  config.faults.jitter = Milliseconds(1);
  config.faults.drop_frames = {3};
  auto camera = SimCamera::Create(config).ValueOrThrow();
  ASSERT_TRUE(camera->Open(SmallFormat()));
  // The epoch is set after Open() (which builds the ray table, slow under sanitizers) and
  // far enough ahead that frame 0 is still to come when Start() runs on a loaded machine.
  config.epoch = NowMonotonic() + Milliseconds(300);
  ASSERT_TRUE(camera->SetEpoch(*config.epoch));
  EXPECT_FALSE(camera->Open(SmallFormat()));  // state machine: already open
  CollectingSink sink;
  ASSERT_TRUE(camera->Start(&sink));
  EXPECT_FALSE(camera->Start(&sink));
  ASSERT_TRUE(sink.WaitFrames(7));
  ASSERT_TRUE(camera->Stop());
  const auto frames = sink.frames();
  const auto truth = camera->Truth();
  const SimClock& clock = *camera->clock();
  const Duration period = Milliseconds(40);

  // Frame 3 was dropped: sequence jumps, flagged, counted.
  ASSERT_GE(frames.size(), 7u);
  EXPECT_EQ(frames[0].metadata.sequence, 0u);
  EXPECT_EQ(frames[3].metadata.sequence, 4u);
  EXPECT_EQ(frames[3].metadata.dropped_before, 1u);
  EXPECT_TRUE(frames[3].metadata.flags & capture::kFrameDroppedBefore);
  EXPECT_EQ(camera->stats().frames_dropped_device, 1u);
  EXPECT_FALSE(truth[3].delivered);

  std::size_t f = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const FrameTruth& t = truth[i];
    // True instants: epoch + phase + k * period * (1 + drift).
    const double expected = 7e6 + static_cast<double>(t.index) * 40e6 * (1 + 800e-6);
    EXPECT_NEAR(static_cast<double>((t.true_capture - *config.epoch).count()), expected, 1.0);
    EXPECT_EQ(t.true_second_field - t.true_capture, Milliseconds(20));
    EXPECT_EQ(t.device_time.ns(), Seconds(1000).count() + Milliseconds(7).count() + t.index * period.count());
    if (!t.delivered) continue;
    ASSERT_LT(f, frames.size());
    const auto& m = frames[f++].metadata;
    EXPECT_EQ(m.sequence, t.sequence);
    EXPECT_EQ(m.device_time, t.device_time);
    EXPECT_EQ(m.host_time, t.host_time);
    EXPECT_EQ(m.field_order, FieldOrder::kBottomFirst);
    // Delivered after both fields, the latency and the jitter; stamped on the node's clock.
    EXPECT_GE(t.true_delivery, t.true_capture + period + config.faults.latency);
    EXPECT_EQ(t.host_time, clock.Perceived(t.true_delivery));
    const Duration perceived_offset = t.host_time - t.true_delivery;
    const double drift_ns = static_cast<double>((t.true_delivery - *config.epoch).count()) * 50e-6;
    EXPECT_NEAR(static_cast<double>((perceived_offset - Milliseconds(3)).count()), drift_ns, 1.0);
  }
  EXPECT_EQ(camera->stats().frames_delivered, frames.size());
  // Frames really come at the frame rate (paced, not as fast as possible).
  EXPECT_GE(frames.back().metadata.host_time - frames.front().metadata.host_time,
            (static_cast<std::int64_t>(frames.size()) - 1) * period);
}

TEST(SimCamera, StallAndDisconnectRaiseEvents) {
  SimCameraConfig config = SmallConfig();
  config.faults.stall_at_frame = 2;
  config.faults.stall_duration = Milliseconds(100);  // frames 2, 3, 4 lost
  config.faults.disconnect_at_frame = 7;
  auto camera = SimCamera::Create(config).ValueOrThrow();
  ASSERT_TRUE(camera->Open(SmallFormat(PixelFormat::kMono8)));
  ASSERT_TRUE(camera->SetEpoch(NowMonotonic() + Milliseconds(300)));
  CollectingSink sink;
  ASSERT_TRUE(camera->Start(&sink));
  ASSERT_TRUE(sink.WaitEvent(CameraEventType::kDisconnected));
  ASSERT_TRUE(camera->Stop());
  const auto frames = sink.frames();
  ASSERT_EQ(frames.size(), 4u);  // 0, 1, 5, 6
  EXPECT_EQ(frames[2].metadata.sequence, 5u);
  EXPECT_EQ(frames[2].metadata.dropped_before, 3u);
  EXPECT_EQ(frames[0].data.size(), 160u * 128u);
  std::vector<CameraEventType> types;
  for (const auto& e : sink.events()) types.push_back(e.type);
  EXPECT_EQ(types, (std::vector<CameraEventType>{CameraEventType::kStalled, CameraEventType::kRecovered,
                                                 CameraEventType::kDisconnected}));
}

TEST(SimCamera, PrerenderedPlaybackMatchesLiveRendering) {
  const fs::path dir = fs::temp_directory_path() / ("swimcap_sim_cache_" + std::to_string(::getpid()));
  SimCameraConfig config = SmallConfig();
  config.cache_dir = dir.string();
  config.prerender_frames = 3;
  config.faults.start_phase = Milliseconds(11);
  auto first = SimCamera::Create(config).ValueOrThrow();
  ASSERT_TRUE(first->Open(SmallFormat(PixelFormat::kRgb24)));
  EXPECT_TRUE(first->cached());
  EXPECT_TRUE(first->cache_built());
  auto second = SimCamera::Create(config).ValueOrThrow();
  ASSERT_TRUE(second->Open(SmallFormat(PixelFormat::kRgb24)));
  EXPECT_TRUE(second->cached());
  EXPECT_FALSE(second->cache_built());  // found on disk

  // Another phase is another set of pictures: a different cache file.
  SimCameraConfig shifted = config;
  shifted.faults.start_phase = Milliseconds(12);
  auto third = SimCamera::Create(shifted).ValueOrThrow();
  ASSERT_TRUE(third->Open(SmallFormat(PixelFormat::kRgb24)));
  EXPECT_TRUE(third->cache_built());

  // Stream from the cache; compare with a live render of the same frame indices.
  auto cached = SimCamera::Create(config).ValueOrThrow();
  ASSERT_TRUE(cached->Open(SmallFormat(PixelFormat::kRgb24)));
  ASSERT_TRUE(cached->SetEpoch(NowMonotonic() + Milliseconds(300)));
  CollectingSink sink;
  ASSERT_TRUE(cached->Start(&sink));
  EXPECT_FALSE(cached->SetEpoch(NowMonotonic()));  // not while streaming
  ASSERT_TRUE(sink.WaitFrames(4));  // 3 from the cache, then live
  ASSERT_TRUE(cached->Stop());
  World world(config.scene, MakeMotion("ball", *config.rig.volume).ValueOrThrow(), *config.rig.volume);
  FrameRenderOptions options;
  options.pixel_format = PixelFormat::kRgb24;
  options.field_order = FieldOrder::kBottomFirst;
  options.render.edge_samples = config.edge_samples;
  options.seed = config.scene.seed;
  auto live = FrameRenderer::Create(&world, config.rig.cameras[0], options).ValueOrThrow();
  const auto truth = cached->Truth();
  const auto frames = sink.frames();
  ASSERT_EQ(truth.front().index, 0);
  for (std::size_t i = 0; i < 4; ++i) {
    ASSERT_TRUE(truth[i].delivered);
    auto expect = live->Render(truth[i].index, truth[i].scene_time, Milliseconds(20)).ValueOrThrow();
    EXPECT_EQ(frames[i].data, expect.payload) << "frame " << truth[i].index;
  }
  fs::remove_all(dir);
}

TEST(SimCamera, GroundTruthFilesAreWritten) {
  const fs::path dir = fs::temp_directory_path() / ("swimcap_sim_gt_" + std::to_string(::getpid()));
  SimCameraConfig config = SmallConfig();
  config.ground_truth_dir = dir.string();
  config.faults.drift_ppm = -120;
  auto camera = SimCamera::Create(config).ValueOrThrow();
  ASSERT_TRUE(camera->Open(SmallFormat(PixelFormat::kMono8)));
  CollectingSink sink;
  ASSERT_TRUE(camera->Start(&sink));
  ASSERT_TRUE(sink.WaitFrames(3));
  ASSERT_TRUE(camera->Stop());
  std::ifstream faults(dir / "small.faults.json");
  const auto j = nlohmann::json::parse(faults);
  EXPECT_DOUBLE_EQ(j.at("drift_ppm").get<double>(), -120.0);
  EXPECT_EQ(j.at("period_ns").get<std::int64_t>(), 40000000);
  EXPECT_EQ(j.at("motion_offset_ns").get<std::int64_t>(), 0);
  std::ifstream csv(dir / "small.truth.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("index,sequence,delivered,true_capture_ns", 0), 0u);
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_GE(lines, 3);
  fs::remove_all(dir);
}

// A camera started again in the same world (a node process restarted during a take: a new
// SimCamera with the same epoch) continues the ground truth, so the frames of both starts
// are in it, each start's sequence from 0; a camera of another world starts a new record.
TEST(SimCamera, RestartInTheSameWorldContinuesTheGroundTruth) {
  const fs::path dir = fs::temp_directory_path() / ("swimcap_sim_restart_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  SimCameraConfig config = SmallConfig();
  config.ground_truth_dir = dir.string();
  const MonotonicTime epoch = NowMonotonic() - Seconds(1);  // the world is already running
  auto run = [&](MonotonicTime world) {
    SimCameraConfig c = config;
    c.epoch = world;
    auto camera = SimCamera::Create(c).ValueOrThrow();
    ASSERT_TRUE(camera->Open(SmallFormat(PixelFormat::kMono8)));
    CollectingSink sink;
    ASSERT_TRUE(camera->Start(&sink));
    ASSERT_TRUE(sink.WaitFrames(3));
    ASSERT_TRUE(camera->Stop());
  };
  struct Row {
    std::int64_t index, sequence, device_ns;
  };
  auto rows = [&] {
    std::ifstream csv(dir / "small.truth.csv");
    std::string line;
    std::vector<Row> out;
    int headers = 0;
    while (std::getline(csv, line)) {
      if (line.rfind("index,", 0) == 0) {
        ++headers;
        continue;
      }
      Row r{};
      EXPECT_EQ(std::sscanf(line.c_str(), "%ld,%ld,%*d,%*d,%*d,%*d,%ld", &r.index, &r.sequence, &r.device_ns), 3)
          << line;
      out.push_back(r);
    }
    EXPECT_EQ(headers, 1);
    return out;
  };
  run(epoch);
  const std::size_t first_run = rows().size();
  ASSERT_GE(first_run, 3u);
  run(epoch);
  const std::vector<Row> both = rows();
  ASSERT_GE(both.size(), first_run + 3);
  EXPECT_EQ(both[first_run].sequence, 0);  // the second start's first frame
  EXPECT_GT(both[first_run].index, both[first_run - 1].index);
  EXPECT_GT(both[first_run].device_ns, both[first_run - 1].device_ns);
  for (std::size_t i = 1; i < both.size(); ++i) {
    if (i == first_run) continue;
    EXPECT_EQ(both[i].sequence, both[i - 1].sequence + 1) << i;
  }
  run(epoch - Seconds(3));  // another world (another epoch): a new record
  const std::vector<Row> fresh = rows();
  ASSERT_GE(fresh.size(), 3u);
  EXPECT_LT(fresh.size(), both.size());
  EXPECT_EQ(fresh.front().sequence, 0);
  fs::remove_all(dir);
}

// motion_offset_ns moves the motion along its own time line: the crawl at scene time t is
// the plain crawl at t + offset (truth and pictures alike), and the cache key differs.
TEST(SimCameraConfig, MotionOffsetShiftsTheMotionAndItsKey) {
  auto config = SimCameraConfig::FromOptions("lat-1", {{"motion", "crawl"}, {"motion_offset_ns", "-4900000000"}});
  ASSERT_TRUE(config) << config.error().message;
  EXPECT_EQ(config->motion_offset, Milliseconds(-4900));
  const Eigen::AlignedBox3d volume = *config->rig.volume;
  const auto plain = MakeMotion("crawl", volume).ValueOrThrow();
  const auto shifted = MakeMotion("crawl", volume, config->motion_offset).ValueOrThrow();
  EXPECT_NE(plain->name(), shifted->name());
  const auto a = shifted->Joints(Milliseconds(3500));
  const auto b = plain->Joints(Milliseconds(-1400));
  ASSERT_EQ(a.size(), b.size());
  ASSERT_FALSE(a.empty());
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_LT((a[k].point_in_world - b[k].point_in_world).norm(), 1e-12);
  // 1.4 s before the plain crawl's start: its pelvis is 0.35 m further back.
  EXPECT_NEAR(shifted->Segments(Milliseconds(3500))[0].world_from_segment.translation.x() -
                  plain->Segments(Duration::zero())[0].world_from_segment.translation.x(),
              -0.35, 1e-9);
  auto bad = SimCameraConfig::FromOptions("lat-1", {{"motion_offset_ns", "soon"}});
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("motion_offset_ns"), std::string::npos);
}

TEST(SimCameraConfig, RejectsBadOptionsByName) {
  auto unknown = SimCameraConfig::FromOptions("lat-1", {{"rig", "pool6"}, {"colour", "red"}});
  ASSERT_FALSE(unknown);
  EXPECT_NE(unknown.error().message.find("'colour'"), std::string::npos);
  auto bad_number = SimCameraConfig::FromOptions("lat-1", {{"drift_ppm", "fast"}});
  ASSERT_FALSE(bad_number);
  EXPECT_NE(bad_number.error().message.find("drift_ppm"), std::string::npos);
  auto missing = SimCameraConfig::FromOptions("nope", {});
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  auto scene = SimCameraConfig::FromOptions("lat-1", {{"scene", "beach"}});
  ASSERT_FALSE(scene);
  EXPECT_NE(scene.error().message.find("beach"), std::string::npos);
  auto ok = SimCameraConfig::FromOptions("gait-3", {{"rig", "gaitlab8"}, {"drop_frames", "4,2"}});
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(ok->scene.kind, SceneKind::kLab);
  EXPECT_EQ(ok->faults.drop_frames, (std::vector<std::int64_t>{2, 4}));
  // Faults are checked against the frame period when the camera opens.
  SimCameraConfig config = SmallConfig();
  config.faults.start_phase = Milliseconds(40);
  auto camera = SimCamera::Create(config).ValueOrThrow();
  auto st = camera->Open(SmallFormat());
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().message.find("phase"), std::string::npos);
  EXPECT_FALSE(camera->Open(Format{PixelFormat::kYuv420p, 320, 240, 25, 1, FieldOrder::kProgressive}));
}

TEST(SimBackend, RegisteredAndEnumeratesTheRig) {
  auto backend = capture::BackendRegistry::Instance().Create("sim");
  ASSERT_TRUE(backend) << backend.error().message;
  auto devices = (*backend)->Enumerate({{"rig", "pool6"}});
  ASSERT_TRUE(devices);
  ASSERT_EQ(devices->size(), 6u);
  EXPECT_EQ((*devices)[4].id, "bottom-1");
  bool has_dv = false;
  for (const auto& f : (*devices)[0].formats) has_dv |= f.pixel_format == PixelFormat::kDv;
  EXPECT_TRUE(has_dv);
  auto camera = (*backend)->Create("lat-2", {{"rig", "pool6"}, {"seed", "5"}});
  ASSERT_TRUE(camera) << camera.error().message;
  EXPECT_EQ((*camera)->info().backend, "sim");
}

}  // namespace
}  // namespace swimcap::sim
