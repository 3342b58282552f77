#include "processing/calib/underwater.h"

#include <cstdio>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "processing/calib/synthetic_rig_for_test.h"
#include "processing/calib/underwater_calibration.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::calib {
namespace {

Intrinsics NoDistortion() {
  Intrinsics in = testing::PalWideLens();
  in.k1 = in.k2 = in.k3 = in.p1 = in.p2 = 0;
  return in;
}

TEST(CalibUnderwater, RayTracerRoundTripsAndObeysSnell) {
  FlatPort port;
  port.port_distance_m = 0.03;
  port.glass_thickness_m = 0.012;
  const FlatPortCamera camera(
      testing::PalWideLens(), port,
      sim::LookAtCamera("uw", testing::PalWideLens(), {0.5, -2.5, -0.7}, testing::PoolVolume().center()).cam_from_world);
  for (double u = 0; u < 720; u += 89.5) {
    for (double v = 0; v < 576; v += 71.75) {
      const auto ray = camera.BackProject({u, v});
      ASSERT_TRUE(ray.has_value());
      for (const double distance : {0.5, 2.0, 5.0}) {
        const auto pixel = camera.Project(ray->origin_in_world + distance * ray->direction_in_world);
        ASSERT_TRUE(pixel.has_value());
        EXPECT_LT((*pixel - Eigen::Vector2d(u, v)).norm(), 1e-6) << u << "," << v << " at " << distance;
      }
      // Snell at the outer surface: n_w sin(theta_w) equals n_a sin(theta_a) of the in-air ray.
      const auto in_cam = camera.BackProjectInCamera({u, v});
      const Eigen::Vector3d d = in_cam->direction_in_world;
      const double sin_w = std::hypot(d.x(), d.y());
      const auto normalized = UndistortChecked(camera.air(), {(u - camera.air().cx) / camera.air().fx,
                                                              (v - camera.air().cy) / camera.air().fy});
      const double sin_a = normalized->norm() / std::sqrt(1 + normalized->squaredNorm());
      EXPECT_NEAR(port.water_index * sin_w, port.air_index * sin_a, 1e-12);
    }
  }
  // Points inside the housing cannot be imaged.
  EXPECT_FALSE(camera.ProjectInCamera({0, 0, 0.035}).has_value());
}

TEST(CalibUnderwater, ThinPortAtTheCentreMatchesTheClosedForm) {
  // d = t = 0: r_air = n r_w / sqrt(1 - (n^2 - 1) r_w^2) exactly.
  FlatPort port;
  port.port_distance_m = 0;
  port.glass_thickness_m = 0;
  const Intrinsics air = NoDistortion();
  const FlatPortCamera camera(air, port, Rigid3{});
  const double n = port.water_index;
  for (const double r_w : {0.05, 0.2, 0.35}) {
    const auto pixel = camera.ProjectInCamera({r_w * 2.0, 0, 2.0});
    const double r_air = n * r_w / std::sqrt(1 - (n * n - 1) * r_w * r_w);
    EXPECT_NEAR(pixel->x(), air.cx + air.fx * r_air, 1e-9);
  }
  // The fitted model recovers f_w = n f_a and the induced k1 = (n^2 - 1) / 2 (series of
  // the closed form), with a fit residual far below a pixel.
  const FlatPortFit fit = FitFlatPort(air, port, {});
  std::printf("thin port fit: fx %.2f (n fx %.2f) k1 %.4f ((n^2-1)/2 = %.4f) k2 %.4f rms %.4f px max %.4f px\n",
              fit.intrinsics.fx, n * air.fx, fit.intrinsics.k1, (n * n - 1) / 2, fit.intrinsics.k2, fit.rms_px,
              fit.max_px);
  EXPECT_NEAR(fit.intrinsics.fx, n * air.fx, 0.002 * n * air.fx);
  EXPECT_NEAR(fit.intrinsics.k1, (n * n - 1) / 2, 0.03);
  EXPECT_LT(fit.max_px, 0.2);
  EXPECT_DOUBLE_EQ(fit.virtual_centre_z, 0);
  // Lavest's model (a) on the same camera: focal right, no induced distortion.
  const Intrinsics a = LavestUnderwater(air);
  EXPECT_DOUBLE_EQ(a.fx, n * air.fx);
  EXPECT_DOUBLE_EQ(a.k1, 0);
}

TEST(CalibUnderwater, LavestScalingFormula) {
  const Intrinsics air = testing::PalWideLens();
  const Intrinsics w = LavestUnderwater(air, 1.333, 1.0);
  EXPECT_DOUBLE_EQ(w.fx, air.fx * 1.333);
  EXPECT_DOUBLE_EQ(w.fy, air.fy * 1.333);
  EXPECT_DOUBLE_EQ(w.cx, air.cx);
  EXPECT_DOUBLE_EQ(w.k1, air.k1 * 1.333 * 1.333);
  EXPECT_NEAR(w.k2, air.k2 * std::pow(1.333, 4), 1e-15);
  EXPECT_DOUBLE_EQ(w.p1, air.p1 * 1.333);
  // Paraxially (tiny radius) both map a point to the same pixel as the exact tracer.
  FlatPort port;
  port.port_distance_m = port.glass_thickness_m = 0;
  CameraModel lavest;
  lavest.intrinsics = w;
  const auto exact = FlatPortCamera(air, port, Rigid3{}).ProjectInCamera({0.002, 0.001, 2.0});
  EXPECT_LT((*lavest.Project({0.002, 0.001, 2.0}) - *exact).norm(), 1e-3);
}

struct PoolComparison {
  std::vector<ModelReport> reports;
  UnderwaterResult result;
};

PoolComparison RunPool(double sigma_px) {
  const Rig truth = testing::PoolRigInAir();
  UnderwaterOptions options;
  options.port.port_distance_m = 0.03;
  options.port.glass_thickness_m = 0.012;
  options.fit.depth_min_m = 1.5;
  options.fit.depth_max_m = 4.5;
  const ControlPoints points = testing::PoolControlPoints();
  // Ground truth observations: the exact Snell ray tracer through the real port.
  const Observations observations = testing::Observe(
      truth, points,
      [&](const CameraModel& c, const Eigen::Vector3d& p) {
        return FlatPortCamera(c.intrinsics, options.port, c.cam_from_world).Project(p);
      },
      sigma_px, 17);
  std::map<std::string, int> seen;  // behind the port the views narrow: not every corner is seen
  for (const Observation& o : observations.rows) ++seen[o.camera];
  EXPECT_EQ(seen.size(), 6u);
  for (const auto& [camera, n] : seen) EXPECT_GE(n, 8) << camera;
  PoolComparison out;
  out.result = CalibrateUnderwater(truth, "pool", options, &points, &observations);
  out.reports = out.result.reports;
  return out;
}

TEST(CalibUnderwater, FlatPortModelBeatsLavestOnRefractedControlPoints) {
  for (const double sigma : {0.0, 0.5}) {
    const PoolComparison c = RunPool(sigma);
    ASSERT_EQ(c.reports.size(), 3u);
    std::printf("pool, 6 cameras behind a flat port (d 30 mm, glass 12 mm), 12 control points, noise %.1f px:\n%s",
                sigma, FormatModelComparison(c.reports).c_str());
    const ReconstructionSummary lavest = Summarize(c.reports[0].reconstruction);
    const ReconstructionSummary flatport = Summarize(c.reports[1].reconstruction);
    const ReconstructionSummary raytrace = Summarize(c.reports[2].reconstruction);
    EXPECT_EQ(lavest.points, 12);
    EXPECT_LT(flatport.rms_3d_mm, 0.5 * lavest.rms_3d_mm) << "model (b) should at least halve model (a)'s error";
    EXPECT_LT(flatport.max_3d_mm, lavest.max_3d_mm);
    if (sigma == 0) {
      EXPECT_LT(raytrace.max_3d_mm, 0.01) << "the exact model on exact data";
      EXPECT_LT(flatport.rms_3d_mm, 1.5);
      EXPECT_GT(lavest.rms_3d_mm, 2.0) << "model (a) ignores refraction-induced distortion";
    } else {
      EXPECT_LT(raytrace.rms_3d_mm, 3.0);
    }
  }
}

TEST(CalibUnderwater, OptionsAreChecked) {
  FlatPort port;
  port.glass_index = 0.9;
  EXPECT_THROW(port.Check(), OptionsError);
  FlatPortFitOptions fit;
  fit.depth_min_m = 3;
  fit.depth_max_m = 2;
  EXPECT_THROW(fit.Check(), OptionsError);
}

}  // namespace
}  // namespace swimcap::processing::calib
