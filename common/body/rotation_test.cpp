#include "common/body/rotation.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

namespace swimcap::body {
namespace {

constexpr double kPi = std::numbers::pi;

Eigen::Matrix3d Reference(const Eigen::Vector3d& v) {
  const double angle = v.norm();
  if (angle == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, v / angle).toRotationMatrix();
}

TEST(BodyRotation, ExpMatchesAngleAxisAndIsOrthonormal) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 1000; ++i) {
    Eigen::Vector3d v(u(rng), u(rng), u(rng));
    v *= 3.0;
    const Eigen::Matrix3d r = ExpSO3(v);
    EXPECT_LT((r - Reference(v)).norm(), 1e-12);
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  }
}

TEST(BodyRotation, LogExpRoundTripIncludingNearZeroAndNearPi) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  const double angles[] = {0.0, 1e-14, 1e-10, 1e-7,       1e-5,       1e-3,       0.3,
                           1.0, 2.0,   3.0,   kPi - 1e-2, kPi - 1e-4, kPi - 1e-6, kPi - 1e-8};
  for (double angle : angles) {
    for (int i = 0; i < 50; ++i) {
      const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
      const Eigen::Vector3d v = angle * axis;
      const Eigen::Vector3d back = LogSO3(ExpSO3(v));
      // Absolute error in the rotation vector: exp/log are well conditioned except the
      // axis of an almost-pi rotation, which is only as good as the symmetric part.
      const double tolerance = angle > kPi - 1e-5 ? 1e-6 : 1e-10;
      EXPECT_LT((back - v).norm(), tolerance) << "angle " << angle;
      EXPECT_LT((ExpSO3(back) - ExpSO3(v)).norm(), 1e-10) << "angle " << angle;
    }
  }
}

TEST(BodyRotation, LogAtExactlyPiGivesAnEquivalentVector) {
  for (const Eigen::Vector3d& axis :
       {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1),
        Eigen::Vector3d(1, 2, -3).normalized()}) {
    const Eigen::Matrix3d r = Reference(kPi * axis);
    const Eigen::Vector3d v = LogSO3(r);
    EXPECT_NEAR(v.norm(), kPi, 1e-12);
    EXPECT_LT((ExpSO3(v) - r).norm(), 1e-12);
    EXPECT_NEAR(std::abs(v.normalized().dot(axis)), 1.0, 1e-12);
  }
}

TEST(BodyRotation, CardanZxyRoundTripAndAxisOrder) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 1000; ++i) {
    const CardanZxy a{u(rng) * 3.1, u(rng) * 1.5, u(rng) * 3.1};
    const CardanZxy b = ToCardanZxy(FromCardanZxy(a));
    EXPECT_NEAR(a.z, b.z, 1e-9);
    EXPECT_NEAR(a.x, b.x, 1e-9);
    EXPECT_NEAR(a.y, b.y, 1e-9);
  }
  // A pure rotation about z is reported as z only, and the order is Z then X then Y.
  const CardanZxy only_z = ToCardanZxy(RotationZ(0.4));
  EXPECT_NEAR(only_z.z, 0.4, 1e-12);
  EXPECT_NEAR(only_z.x, 0.0, 1e-12);
  EXPECT_NEAR(only_z.y, 0.0, 1e-12);
  const Eigen::Matrix3d composed = RotationZ(0.2) * RotationX(0.3) * RotationY(0.4);
  EXPECT_LT((FromCardanZxy({0.2, 0.3, 0.4}) - composed).norm(), 1e-14);
  // Gimbal lock still reproduces the rotation.
  const Eigen::Matrix3d locked = FromCardanZxy({0.5, kPi / 2, 0.2});
  EXPECT_LT((FromCardanZxy(ToCardanZxy(locked)) - locked).norm(), 1e-9);
}

TEST(BodyRotation, RotationAngleIsGeodesic) {
  EXPECT_NEAR(RotationAngle(RotationX(0.7) * RotationX(0.2)), 0.9, 1e-12);
  EXPECT_NEAR(RotationAngle(Eigen::Matrix3d::Identity()), 0.0, 1e-15);
  EXPECT_NEAR(RotationAngle(RotationY(kPi)), kPi, 1e-12);
  EXPECT_NEAR(RotationAngle(ExpSO3({1e-9, 0, 0})), 1e-9, 1e-18);
}

}  // namespace
}  // namespace swimcap::body
