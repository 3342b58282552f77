#include "common/body/mesh.h"

#include <numbers>

#include <gtest/gtest.h>

#include "common/body/humanoid.h"
#include "common/body/rotation.h"

namespace swimcap::body {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(BodyMesh, TessellatedPrimitivesAreClosedOutwardAndConvergeToTheirVolume) {
  PosedPrimitives capsule;
  capsule.capsules.push_back(
      {Eigen::Vector3d(0.1, 0.2, 0.3), Eigen::Vector3d(0.4, -0.1, 0.5), 0.07, 2});
  const double length = (capsule.capsules[0].b_in_world - capsule.capsules[0].a_in_world).norm();
  const double volume = kPi * 0.0049 * length + 4.0 / 3.0 * kPi * 0.07 * 0.07 * 0.07;
  const Mesh coarse = Tessellate(capsule, {.slices = 16, .rings = 4});
  const Mesh fine = Tessellate(capsule, {.slices = 96, .rings = 24});
  ASSERT_TRUE(fine.Check().ok());
  EXPECT_GT(coarse.SignedVolume(), 0);  // outward orientation
  EXPECT_LT(std::abs(fine.SignedVolume() / volume - 1), 0.005);
  EXPECT_LT(std::abs(fine.SignedVolume() - volume), std::abs(coarse.SignedVolume() - volume));
  // Vertices lie on the surface and normals point away from the axis.
  for (std::size_t i = 0; i < fine.vertices.size(); ++i) {
    const Eigen::Vector3d& p = fine.vertices[i];
    const Capsule& c = capsule.capsules[0];
    const Eigen::Vector3d ab = c.b_in_world - c.a_in_world;
    const double s = std::clamp((p - c.a_in_world).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    const Eigen::Vector3d axis_point = c.a_in_world + s * ab;
    EXPECT_NEAR((p - axis_point).norm(), 0.07, 1e-12);
    EXPECT_NEAR(fine.normals[i].dot((p - axis_point).normalized()), 1.0, 1e-9);
    EXPECT_EQ(fine.segments[i], 2);
  }
  // Euler characteristic of a closed sphere-like surface: V - E + F = 2 (E = 3F/2).
  const long v = static_cast<long>(coarse.vertices.size()),
             f = static_cast<long>(coarse.triangles.size());
  EXPECT_EQ(v - 3 * f / 2 + f, 2);
}

TEST(BodyMesh, EllipsoidAndBoxMeshes) {
  PosedPrimitives solid;
  solid.ellipsoids.push_back(
      {Eigen::Vector3d(1, 2, 3), ExpSO3({0.3, 0.2, -0.5}), Eigen::Vector3d(0.1, 0.2, 0.3), 5});
  const Mesh e = Tessellate(solid, {.slices = 128, .rings = 32});
  EXPECT_NEAR(e.SignedVolume() / (4.0 / 3.0 * kPi * 0.006), 1.0, 0.005);
  PosedPrimitives box;
  box.boxes.push_back(
      {Eigen::Vector3d(0, 0, 1), ExpSO3({1, 0, 0}), Eigen::Vector3d(0.1, 0.2, 0.3), 1});
  const Mesh b = Tessellate(box);
  EXPECT_NEAR(b.SignedVolume(), 0.2 * 0.4 * 0.6, 1e-12);
  EXPECT_NEAR(b.SurfaceArea(), 2 * (0.2 * 0.4 + 0.2 * 0.6 + 0.4 * 0.6), 1e-12);
  EXPECT_EQ(b.triangles.size(), 12u);
}

TEST(BodyMesh, HumanoidMeshCarriesEverySegmentLabel) {
  const BodyModel model = DefaultHumanoid();
  const BodyPose pose = ForwardKinematics(
      model, Posture::Rest(model, Rigid3{UprightFacingX(),
                                         Eigen::Vector3d(0, 0, model.standing_root_height)}));
  const Mesh mesh = BodyMesh(model, pose);
  ASSERT_TRUE(mesh.Check().ok());
  std::vector<int> count(kHumanoidSegmentCount, 0);
  for (int label : mesh.segments) ++count.at(label);
  for (int i = 0; i < kHumanoidSegmentCount; ++i) EXPECT_GT(count[i], 0) << i;
  // Every vertex of segment s is on the boundary of one of s's primitives.
  const PosedPrimitives solid = Pose(model, pose);
  std::vector<PosedPrimitives> singles;  // each primitive alone
  for (const Capsule& c : solid.capsules) singles.push_back(PosedPrimitives{{c}, {}, {}});
  for (const Ellipsoid& el : solid.ellipsoids) singles.push_back(PosedPrimitives{{}, {el}, {}});
  for (std::size_t i = 0; i < mesh.vertices.size(); i += 7) {
    bool on_boundary = false;
    for (const PosedPrimitives& single : singles) {
      const int label =
          single.capsules.empty() ? single.ellipsoids[0].segment : single.capsules[0].segment;
      on_boundary |= label == mesh.segments[i] &&
                     single.Contains(mesh.vertices[i] - 1e-6 * mesh.normals[i]) &&
                     !single.Contains(mesh.vertices[i] + 1e-6 * mesh.normals[i]);
    }
    EXPECT_TRUE(on_boundary) << "vertex " << i;
  }
  // Body volume of a 1.80 m lean adult: the mesh double-counts overlaps, so loose bounds.
  EXPECT_GT(mesh.SignedVolume(), 0.05);
  EXPECT_LT(mesh.SignedVolume(), 0.11);
}

TEST(BodyMesh, AppendShiftsIndicesAndCheckCatchesBadIndices) {
  PosedPrimitives a;
  a.capsules.push_back({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0.1, 0});
  Mesh m = Tessellate(a, {.slices = 8, .rings = 2});
  const std::size_t n = m.vertices.size();
  m.Append(Tessellate(a, {.slices = 8, .rings = 2}));
  EXPECT_EQ(m.vertices.size(), 2 * n);
  EXPECT_TRUE(m.Check().ok());
  EXPECT_EQ(m.triangles.back().maxCoeff(), static_cast<int>(2 * n - 1));
  m.triangles.push_back({0, 1, static_cast<int>(2 * n)});
  EXPECT_FALSE(m.Check().ok());
  EXPECT_NE(m.Check().error().message.find("out of range"), std::string::npos);
}

}  // namespace
}  // namespace swimcap::body
