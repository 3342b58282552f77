// bench_segment: segmentation speed at PAL (720x576) on sim pool frames (lat-1 and
// bottom-1 of pool6, crawling swimmer), swimcap's frozen segmenter (MOG2 applied with
// learning rate 0 + foam rule + closing + blob filter + rim refinement) vs OpenCV's MOG2
// with its defaults (learning on, shadow detection on) on the same frames, printed as a
// ratio measured in the same run.
#include <algorithm>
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

/// Frames per second of the fastest of `rounds` passes over the frames: on a shared,
/// loaded machine the fastest pass is the one least disturbed by other work.
template <typename F>
double FramesPerSecond(const std::vector<cv::Mat>& frames, int rounds, F&& apply) {
  double best = 1e30;
  for (int r = 0; r < rounds; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (const cv::Mat& f : frames) apply(f);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return static_cast<double>(frames.size()) / best;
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
    const int rounds = 10;
    // Interleaved passes (ours, then OpenCV's, `rounds` times), the fastest of each: both
    // see the same machine load.
    double fps_mog2 = 0, fps_ours = 0;
    for (int r = 0; r < rounds; ++r) {
      fps_ours = std::max(fps_ours, FramesPerSecond(frames, 1, [&](const cv::Mat& f) { mask = ours.Apply(f); }));
      fps_mog2 = std::max(fps_mog2, FramesPerSecond(frames, 1, [&](const cv::Mat& f) { mog2->apply(f, mask); }));
    }
    std::printf("  %-9s swimcap %6.1f  mog2-defaults %6.1f  ratio %.2f\n", name, fps_ours, fps_mog2,
                fps_ours / fps_mog2);
    // Learning the empty scene (what the pipeline pays per camera before segmenting): ours
    // vs OpenCV MOG2 learning the same frames with the same 1/n rate; fastest of `rounds`.
    {
      double best_ours = 1e30, best_mog2 = 1e30;
      for (int r = 0; r < rounds; ++r) {
        processing::segment::Segmenter fresh(options);
        auto t0 = std::chrono::steady_clock::now();
        for (const cv::Mat& f : learn) fresh.Learn(f);
        best_ours = std::min(best_ours, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        cv::Ptr<cv::BackgroundSubtractorMOG2> m = cv::createBackgroundSubtractorMOG2(500, options.var_threshold, false);
        t0 = std::chrono::steady_clock::now();
        int n = 0;
        for (const cv::Mat& f : learn) m->apply(f, mask, 1.0 / ++n);
        best_mog2 = std::min(best_mog2, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      }
      const double n = static_cast<double>(learn.size());
      std::printf("  %-9s   learning %.2f ms/frame vs OpenCV MOG2 %.2f ms/frame (ratio %.2f)\n", "",
                  1000.0 * best_ours / n, 1000.0 * best_mog2 / n, best_mog2 / best_ours);
    }
    // Where the time goes: the same segmenter with one step switched off at a time, and
    // with every extra step off (the frozen MOG2 alone); ms per frame.
    struct Variant {
      const char* what;
      void (*edit)(processing::segment::SegmentOptions&);
    };
    const Variant variants[] = {
        {"frozen MOG2 only", [](processing::segment::SegmentOptions& o) {
           o.foam_tolerance = 0, o.closing_radius = 0, o.min_blob_area = 0, o.edge_refine = false;
           o.bottom_brightness = 256;
         }},
        {"no foam/brightness rule", [](processing::segment::SegmentOptions& o) {
           o.foam_tolerance = 0, o.bottom_brightness = 256;
         }},
        {"no closing", [](processing::segment::SegmentOptions& o) { o.closing_radius = 0; }},
        {"no blob filter", [](processing::segment::SegmentOptions& o) { o.min_blob_area = 0; }},
        {"no rim refinement", [](processing::segment::SegmentOptions& o) { o.edge_refine = false; }},
    };
    const double ms_ours = 1000.0 / fps_ours;
    std::printf("  %-9s   all steps %.2f ms/frame; MOG2 defaults %.2f ms/frame\n", "", ms_ours, 1000.0 / fps_mog2);
    for (const Variant& v : variants) {
      processing::segment::SegmentOptions o = options;
      v.edit(o);
      processing::segment::Segmenter seg(o);
      for (const cv::Mat& f : learn) seg.Learn(f);
      seg.Freeze();
      const double ms = 1000.0 / FramesPerSecond(frames, rounds, [&](const cv::Mat& f) { mask = seg.Apply(f); });
      std::printf("  %-9s   %-24s %.2f ms/frame (the step costs %.2f)\n", "", v.what, ms, ms_ours - ms);
    }
  }
  return 0;
}
