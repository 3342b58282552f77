// Silhouettes vs the simulator's ground truth on the pool scene (ripples, caustics, foam):
// each pool6 camera at half resolution learns an empty-pool sequence, then segments a
// crawling swimmer at other instants (the water keeps moving). Prints the IoU table and
// asserts the goals: >= 0.95 for lateral views, >= 0.93 for bottom views.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include <gtest/gtest.h>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/sim/frame_renderer.h"
#include "capture/sim/rigs.h"
#include "capture/sim/world.h"
#include "processing/segment/segmenter.h"

namespace swimcap::processing::segment {
namespace {

CameraModel HalfSize(CameraModel camera) {
  Intrinsics& k = camera.intrinsics;
  k.width /= 2, k.height /= 2;
  k.fx /= 2, k.fy /= 2;
  k.cx = (k.cx + 0.5) / 2 - 0.5, k.cy = (k.cy + 0.5) / 2 - 0.5;
  return camera;
}

struct Sample {
  cv::Mat bgr, truth;
};

std::vector<Sample> RenderSequence(const sim::World& world, const CameraModel& camera,
                                   const std::vector<Duration>& times) {
  sim::FrameRenderOptions options;
  options.pixel_format = capture::PixelFormat::kRgb24;
  options.field_order = capture::FieldOrder::kProgressive;
  options.noise_sigma = 1.0;
  auto renderer = sim::FrameRenderer::Create(&world, camera, options).ValueOrThrow();
  std::vector<Sample> out;
  for (std::size_t i = 0; i < times.size(); ++i) {
    sim::RenderedFrame frame = renderer->Render(static_cast<std::int64_t>(i), times[i], Duration{0}).ValueOrThrow();
    Sample s;
    cv::cvtColor(frame.rgb, s.bgr, cv::COLOR_RGB2BGR);
    s.truth = frame.silhouette;
    out.push_back(std::move(s));
  }
  return out;
}

TEST(SegmentSim, Pool6SilhouettesMatchGroundTruth) {
  const Rig rig = sim::Pool6Rig();
  sim::SceneOptions scene;  // pool, ripples, caustics, 6 foam patches
  sim::World empty(scene, sim::MakeMotion("none", *rig.volume).ValueOrThrow(), *rig.volume);
  sim::World swim(scene, sim::MakeMotion("crawl", *rig.volume).ValueOrThrow(), *rig.volume);

  // Empty pool: 40 frames over 1.6 s; the swimmer: 8 instants 3.0..6.5 s later, while the
  // arms go through the surface (foam) and the water has moved on.
  std::vector<Duration> empty_times, swim_times;
  for (int i = 0; i < 40; ++i) empty_times.push_back(Milliseconds(40 * i));
  int with_foam = 0;
  for (int i = 0; i < 8; ++i) {
    swim_times.push_back(Milliseconds(3000 + 500 * i));
    with_foam += swim.StateAt(swim_times.back()).foam.empty() ? 0 : 1;
  }
  EXPECT_GE(with_foam, 3) << "the swimmer sequence should have foam in several frames";

  std::printf("camera     mode     IoU(mean)  IoU(min)  truth px/frame  missed px  extra px\n");
  for (const CameraModel& full : rig.cameras) {
    const CameraModel camera = HalfSize(full);
    SegmentOptions options;
    options.mode = ModeFromCameraName(camera.name);
    Segmenter segmenter(options);
    for (const Sample& s : RenderSequence(empty, camera, empty_times)) segmenter.Learn(s.bgr);
    segmenter.Freeze();
    double sum = 0, worst = 1, area = 0, missed = 0, extra = 0;
    const std::vector<Sample> frames = RenderSequence(swim, camera, swim_times);
    int n = 0;
    for (const Sample& s : frames) {
      const cv::Mat mask = segmenter.Apply(s.bgr);
      const double iou = MaskIoU(mask, s.truth);
      missed += cv::countNonZero(s.truth & ~mask), extra += cv::countNonZero(mask & ~s.truth);
      if (const char* dump = std::getenv("SWIMCAP_SEGMENT_DUMP")) {
        // The frame beside itself with wrongly added pixels red and missed ones green.
        cv::Mat vis = s.bgr.clone();
        vis.setTo(cv::Scalar(0, 0, 255), mask & ~s.truth);
        vis.setTo(cv::Scalar(0, 255, 0), s.truth & ~mask);
        cv::Mat both;
        cv::hconcat(s.bgr, vis, both);
        cv::imwrite(fmt::format("{}/{}_{}.png", dump, camera.name, n), both);
      }
      ++n;
      sum += iou, worst = std::min(worst, iou);
      area += cv::countNonZero(s.truth);
    }
    const double mean = sum / static_cast<double>(frames.size());
    const double nf = static_cast<double>(frames.size());
    std::printf("%-10s %-8s %9.4f %9.4f %10.0f %9.0f %9.0f\n", camera.name.c_str(), CameraModeName(options.mode), mean,
                worst, area / nf, missed / nf, extra / nf);
    EXPECT_GT(area, 0) << camera.name << " never sees the swimmer";
    const double goal = options.mode == CameraMode::kBottom ? 0.93 : 0.95;
    EXPECT_GE(mean, goal) << camera.name;
  }
}

}  // namespace
}  // namespace swimcap::processing::segment
