// Calibration on the simulator's pictures and rigs (capture/sim): the checkerboard scene
// rendered through a known camera of the reference pool rig, and the rig's 12 control
// point markers.
#include <cstdio>

#include <gtest/gtest.h>

#include "capture/sim/frame_renderer.h"
#include "capture/sim/rigs.h"
#include "capture/sim/world.h"
#include "processing/calib/extrinsics.h"
#include "processing/calib/intrinsics.h"
#include "processing/calib/synthetic_rig_for_test.h"

namespace swimcap::processing::calib {
namespace {

// Rendered frames of the sim's moving 13x9-square, 42 mm board (12x8 inner corners) seen
// by pool camera lat-1, calibrated by the stage's own detection + Zhang.
TEST(CalibSim, IntrinsicsFromRenderedCheckerboardFrames) {
  const Rig rig = sim::Pool6Rig();
  const CameraModel& truth = rig.cameras[0];
  sim::SceneOptions scene;
  scene.kind = sim::SceneKind::kCalibration;
  scene.underwater_backdrop = true;
  const sim::World world(scene, sim::MakeMotion("none", *rig.volume).ValueOrThrow(), *rig.volume);
  sim::FrameRenderOptions options;
  options.pixel_format = capture::PixelFormat::kMono8;
  options.field_order = capture::FieldOrder::kProgressive;
  options.noise_sigma = 1.0;
  auto renderer = sim::FrameRenderer::Create(&world, truth, options).ValueOrThrow();

  IntrinsicsOptions calib;
  calib.board = {12, 8, 0.042};
  std::vector<BoardView> views;
  int frames = 0;
  for (int i = 0; i < 30; ++i) {
    // 0.7 s apart: the board's sweep (periods 3-8 s) visits many poses.
    const Duration t = Milliseconds(700LL * i);
    const sim::RenderedFrame frame = renderer->Render(i, t, Duration(0)).ValueOrThrow();
    ++frames;
    cv::Mat gray(truth.intrinsics.height, truth.intrinsics.width, CV_8UC1,
                 const_cast<std::uint8_t*>(frame.payload.data()));
    BoardView view;
    view.source = fmt::format("sim#{}", i);
    if (DetectBoard(gray, calib.board, view)) views.push_back(std::move(view));
  }
  std::printf("rendered %d frames, board found in %zu\n", frames, views.size());
  ASSERT_GE(views.size(), 8u);
  const IntrinsicsResult result =
      CalibrateFromViews(views, cv::Size(truth.intrinsics.width, truth.intrinsics.height), calib, "sim");
  const Intrinsics& in = result.intrinsics;
  std::printf("sim board: fx %.2f (true %.2f) fy %.2f (%.2f) cx %.2f (%.2f) cy %.2f (%.2f) k1 %.4f (%.4f) "
              "rms %.3f px, %d views used\n",
              in.fx, truth.intrinsics.fx, in.fy, truth.intrinsics.fy, in.cx, truth.intrinsics.cx, in.cy,
              truth.intrinsics.cy, in.k1, truth.intrinsics.k1, result.rms_px, result.views_used());
  // A 0.55 m board 2-3 m away covers a small part of the image: fx, fy to 2 %.
  EXPECT_NEAR(in.fx, truth.intrinsics.fx, 0.02 * truth.intrinsics.fx);
  EXPECT_NEAR(in.fy, truth.intrinsics.fy, 0.02 * truth.intrinsics.fy);
  EXPECT_LT(result.rms_px, 0.5);
}

// The sim's reference pool rig and its 12 control-point markers, 0.5 px noise.
TEST(CalibSim, ExtrinsicsOnThePool6RigControlPoints) {
  const Rig truth = sim::Pool6Rig();
  ControlPoints points;
  points.source = "sim markers";
  for (const sim::ControlPoint& p : sim::Scene::ControlPoints(*truth.volume)) points.point_in_world[p.name] = p.point_in_world;
  ASSERT_EQ(points.point_in_world.size(), 12u);
  const Observations observations = testing::Observe(
      truth, points, [](const CameraModel& c, const Eigen::Vector3d& p) { return c.Project(p); }, 0.5, 99);
  Rig intrinsics = truth;
  for (CameraModel& c : intrinsics.cameras) c.cam_from_world = Rigid3{};
  const Rig rig = SolveExtrinsics(intrinsics, points, observations, {});
  std::vector<PinholeProjection> models;
  for (const CameraModel& c : rig.cameras) models.emplace_back(c);
  ModelsByCamera by_camera;
  for (const PinholeProjection& m : models) by_camera[m.camera().name] = &m;
  const auto camera_errors = ComputeCameraErrors(by_camera, points, observations);
  const auto reconstruction = ComputeReconstructionErrors(by_camera, points, observations);
  std::printf("pool6 rig, sim markers, 0.5 px noise:\n%s\n%s", FormatCameraErrors(camera_errors).c_str(),
              FormatReconstructionErrors(reconstruction).c_str());
  for (std::size_t i = 0; i < rig.cameras.size(); ++i)
    EXPECT_LT((rig.cameras[i].CentreInWorld() - truth.cameras[i].CentreInWorld()).norm(), 0.05) << rig.cameras[i].name;
  EXPECT_LT(Summarize(reconstruction).rms_3d_mm, 4.0);
}

}  // namespace
}  // namespace swimcap::processing::calib
