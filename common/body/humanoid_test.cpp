#include "common/body/humanoid.h"

#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "common/body/rotation.h"

namespace swimcap::body {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

BodyPose Standing(const BodyModel& model, const Posture* posture = nullptr) {
  const Posture rest = Posture::Rest(
      model, Rigid3{UprightFacingX(), Eigen::Vector3d(0, 0, model.standing_root_height)});
  Posture p = posture ? *posture : rest;
  p.world_from_root = rest.world_from_root;
  return ForwardKinematics(model, p);
}

// Lowest and highest world z of the posed primitives (exact for capsules and ellipsoids).
std::pair<double, double> ZRange(const PosedPrimitives& solid) {
  double lo = 1e9, hi = -1e9;
  for (const Capsule& c : solid.capsules) {
    lo = std::min({lo, c.a_in_world.z() - c.radius, c.b_in_world.z() - c.radius});
    hi = std::max({hi, c.a_in_world.z() + c.radius, c.b_in_world.z() + c.radius});
  }
  for (const Ellipsoid& e : solid.ellipsoids) {
    // Extent along world z: |diag(radii) * R^T e_z|.
    const double half = e.radii.cwiseProduct(e.world_from_ellipsoid.row(2).transpose()).norm();
    lo = std::min(lo, e.centre_in_world.z() - half);
    hi = std::max(hi, e.centre_in_world.z() + half);
  }
  return {lo, hi};
}

TEST(Humanoid, HasTheFifteenSegmentsOfTheReferenceModel) {
  const BodyModel model = DefaultHumanoid();
  ASSERT_EQ(model.segments.size(), static_cast<std::size_t>(kHumanoidSegmentCount));
  const char* names[] = {"pelvis",        "torso",       "head",           "right_upper_arm",
                         "right_forearm", "right_hand",  "left_upper_arm", "left_forearm",
                         "left_hand",     "right_thigh", "right_shank",    "right_foot",
                         "left_thigh",    "left_shank",  "left_foot"};
  for (int i = 0; i < kHumanoidSegmentCount; ++i) EXPECT_EQ(model.segments[i].name, names[i]);
  EXPECT_EQ(model.root(), kPelvis);
  EXPECT_EQ(model.FindJoint("right_knee"), kRightShank);
  EXPECT_EQ(model.FindJoint("left_shoulder"), kLeftUpperArm);
  EXPECT_EQ(model.FindJoint("neck"), kHead);
  // Every segment has at least one primitive.
  std::vector<int> count(kHumanoidSegmentCount, 0);
  for (const auto& c : model.capsules) ++count.at(c.segment);
  for (const auto& e : model.ellipsoids) ++count.at(e.segment);
  for (int i = 0; i < kHumanoidSegmentCount; ++i) EXPECT_GT(count[i], 0) << names[i];
}

TEST(Humanoid, StandingPostureSpansFloorToHeight) {
  for (double height : {1.55, 1.80, 2.05}) {
    const BodyModel model = BuildHumanoid({.height = height}).value();
    const BodyPose pose = Standing(model);
    const auto [lo, hi] = ZRange(Pose(model, pose));
    EXPECT_NEAR(lo, 0.0, 1e-9) << height;     // soles on the floor
    EXPECT_NEAR(hi, height, 1e-9) << height;  // vertex of the head
    EXPECT_NEAR(LandmarkInWorld(model, pose, "head_top").z(), height, 1e-9);
  }
}

TEST(Humanoid, JointCentresFollowTheOptions) {
  const BodyModel model =
      BuildHumanoid(
          {.height = 1.80, .upper_arm_length = 0.33, .thigh_length = 0.45, .shoulder_width = 0.40})
          .value();
  const BodyPose pose = Standing(model);
  auto centre = [&](const char* joint) {
    return pose.world_from_segment.at(model.FindJoint(joint)).translation;
  };
  EXPECT_NEAR((centre("right_shoulder") - centre("right_elbow")).norm(), 0.33, 1e-12);
  EXPECT_NEAR((centre("right_hip") - centre("right_knee")).norm(), 0.45, 1e-12);
  EXPECT_NEAR((centre("right_shoulder") - centre("left_shoulder")).norm(), 0.40, 1e-12);
  // Right is -y when facing +x; the forearm hangs below the elbow.
  EXPECT_LT(centre("right_shoulder").y(), 0);
  EXPECT_GT(centre("left_hip").y(), 0);
  EXPECT_LT(centre("right_wrist").z(), centre("right_elbow").z());
  EXPECT_EQ(JointCentresInWorld(model, pose).size(), 14u);
  // Joint centres lie inside the body.
  const PosedPrimitives solid = Pose(model, pose);
  for (const JointCentre& j : JointCentresInWorld(model, pose)) {
    EXPECT_TRUE(solid.Contains(j.point_in_world)) << j.joint;
  }
  EXPECT_EQ(solid.SegmentAt(LandmarkInWorld(model, pose, "right_fingertip") +
                            Eigen::Vector3d(0, 0, 0.03)),
            kRightHand);
  EXPECT_FALSE(solid.Contains(centre("right_hip") + Eigen::Vector3d(0.4, 0, 0)));
}

TEST(Humanoid, ClinicalSignConventions) {
  const BodyModel model = DefaultHumanoid();
  const BodyPose rest = Standing(model);
  auto moved = [&](int segment, ClinicalAngles angles, const char* landmark_or_joint) {
    Posture p = Posture::Rest(model);
    p.joint_rotations[segment] = JointRotationFromClinical(model.segments[segment], angles);
    const BodyPose pose = Standing(model, &p);
    const int joint = model.FindJoint(landmark_or_joint);
    if (joint >= 0) {
      return std::pair(pose.world_from_segment[joint].translation,
                       rest.world_from_segment[joint].translation);
    }
    return std::pair(LandmarkInWorld(model, pose, landmark_or_joint),
                     LandmarkInWorld(model, rest, landmark_or_joint));
  };
  const double a = 30 * kDeg;
  // Flexion: hip and shoulder swing the limb forward (+x), knee swings the shank back.
  for (int thigh : {kRightThigh, kLeftThigh}) {
    auto [now, before] = moved(thigh, {a, 0, 0}, thigh == kRightThigh ? "right_knee" : "left_knee");
    EXPECT_GT(now.x() - before.x(), 0.2);
  }
  {
    auto [now, before] = moved(kRightShank, {a, 0, 0}, "right_ankle");
    EXPECT_LT(now.x() - before.x(), -0.2);
    auto [toe, toe_before] =
        moved(kRightFoot, {a, 0, 0}, "right_toe");  // dorsiflexion lifts the toe
    EXPECT_GT(toe.z() - toe_before.z(), 0.05);
    auto [elbow, elbow_before] = moved(kLeftUpperArm, {a, 0, 0}, "left_elbow");
    EXPECT_GT(elbow.x() - elbow_before.x(), 0.15);
    auto [head, head_before] = moved(kHead, {a, 0, 0}, "head_top");  // neck flexion: head forward
    EXPECT_GT(head.x() - head_before.x(), 0.1);
    auto [wrist, wrist_before] = moved(kRightForearm, {a, 0, 0}, "right_wrist");  // elbow flexion
    EXPECT_GT(wrist.x() - wrist_before.x(), 0.1);
  }
  // Adduction moves the limb medially: the right knee to +y (left), the left knee to -y.
  {
    auto [r, r0] = moved(kRightThigh, {0, 0.2, 0}, "right_knee");
    auto [l, l0] = moved(kLeftThigh, {0, 0.2, 0}, "left_knee");
    EXPECT_GT(r.y() - r0.y(), 0.05);
    EXPECT_LT(l.y() - l0.y(), -0.05);
  }
  // Internal rotation turns the foot's toe medially (knee straight, rotate at the hip).
  {
    auto [r, r0] = moved(kRightThigh, {0, 0, 0.5}, "right_toe");
    auto [l, l0] = moved(kLeftThigh, {0, 0, 0.5}, "left_toe");
    EXPECT_GT(r.y() - r0.y(), 0.03);
    EXPECT_LT(l.y() - l0.y(), -0.03);
  }
}

TEST(Humanoid, ClinicalAnglesRoundTripAndGroodSuntayFlexion) {
  const BodyModel model = DefaultHumanoid();
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1, 1);
  for (const Segment& segment : model.segments) {
    if (segment.parent < 0) continue;
    for (int i = 0; i < 100; ++i) {
      const ClinicalAngles in{u(rng) * 1.2, u(rng) * 1.2, u(rng) * 1.2};
      const Eigen::Matrix3d r = JointRotationFromClinical(segment, in);
      const ClinicalAngles out = ClinicalFromJointRotation(segment, r);
      EXPECT_NEAR(out.flexion, in.flexion, 1e-9) << segment.joint;
      EXPECT_NEAR(out.adduction, in.adduction, 1e-9) << segment.joint;
      EXPECT_NEAR(out.internal_rotation, in.internal_rotation, 1e-9) << segment.joint;
      // Grood & Suntay from the axes alone: e1 = parent z, e3 = child y, floating axis
      // e2 = e3 x e1; flexion is the angle about e1 from the parent's x axis to e2.
      const Eigen::Vector3d e1 = Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d e3 = r.col(1);
      const Eigen::Vector3d e2 = e3.cross(e1).normalized();
      const double gs_z = std::atan2(e2.y(), e2.x());
      EXPECT_NEAR(segment.clinical_sign[0] * gs_z, in.flexion, 1e-9) << segment.joint;
    }
  }
}

TEST(Humanoid, OptionErrorsNameTheField) {
  auto message = [](const HumanoidOptions& o) { return o.Check().error().message; };
  EXPECT_NE(message({.height = 0.3}).find("'height'"), std::string::npos);
  EXPECT_NE(message({.forearm_length = 2.0}).find("'forearm_length'"), std::string::npos);
  EXPECT_NE(message({.girth = 0.0}).find("'girth'"), std::string::npos);
  EXPECT_NE(message({.thigh_length = 0.6, .shank_length = 0.6}).find("thigh_length"),
            std::string::npos);
  EXPECT_FALSE(BuildHumanoid({.height = -1}).ok());
  EXPECT_TRUE(HumanoidOptions{}.Check().ok());
}

}  // namespace
}  // namespace swimcap::body
