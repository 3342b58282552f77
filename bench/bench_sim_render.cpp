// bench_sim_render: how fast the simulator makes pictures, and whether pre-rendered
// playback keeps six PAL cameras in real time on this machine.
//
// Figures (all measured in this run; ratios are what to compare across machines):
//   render: PAL fields/s of the pool scene with the crawling humanoid (lateral + bottom
//           camera), and the speed-up of screen-rectangle culling over testing every
//           object at every pixel (the baseline);
//   playback: DV frames/s read back from the pre-render cache, and its ratio to the
//           real-time need of 6 cameras x 25 fps; the same ratio for live rendering.
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <mutex>
#include <filesystem>
#include <unistd.h>

#include "capture/sim/frame_renderer.h"
#include "capture/sim/prerender_cache.h"
#include "capture/sim/rigs.h"
#include "capture/sim/sim_camera.h"
#include "capture/sim/world.h"

using namespace swimcap;
using namespace swimcap::sim;

namespace {

// CPU time of this (single-threaded) process: the machine is shared, and CPU seconds
// do not count the time other processes hold the cores.
double Now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Fields per second rendering `frames` interlaced PAL frames from each camera.
double FieldsPerSecond(const World& world, const std::vector<CameraModel>& cameras, bool cull, int frames) {
  FrameRenderOptions options;
  options.pixel_format = capture::PixelFormat::kYuv420p;
  options.render.cull = cull;
  int fields = 0;
  std::vector<std::unique_ptr<FrameRenderer>> renderers;  // ray tables built outside the timing
  for (const auto& camera : cameras) renderers.push_back(FrameRenderer::Create(&world, camera, options).ValueOrThrow());
  const double start = Now();
  for (auto& renderer : renderers) {
    for (int k = 0; k < frames; ++k) {
      auto frame = renderer->Render(k, Milliseconds(40) * k + Milliseconds(300), Milliseconds(20));
      if (!frame) throw ErrorException(frame.error());
      fields += 2;
    }
  }
  return fields / (Now() - start);
}

}  // namespace

