#include "processing/calib/extrinsics.h"

#include <cstdio>
#include <map>

#include <gtest/gtest.h>

#include "processing/calib/synthetic_rig_for_test.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::calib {
namespace {

double AngleDegrees(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

Rig IntrinsicsOnly(Rig rig) {
  for (CameraModel& c : rig.cameras) c.cam_from_world = Rigid3{};
  return rig;
}

// The sim's pool6 rig (the reference study's layout): 6 cameras, 12 control points, 0.5 px
// image noise. Not every camera sees every point (the bottom cameras miss some corners).
TEST(CalibExtrinsics, PoolRigFromTwelveControlPointsWithHalfPixelNoise) {
  const Rig truth = testing::PoolRig();
  const ControlPoints points = testing::PoolControlPoints();
  const Observations observations = testing::Observe(
      truth, points, [](const CameraModel& c, const Eigen::Vector3d& p) { return c.Project(p); }, 0.5);
  std::map<std::string, int> seen;
  for (const Observation& o : observations.rows) ++seen[o.camera];
  ASSERT_EQ(seen.size(), 6u);
  for (const auto& [camera, n] : seen) ASSERT_GE(n, 9) << camera << " should see most of the 12 points";

  const Rig rig = SolveExtrinsics(IntrinsicsOnly(truth), points, observations, {});
  ASSERT_EQ(rig.cameras.size(), 6u);
  for (std::size_t i = 0; i < rig.cameras.size(); ++i) {
    const double centre_error_mm =
        (rig.cameras[i].CentreInWorld() - truth.cameras[i].CentreInWorld()).norm() * 1000;
    const double angle = AngleDegrees(rig.cameras[i].cam_from_world.rotation, truth.cameras[i].cam_from_world.rotation);
    std::printf("%s: centre error %.1f mm, rotation error %.3f deg\n", rig.cameras[i].name.c_str(), centre_error_mm,
                angle);
    EXPECT_LT(centre_error_mm, 30.0);
    EXPECT_LT(angle, 0.3);
  }

  std::vector<PinholeProjection> models;
  for (const CameraModel& c : rig.cameras) models.emplace_back(c);
  ModelsByCamera by_camera;
  for (const PinholeProjection& m : models) by_camera[m.camera().name] = &m;
  const std::vector<CameraError> camera_errors = ComputeCameraErrors(by_camera, points, observations);
  const std::vector<PointError> reconstruction = ComputeReconstructionErrors(by_camera, points, observations);
  std::printf("Calibration error per camera:\n%s\n3D reconstruction error on the control points:\n%s",
              FormatCameraErrors(camera_errors).c_str(), FormatReconstructionErrors(reconstruction).c_str());
  ASSERT_EQ(camera_errors.size(), 6u);
  for (const CameraError& e : camera_errors) {
    EXPECT_EQ(e.points, seen[e.camera]);
    // n points, 6 pose parameters: the residual RMS is ~0.5 * sqrt(1 - 6/(2n)) px per axis.
    EXPECT_GT(e.rms_px, 0.2);
    EXPECT_LT(e.rms_px, 1.0);
    EXPECT_LT(e.max_px, 2.5);
  }
  ASSERT_EQ(reconstruction.size(), 12u);
  const ReconstructionSummary summary = Summarize(reconstruction);
  EXPECT_EQ(summary.points, 12);
  EXPECT_GT(summary.rms_3d_mm, 0.1);  // noise must show
  EXPECT_LT(summary.rms_3d_mm, 3.0);
  EXPECT_LT(summary.max_3d_mm, 6.0);

  // CSV tables: header, 6 (12) rows, the RMS row last.
  const std::string csv = ReconstructionErrorsCsv(reconstruction);
  EXPECT_EQ(csv.rfind("point,cameras,dx_mm,dy_mm,dz_mm,error_mm\n", 0), 0u);
  EXPECT_NE(csv.find("\nRMS,12,"), std::string::npos);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 14);
  const std::string camera_csv = CameraErrorsCsv(camera_errors);
  EXPECT_EQ(std::count(camera_csv.begin(), camera_csv.end(), '\n'), 7);
}

TEST(CalibExtrinsics, NoiseFreeObservationsGiveExactPosesAndZeroErrors) {
  const Rig truth = testing::PoolRig();
  const ControlPoints points = testing::PoolControlPoints();
  const Observations observations = testing::Observe(
      truth, points, [](const CameraModel& c, const Eigen::Vector3d& p) { return c.Project(p); }, 0.0);
  const Rig rig = SolveExtrinsics(IntrinsicsOnly(truth), points, observations, {});
  for (std::size_t i = 0; i < rig.cameras.size(); ++i) {
    EXPECT_LT((rig.cameras[i].CentreInWorld() - truth.cameras[i].CentreInWorld()).norm(), 1e-6);
  }
  std::vector<PinholeProjection> models;
  for (const CameraModel& c : rig.cameras) models.emplace_back(c);
  ModelsByCamera by_camera;
  for (const PinholeProjection& m : models) by_camera[m.camera().name] = &m;
  EXPECT_LT(Summarize(ComputeReconstructionErrors(by_camera, points, observations)).max_3d_mm, 1e-3);
}

TEST(CalibExtrinsics, TriangulationOfRaysIsExactAndRejectsParallelRays) {
  const Eigen::Vector3d p(0.3, -0.2, 1.5);
  std::vector<Ray> rays;
  for (const Eigen::Vector3d& origin : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 2, 1)})
    rays.push_back({origin, (p - origin).normalized()});
  EXPECT_LT((*TriangulateRays(rays) - p).norm(), 1e-12);
  EXPECT_FALSE(TriangulateRays({rays[0], rays[0]}).has_value());
  EXPECT_FALSE(TriangulateRays({rays[0]}).has_value());
}

