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

#include <cstdio>
#include <filesystem>
#include <unistd.h>

#include "capture/sim/frame_renderer.h"
#include "capture/sim/prerender_cache.h"
#include "capture/sim/rigs.h"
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
  return 0;
}
