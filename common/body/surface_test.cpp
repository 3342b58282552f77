#include "common/body/surface.h"

#include <numbers>

#include <gtest/gtest.h>

#include "common/body/humanoid.h"
#include "common/body/rotation.h"

namespace swimcap::body {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(BodySurface, CapsuleSamplesAreOnTheSurfaceAndUniformByArea) {
  PosedPrimitives solid;
  solid.capsules.push_back({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.4, 0, 0), 0.05, 6});
  const auto samples = SampleSurface(solid, {.points_per_square_metre = 200000});
  const double area = 2 * kPi * 0.05 * 0.4 + 4 * kPi * 0.0025;
  EXPECT_EQ(samples.size(), static_cast<std::size_t>(std::llround(area * 200000)));
  int on_cylinder = 0, first_half = 0, upper = 0;
  for (const SurfaceSample& s : samples) {
    const double x = std::clamp(s.point_in_world.x(), 0.0, 0.4);
    const Eigen::Vector3d axis(x, 0, 0);
    EXPECT_NEAR((s.point_in_world - axis).norm(), 0.05, 1e-12);
    EXPECT_NEAR(s.normal_in_world.dot((s.point_in_world - axis).normalized()), 1.0, 1e-9);
    EXPECT_EQ(s.segment, 6);
    on_cylinder += (s.point_in_world.x() > 0 && s.point_in_world.x() < 0.4) ? 1 : 0;
    first_half += (s.point_in_world.x() > 0 && s.point_in_world.x() < 0.2) ? 1 : 0;
    upper += s.point_in_world.z() > 0 ? 1 : 0;
  }
  const double n = static_cast<double>(samples.size());
  EXPECT_NEAR(on_cylinder / n, 2 * kPi * 0.05 * 0.4 / area, 0.01);  // 0.8 of the area
  EXPECT_NEAR(first_half / static_cast<double>(on_cylinder), 0.5, 0.015);
  EXPECT_NEAR(upper / n, 0.5, 0.015);
}

TEST(BodySurface, EllipsoidSamplingIsUniformByArea) {
  // A flat ellipsoid: naive sphere mapping would crowd the rim; uniform-by-area puts
  // the same share of points on each half of the long axis and matches the band area.
  PosedPrimitives solid;
  solid.ellipsoids.push_back(
      {Eigen::Vector3d(1, 0, 0), ExpSO3({0.2, 0.4, 0.1}), Eigen::Vector3d(0.3, 0.1, 0.02), 1});
  const auto samples = SampleSurface(solid, {.points_per_square_metre = 400000, .seed = 5});
  const Eigen::Matrix3d& r = solid.ellipsoids[0].world_from_ellipsoid;
  int central = 0;
  for (const SurfaceSample& s : samples) {
    const Eigen::Vector3d local = r.transpose() * (s.point_in_world - Eigen::Vector3d(1, 0, 0));
    EXPECT_NEAR(local.cwiseQuotient(solid.ellipsoids[0].radii).norm(), 1.0, 1e-9);
    central += std::abs(local.x()) < 0.15 ? 1 : 0;
  }
  // For a thin ellipsoid (c << a, b) the area is ~2 x the ellipse area, and the band
  // |x| < a/2 holds (2/pi)(asin(1/2) + (1/2)sqrt(3/4)) = 0.609 of it.
  EXPECT_NEAR(central / static_cast<double>(samples.size()), 0.609, 0.02);
}

TEST(BodySurface, OuterSurfaceOnlyDropsBuriedSamples) {
  PosedPrimitives solid;
  solid.capsules.push_back({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.3, 0, 0), 0.05, 0});
  solid.ellipsoids.push_back(
      {Eigen::Vector3d(0, 0, 0), Eigen::Matrix3d::Identity(), Eigen::Vector3d::Constant(0.1), 1});
  const auto all = SampleSurface(solid, {.outer_surface_only = false});
  const auto outer = SampleSurface(solid);
  EXPECT_LT(outer.size(), all.size());
  for (const SurfaceSample& s : outer) {
    // Just outside the sample the point is free; just inside, it is in the body.
    EXPECT_FALSE(solid.Contains(s.point_in_world + 1e-6 * s.normal_in_world));
    EXPECT_TRUE(solid.Contains(s.point_in_world - 1e-6 * s.normal_in_world));
  }
  // Same seed, same points.
  const auto again = SampleSurface(solid);
  ASSERT_EQ(again.size(), outer.size());
  EXPECT_EQ(again[10].point_in_world, outer[10].point_in_world);
}

TEST(BodySurface, HumanoidSurfaceHasEverySegmentAndAPlausibleArea) {
  const BodyModel model = DefaultHumanoid();
  const BodyPose pose = ForwardKinematics(model, Posture::Rest(model));
  const PosedPrimitives solid = Pose(model, pose);
  const double density = 2000;
  const auto samples = SampleSurface(solid, {.points_per_square_metre = density});
  std::vector<int> count(kHumanoidSegmentCount, 0);
  for (const SurfaceSample& s : samples) ++count.at(s.segment);
  for (int i = 0; i < kHumanoidSegmentCount; ++i) EXPECT_GT(count[i], 10) << model.segments[i].name;
  // Outer surface area estimate; an adult of 1.80 m and ~70 kg has ~1.9 m^2 (DuBois).
  const double area = samples.size() / density;
  EXPECT_GT(area, 1.4);
  EXPECT_LT(area, 2.2);
}

}  // namespace
}  // namespace swimcap::body