int main() {
  const Rig rig = Pool6Rig();
  const World world(SceneOptions{}, MakeMotion("crawl", *rig.volume).ValueOrThrow(), *rig.volume);
  const std::vector<CameraModel> cameras{rig.cameras[0], rig.cameras[4]};  // lat-1, bottom-1

  // Warm the ray tables and caches once, then measure.
  (void)FieldsPerSecond(world, {cameras[0]}, true, 1);
  const double culled = FieldsPerSecond(world, cameras, true, 3);
  const double brute = FieldsPerSecond(world, cameras, false, 1);
  std::printf("render  pool PAL fields/s (per CPU core, culling)    %8.1f\n", culled);
  std::printf("render  baseline: every object at every pixel          %8.1f\n", brute);
  std::printf("render  culling speed-up (ratio to baseline)           %8.2fx\n", culled / brute);

  // Pre-rendered playback: 8 DV frames in the cache, read back round-robin.
  const auto dir = std::filesystem::temp_directory_path() / ("bench_sim_cache_" + std::to_string(::getpid()));
  FrameRenderOptions dv_options;
  dv_options.pixel_format = capture::PixelFormat::kDv;
  auto dv = FrameRenderer::Create(&world, rig.cameras[0], dv_options).ValueOrThrow();
  bool built = false;
  auto cache = PrerenderCache::OpenOrBuild(
                   dir.string(), "bench", DvEncoder::kPalFrameBytes, 8,
                   [&](std::int64_t k) -> Result<std::vector<std::uint8_t>> {
                     auto f = dv->Render(k, Milliseconds(40) * k, Milliseconds(20));
                     if (!f) return f.error();
                     return std::move(f->payload);
                   },
                   &built)
                   .ValueOrThrow();
  std::vector<std::uint8_t> buf;
  const int reads = 3000;
  const double start = Now();
  for (int i = 0; i < reads; ++i) cache->Read(i % cache->frame_count(), &buf).ValueOrThrow();
  const double playback = reads / (Now() - start);
  std::filesystem::remove_all(dir);
  const double realtime = 6 * 25.0;  // frames/s for 6 PAL cameras
  std::printf("playback pre-rendered DV frames/s (per CPU core)       %8.1f\n", playback);
  std::printf("playback ratio to real time of 6 cameras x 25 fps      %8.2fx\n", playback / realtime);
  std::printf("live     ratio to real time of 6 cameras x 25 fps      %8.3fx  (2 fields per frame)\n",
              culled / 2 / realtime);

  // Six PAL DV sim cameras streaming from their caches at 25 fps, concurrently, through
  // the capture interface: are frames delivered on schedule? (Caches live in the build
  // tree and are reused by the next run.)
  struct LatenessSink : capture::FrameSink {
    std::mutex mutex;
    std::vector<std::int64_t> host_ns;
    void OnFrame(capture::Frame&& f) override {
      std::lock_guard lock(mutex);
      host_ns.push_back(f.metadata.host_time.ns());
    }
    void OnEvent(const capture::CameraEvent&) override {}
  };
  const int cached_frames = 12;
  std::vector<std::unique_ptr<SimCamera>> rig_cameras;
  std::vector<LatenessSink> sinks(rig.cameras.size());
  const double prerender_start = Now();
  for (const auto& c : rig.cameras) {
    SimCameraConfig config;
    config.rig = rig;
    config.camera_name = c.name;
    config.motion = "crawl";
    config.cache_dir = "sim_cache";
    config.prerender_frames = cached_frames;
    auto camera = SimCamera::Create(config).ValueOrThrow();
    camera->Open(capture::Format{capture::PixelFormat::kDv, 720, 576, 25, 1, capture::FieldOrder::kBottomFirst})
        .ValueOrThrow();
    rig_cameras.push_back(std::move(camera));
  }
  std::printf("playback pre-render of 6 x %d DV frames (CPU s)         %8.1f\n", cached_frames, Now() - prerender_start);
  // One shared epoch, set once every camera is open: all film the same world from frame 0.
  const MonotonicTime shared = NowMonotonic() + Milliseconds(200);
  for (auto& camera : rig_cameras) camera->SetEpoch(shared).ValueOrThrow();
  for (std::size_t i = 0; i < rig_cameras.size(); ++i) rig_cameras[i]->Start(&sinks[i]).ValueOrThrow();
  // Stream exactly the cached frames: 12 x 40 ms plus the delivery delay.
  timespec until{};
  const MonotonicTime end = shared + Milliseconds(40 * cached_frames) + Milliseconds(30);
  until.tv_sec = static_cast<time_t>(end.ns() / 1000000000);
  until.tv_nsec = static_cast<long>(end.ns() % 1000000000);
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &until, nullptr);
  std::int64_t worst_late = 0, delivered = 0, expected = 0;
  std::vector<std::int64_t> lateness;
  for (std::size_t i = 0; i < rig_cameras.size(); ++i) {
    rig_cameras[i]->Stop().ValueOrThrow();
    for (const auto& t : rig_cameras[i]->Truth()) {
      if (t.index >= cached_frames) continue;
      ++expected;
      if (!t.delivered) continue;
      ++delivered;
      const SimClock& clock = *rig_cameras[i]->clock();
      lateness.push_back((t.true_delivery - clock.TrueDelivery(t.index)).count());
      worst_late = std::max(worst_late, lateness.back());
    }
  }
  std::printf("playback 6 cameras live from cache: frames delivered    %5lld / %lld\n",
              static_cast<long long>(delivered), static_cast<long long>(expected));
  std::sort(lateness.begin(), lateness.end());
  const double median = lateness.empty() ? 0.0 : static_cast<double>(lateness[lateness.size() / 2]) * 1e-6;
  std::printf("playback 6 cameras: median / worst delivery lateness (ms) %6.3f / %.3f  (frame period 40 ms;\n"
              "         lateness is scheduler delay on this shared machine, see `uptime`)\n",
              median, static_cast<double>(worst_late) * 1e-6);
  return 0;
}
