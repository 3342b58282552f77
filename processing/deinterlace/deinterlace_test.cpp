// Deinterlacing on a sim-rendered interlaced sequence (each field rendered at its own
// instant, bottom first as PAL DV): bobbed fields and field-native fields against the
// ground truth rendered progressively at each field's instant; the field order of a real
// PAL DV file made by ffmpeg.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "capture/sim/frame_renderer.h"
#include "capture/sim/rigs.h"
#include "capture/sim/world.h"
#include "processing/deinterlace/deinterlace.h"

namespace swimcap::processing::deinterlace {
namespace {

CameraModel HalfSize(CameraModel camera) {
  Intrinsics& k = camera.intrinsics;
  k.width /= 2, k.height /= 2;
  k.fx /= 2, k.fy /= 2;
  k.cx = (k.cx + 0.5) / 2 - 0.5, k.cy = (k.cy + 0.5) / 2 - 0.5;
  return camera;
}

cv::Mat Gray(const cv::Mat& rgb) {
  cv::Mat g;
  cv::cvtColor(rgb, g, cv::COLOR_RGB2GRAY);
  return g;
}

TEST(DeinterlaceSim, BobAndFieldNativeMatchTheFieldsAtTheirInstants) {
  const Rig rig = sim::Pool6Rig();
  // The ball motion moves fast, so the two fields of a frame really differ.
  sim::World world(sim::SceneOptions{}, sim::MakeMotion("ball", *rig.volume).ValueOrThrow(), *rig.volume);
  const CameraModel camera = HalfSize(*rig.Find("lat-1"));
  sim::FrameRenderOptions interlaced;
  interlaced.pixel_format = capture::PixelFormat::kRgb24;
  interlaced.field_order = capture::FieldOrder::kBottomFirst;
  interlaced.noise_sigma = 0;
  sim::FrameRenderOptions progressive = interlaced;
  progressive.field_order = capture::FieldOrder::kProgressive;
  auto ri = sim::FrameRenderer::Create(&world, camera, interlaced).ValueOrThrow();
  auto rp = sim::FrameRenderer::Create(&world, camera, progressive).ValueOrThrow();

  constexpr int kFrames = 6;
  std::vector<cv::Mat> frames, colour, truth;  // truth: one progressive picture per field instant
  for (int i = 0; i < kFrames; ++i) {
    const Duration t = Milliseconds(1000 + 40 * i);
    const cv::Mat rgb = ri->Render(i, t, Milliseconds(20)).ValueOrThrow().rgb;
    frames.push_back(Gray(rgb));
    colour.push_back(cv::Mat());
    cv::cvtColor(rgb, colour.back(), cv::COLOR_RGB2BGR);
    truth.push_back(Gray(rp->Render(2 * i, t, Duration{0}).ValueOrThrow().rgb));
    truth.push_back(Gray(rp->Render(2 * i + 1, t + Milliseconds(20), Duration{0}).ValueOrThrow().rgb));
  }

  // Field-native: the bottom field is first (frame rows 1, 3, ...), the top field second.
  const auto [first, second] = FieldsInTimeOrder(capture::FieldOrder::kBottomFirst);
  ASSERT_EQ(first, Field::kBottom);
  double native_worst = 99;
  for (int i = 0; i < kFrames; ++i) {
    const cv::Mat f0 = ExtractField(frames[static_cast<std::size_t>(i)], first);
    const cv::Mat f1 = ExtractField(frames[static_cast<std::size_t>(i)], second);
    ASSERT_EQ(f0.rows, camera.ForField(first).intrinsics.height);
    native_worst = std::min(native_worst, Psnr(f0, ExtractField(truth[2 * static_cast<std::size_t>(i)], first)));
    native_worst = std::min(native_worst, Psnr(f1, ExtractField(truth[2 * static_cast<std::size_t>(i) + 1], second)));
  }

  for (Filter filter : {Filter::kYadif, Filter::kBwdif}) {
    Bobber bob(filter, camera.intrinsics.width, camera.intrinsics.height, CV_8UC1, capture::FieldOrder::kBottomFirst);
    std::vector<cv::Mat> fields;
    for (const cv::Mat& f : frames)
      for (cv::Mat& out : bob.Push(f)) fields.push_back(out);
    for (cv::Mat& out : bob.Flush()) fields.push_back(out);
    ASSERT_EQ(fields.size(), 2u * kFrames) << FilterName(filter);
    double bob_mean = 0, weave_mean = 0;
    int in_order = 0;
    for (std::size_t k = 0; k < fields.size(); ++k) {
      const double own = Psnr(fields[k], truth[k]);
      bob_mean += own;
      weave_mean += Psnr(frames[k / 2], truth[k]);
      // Time order: each output field looks more like its own instant than the other field's.
      const std::size_t other = k % 2 == 0 ? k + 1 : k - 1;
      in_order += own > Psnr(fields[k], truth[other]) ? 1 : 0;
    }
    bob_mean /= static_cast<double>(fields.size());
    weave_mean /= static_cast<double>(fields.size());
    std::printf("%s: bob PSNR %.2f dB, weave %.2f dB, field-native (half height) worst %.2f dB, %d/%zu fields in order\n",
                FilterName(filter), bob_mean, weave_mean, native_worst, in_order, fields.size());
    EXPECT_GT(bob_mean, weave_mean + 1.0) << FilterName(filter);
    EXPECT_GE(bob_mean, 30.0) << FilterName(filter);
    EXPECT_GE(in_order, static_cast<int>(fields.size()) - 1) << FilterName(filter);

    // Colour (BGR) bobs to the same pictures: its luma matches the luma bob.
    Bobber bob_bgr(filter, camera.intrinsics.width, camera.intrinsics.height, CV_8UC3, capture::FieldOrder::kBottomFirst);
    std::vector<cv::Mat> bgr_fields;
    for (const cv::Mat& f : colour)
      for (cv::Mat& out : bob_bgr.Push(f)) bgr_fields.push_back(out);
    for (cv::Mat& out : bob_bgr.Flush()) bgr_fields.push_back(out);
    ASSERT_EQ(bgr_fields.size(), fields.size()) << FilterName(filter);
    double colour_worst = 99;
    for (std::size_t k = 0; k < fields.size(); ++k) {
      cv::Mat luma;
      cv::cvtColor(bgr_fields[k], luma, cv::COLOR_BGR2GRAY);
      colour_worst = std::min(colour_worst, Psnr(luma, fields[k]));
    }
    std::printf("%s: colour bob luma vs luma bob, worst %.2f dB\n", FilterName(filter), colour_worst);
    EXPECT_GE(colour_worst, 40.0) << FilterName(filter);
  }
  EXPECT_GE(native_worst, 45.0);  // exact rows, only 8-bit rounding differs
}

TEST(DeinterlaceFfmpeg, FieldOrderOfARealDvFile) {
  const auto dir = std::filesystem::temp_directory_path() / ("swimcap_deint_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string dv = (dir / "x.dv").string(), mkv = (dir / "p.mkv").string();
  const std::string cmd =
      "ffmpeg -v error -y -f lavfi -i testsrc=size=720x576:rate=25 -t 0.4 -vf setfield=bff -c:v dvvideo "
      "-pix_fmt yuv420p " + dv + " && ffmpeg -v error -y -f lavfi -i testsrc=size=320x240:rate=25 -t 0.2 -c:v ffv1 " + mkv;
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_EQ(ProbeFieldOrder(dv), capture::FieldOrder::kBottomFirst);
  EXPECT_EQ(ProbeFieldOrder(mkv), capture::FieldOrder::kProgressive);
  EXPECT_THROW(ProbeFieldOrder((dir / "missing.dv").string()), std::runtime_error);
  std::filesystem::remove_all(dir);
  EXPECT_THROW(Bobber(Filter::kBwdif, 64, 64, CV_8UC1, capture::FieldOrder::kProgressive), std::invalid_argument);
}

}  // namespace
}  // namespace swimcap::processing::deinterlace
