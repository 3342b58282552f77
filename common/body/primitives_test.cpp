#include "common/body/primitives.h"

#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "common/body/rotation.h"

namespace swimcap::body {
namespace {

constexpr double kPi = std::numbers::pi;

// Monte Carlo volume of the solid inside `box`: fraction of uniform samples inside.
double MonteCarloVolume(const PosedPrimitives& solid, const Eigen::AlignedBox3d& box, int n,
                        std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const Eigen::Vector3d size = box.sizes();
  int inside = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p =
        box.min() + Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(size);
    inside += solid.Contains(p) ? 1 : 0;
  }
  return box.volume() * inside / n;
}

TEST(BodyPrimitives, ObliqueCapsuleVolumeWithinOnePercent) {
  PosedPrimitives solid;
  const Eigen::Vector3d a(0.1, -0.2, 0.3);
  const Eigen::Vector3d b = a + 0.3 * Eigen::Vector3d(1, 1, 0.5).normalized();
  const double r = 0.06;
  solid.capsules.push_back({a, b, r, 3});
  Eigen::AlignedBox3d box(a.cwiseMin(b) - Eigen::Vector3d::Constant(r),
                          a.cwiseMax(b) + Eigen::Vector3d::Constant(r));
  const double analytic = kPi * r * r * 0.3 + 4.0 / 3.0 * kPi * r * r * r;
  const double estimate = MonteCarloVolume(solid, box, 400000, 1);
  // Standard error here is ~0.3%, so 1% is a > 3 sigma bound on a correct Contains().
  EXPECT_NEAR(estimate / analytic, 1.0, 0.01) << estimate << " vs " << analytic;
}

TEST(BodyPrimitives, DegenerateCapsuleIsASphere) {
  PosedPrimitives solid;
  solid.capsules.push_back({Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, 1, 1), 0.1, 0});
  const double estimate = MonteCarloVolume(
      solid, Eigen::AlignedBox3d(Eigen::Vector3d::Constant(0.9), Eigen::Vector3d::Constant(1.1)),
      200000, 2);
  EXPECT_NEAR(estimate / (4.0 / 3.0 * kPi * 1e-3), 1.0, 0.01);
}

TEST(BodyPrimitives, RotatedEllipsoidAndBoxVolumes) {
  PosedPrimitives ellipsoid;
  const Eigen::Matrix3d rotation = ExpSO3({0.4, -0.7, 1.1});
  ellipsoid.ellipsoids.push_back(
      {Eigen::Vector3d(0.5, 0, 0), rotation, Eigen::Vector3d(0.1, 0.2, 0.05), 2});
  const Eigen::AlignedBox3d around(Eigen::Vector3d(0.3, -0.2, -0.2),
                                   Eigen::Vector3d(0.7, 0.2, 0.2));
  EXPECT_NEAR(MonteCarloVolume(ellipsoid, around, 600000, 3) / (4.0 / 3.0 * kPi * 0.1 * 0.2 * 0.05),
              1.0, 0.02);

  PosedPrimitives box;
  box.boxes.push_back({Eigen::Vector3d(0.5, 0, 0), rotation, Eigen::Vector3d(0.05, 0.1, 0.08), 1});
  EXPECT_NEAR(MonteCarloVolume(box, around, 400000, 4) / (0.1 * 0.2 * 0.16), 1.0, 0.015);
}

TEST(BodyPrimitives, ContainsIsExactAtTheBoundary) {
  PosedPrimitives solid;
  solid.capsules.push_back({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), 0.5, 0});
  EXPECT_TRUE(solid.Contains({0.5, 0.5 - 1e-12, 0}));
  EXPECT_FALSE(solid.Contains({0.5, 0.5 + 1e-12, 0}));
  EXPECT_TRUE(solid.Contains({1.5 - 1e-12, 0, 0}));  // end cap
  EXPECT_FALSE(solid.Contains({1.5 + 1e-12, 0, 0}));
  EXPECT_FALSE(solid.Contains({1.4, 0.4, 0}));  // outside the cap's corner
  solid.ellipsoids.push_back(
      {Eigen::Vector3d(3, 0, 0), Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.1, 0.2, 0.3), 1});
  EXPECT_TRUE(solid.Contains({3, 0, 0.3 - 1e-12}));
  EXPECT_FALSE(solid.Contains({3, 0, 0.3 + 1e-12}));
  EXPECT_FALSE(solid.Contains({3.08, 0.15, 0}));  // inside the bounding box, outside the ellipsoid
}

TEST(BodyPrimitives, SegmentAtReportsTheFirstContainingPrimitive) {
  PosedPrimitives solid;
  solid.capsules.push_back({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), 0.1, 4});
  solid.capsules.push_back({Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 1, 0), 0.1, 5});
  solid.ellipsoids.push_back(
      {Eigen::Vector3d(0, 0, 0), Eigen::Matrix3d::Identity(), Eigen::Vector3d::Constant(0.2), 7});
  solid.boxes.push_back(
      {Eigen::Vector3d(5, 5, 5), Eigen::Matrix3d::Identity(), Eigen::Vector3d::Constant(0.1), -1});
  EXPECT_EQ(solid.SegmentAt({0.5, 0, 0}), 4);
  EXPECT_EQ(solid.SegmentAt({1, 0.5, 0}), 5);
  EXPECT_EQ(solid.SegmentAt({1, 0, 0}), 4);      // both capsules: the first wins
  EXPECT_EQ(solid.SegmentAt({-0.15, 0, 0}), 7);  // only the ellipsoid
  EXPECT_EQ(solid.SegmentAt({5, 5, 5}), -1);     // scene object without a segment
  EXPECT_TRUE(solid.Contains({5, 5, 5}));
  EXPECT_EQ(solid.SegmentAt({3, 3, 3}), -1);
  EXPECT_FALSE(solid.Contains({3, 3, 3}));
}

}  // namespace
}  // namespace swimcap::body