template <typename F>
std::string InputErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError thrown)";
}

TEST(CalibExtrinsics, MismatchedCameraNamesAndUnknownPointsAreNamed) {
  const Rig truth = testing::PoolRig();
  const ControlPoints points = ParseControlPoints("name,x,y,z\nA,0,0,0\nB,1,0,0\n", "points.csv");
  const Observations wrong_camera = ParseObservations("camera,point,u,v\nlat-1,A,10,20\nleft,B,30,40\n", "obs.csv");
  EXPECT_EQ(InputErrorOf([&] { CheckConsistent(wrong_camera, points, truth); }),
            "obs.csv: line 3: column 'camera': camera 'left' is not in the intrinsics (cameras there: bottom-1, "
            "bottom-2, lat-1, lat-2, lat-3, lat-4)");
  const Observations wrong_point = ParseObservations("lat-1,A,10,20\nlat-2,C,30,40\n", "obs.csv");
  EXPECT_EQ(InputErrorOf([&] { CheckConsistent(wrong_point, points, truth); }),
            "obs.csv: line 2: column 'point': point 'C' is not in points.csv");
  // Too few points for a pose.
  const Observations few = ParseObservations("lat-1,A,10,20\nlat-1,B,30,40\n", "obs.csv");
  EXPECT_NE(InputErrorOf([&] { SolveExtrinsics(truth, points, few, {}); }).find("camera lat-1: sees 2 control point(s)"),
            std::string::npos);
}

TEST(CalibExtrinsics, MalformedCsvLinesNameFileAndLine) {
  EXPECT_EQ(InputErrorOf([] { ParseControlPoints("name,x,y,z\nA,0,0,0\n# comment\nB,1,zero,0\n", "points.csv"); }),
            "points.csv: line 4: column 'y': expected a number, got 'zero'");
  EXPECT_EQ(InputErrorOf([] { ParseControlPoints("A,0,0\n", "points.csv"); }),
            "points.csv: line 1: expected 4 fields (name,x,y,z), got 3: 'A,0,0'");
  EXPECT_EQ(InputErrorOf([] { ParseControlPoints("A,0,0,0\nA,1,1,1\n", "points.csv"); }),
            "points.csv: line 2: column 'name': duplicate control point 'A' (also on line 1)");
  EXPECT_EQ(InputErrorOf([] { ParseControlPoints("A,0,0,nan\n", "points.csv"); }),
            "points.csv: line 1: column 'z': must be finite, got nan");
  EXPECT_EQ(InputErrorOf([] { ParseObservations("cam,A,1,2\ncam,A,3,4\n", "obs.csv"); }),
            "obs.csv: line 2: camera 'cam' observes point 'A' twice (also on line 1)");
  EXPECT_EQ(InputErrorOf([] { ParseObservations(",A,1,2\n", "obs.csv"); }),
            "obs.csv: line 1: column 'camera': must not be empty");
  EXPECT_EQ(InputErrorOf([] { ParseObservations("# only a comment\n", "obs.csv"); }), "obs.csv: no observations");
  EXPECT_EQ(InputErrorOf([] { ReadControlPoints("/nonexistent/points.csv"); }),
            "/nonexistent/points.csv: cannot open file for reading");
  // Round trip of the writers.
  const ControlPoints points = testing::PoolControlPoints();
  const ControlPoints back = ParseControlPoints(FormatControlPoints(points), "round-trip");
  ASSERT_EQ(back.point_in_world.size(), 12u);
  EXPECT_LT((back.point_in_world.at("CP09") - points.point_in_world.at("CP09")).norm(), 1e-9);
}

}  // namespace
}  // namespace swimcap::processing::calib
