// bench_segment: segmentation speed at PAL (720x576) on sim pool frames (lat-1 and
// bottom-1 of pool6, crawling swimmer), swimcap's frozen segmenter (MOG2 applied with
// learning rate 0 + foam rule + closing + blob filter + rim refinement) vs OpenCV's MOG2
// with its defaults (learning on, shadow detection on) on the same frames, printed as a
// ratio measured in the same run.
#include <chrono>
#include <cstdio>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/background_segm.hpp>

#include "capture/sim/frame_renderer.h"
#include "capture/sim/rigs.h"
#include "capture/sim/world.h"
#include "processing/segment/segmenter.h"

using namespace swimcap;

namespace {

std::vector<cv::Mat> Render(const sim::World& world, const CameraModel& camera, int first_ms, int n) {
  sim::FrameRenderOptions o;
  o.pixel_format = capture::PixelFormat::kRgb24;
  o.field_order = capture::FieldOrder::kProgressive;
  auto r = sim::FrameRenderer::Create(&world, camera, o).ValueOrThrow();
  std::vector<cv::Mat> out;
  for (int i = 0; i < n; ++i) {
    cv::Mat bgr;
    cv::cvtColor(r->Render(i, Milliseconds(first_ms + 40 * i), Duration{0}).ValueOrThrow().rgb, bgr, cv::COLOR_RGB2BGR);
    out.push_back(bgr);
  }
  return out;
}

template <typename F>
double FramesPerSecond(const std::vector<cv::Mat>& frames, int rounds, F&& apply) {
  const auto t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < rounds; ++r)
    for (const cv::Mat& f : frames) apply(f);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rounds * static_cast<double>(frames.size()) / s;
}

}  // namespace

int main() {
  cv::setNumThreads(1);  // one core: the machine is shared, and per-camera jobs run in parallel
  const Rig rig = sim::Pool6Rig();
  sim::World empty(sim::SceneOptions{}, sim::MakeMotion("none", *rig.volume).ValueOrThrow(), *rig.volume);
  sim::World swim(sim::SceneOptions{}, sim::MakeMotion("crawl", *rig.volume).ValueOrThrow(), *rig.volume);
  std::printf("bench_segment: PAL 720x576, 1 thread, frames/s (ratio = swimcap / OpenCV MOG2 defaults)\n");
  for (const char* name : {"lat-1", "bottom-1"}) {
    const CameraModel& camera = *rig.Find(name);
    const std::vector<cv::Mat> learn = Render(empty, camera, 0, 12);
    const std::vector<cv::Mat> frames = Render(swim, camera, 3000, 8);
    processing::segment::SegmentOptions options;
    options.mode = processing::segment::ModeFromCameraName(name);
    processing::segment::Segmenter ours(options);
    for (const cv::Mat& f : learn) ours.Learn(f);
    ours.Freeze();
    cv::Ptr<cv::BackgroundSubtractorMOG2> mog2 = cv::createBackgroundSubtractorMOG2();
    for (const cv::Mat& f : learn) {
      cv::Mat m;
      mog2->apply(f, m);
    }
    cv::Mat mask;
    const int rounds = 4;
    const double fps_mog2 = FramesPerSecond(frames, rounds, [&](const cv::Mat& f) { mog2->apply(f, mask); });
    const double fps_ours = FramesPerSecond(frames, rounds, [&](const cv::Mat& f) { mask = ours.Apply(f); });
    std::printf("  %-9s swimcap %6.1f  mog2-defaults %6.1f  ratio %.2f\n", name, fps_ours, fps_mog2,
                fps_ours / fps_mog2);
  }
  return 0;
}
