#include "common/body/kinematic_tree.h"

#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "common/body/rotation.h"

namespace swimcap::body {
namespace {

constexpr double kPi = std::numbers::pi;

void ExpectSamePose(const Rigid3& a, const Rigid3& b, double tolerance, const std::string& what) {
  EXPECT_LT((a.rotation - b.rotation).norm(), tolerance) << what;
  EXPECT_LT((a.translation - b.translation).norm(), tolerance) << what;
}

TEST(KinematicTree, ThreeSegmentChainMatchesHandComputedPoses) {
  // root at the origin; each link: 1 m along the parent's x, then 90 deg about z.
  KinematicTree tree;
  const Rigid3 link{RotationZ(kPi / 2), Eigen::Vector3d(1, 0, 0)};
  const int root = tree.AddSegment("root", -1, Rigid3{});
  const int s1 = tree.AddSegment("s1", root, link);
  const int s2 = tree.AddSegment("s2", s1, link);
  const auto world = tree.ForwardKinematics(Rigid3{});
  // By hand: s1 at (1,0,0) rotated 90 deg; s2 at (1,0,0) + Rz(90)(1,0,0) = (1,1,0),
  // rotated 180 deg. Point (1,0,0) of s2 lands at (1,1,0) + Rz(180)(1,0,0) = (0,1,0).
  EXPECT_LT((world[s1].translation - Eigen::Vector3d(1, 0, 0)).norm(), 1e-15);
  EXPECT_LT((world[s2].translation - Eigen::Vector3d(1, 1, 0)).norm(), 1e-15);
  EXPECT_LT((world[s2].rotation - RotationZ(kPi)).norm(), 1e-15);
  EXPECT_LT((world[s2] * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-15);
  // A root pose moves everything rigidly: shift by (0,0,2) and turn 90 deg about x.
  const Rigid3 world_from_root{RotationX(kPi / 2), Eigen::Vector3d(0, 0, 2)};
  const auto moved = tree.ForwardKinematics(world_from_root);
  // Rx(90) maps (1,1,0) to (1,0,1); plus (0,0,2) -> (1,0,3).
  EXPECT_LT((moved[s2].translation - Eigen::Vector3d(1, 0, 3)).norm(), 1e-15);
}

TEST(KinematicTree, RerootedChainGivesIdenticalWorldPoses) {
  KinematicTree tree;
  tree.AddSegment("root", -1, Rigid3{});
  tree.AddSegment("s1", 0, Rigid3{ExpSO3({0.1, 0.2, 0.3}), Eigen::Vector3d(0.3, 0, 0)});
  tree.AddSegment("s2", 1, Rigid3{ExpSO3({-0.4, 0.5, 0.1}), Eigen::Vector3d(0, 0.25, 0.1)});
  const Rigid3 world_from_root{ExpSO3({0.3, -0.2, 1.0}), Eigen::Vector3d(1, 2, 3)};
  const auto world = tree.ForwardKinematics(world_from_root);
  const KinematicTree at_end = tree.RerootedAt(2);
  EXPECT_EQ(at_end.root(), 2);
  EXPECT_EQ(at_end.parent(1), 2);
  EXPECT_EQ(at_end.parent(0), 1);
  EXPECT_EQ(at_end.TopologicalOrder(), (std::vector<int>{2, 1, 0}));
  const auto again = at_end.ForwardKinematics(world[2]);
  for (int i = 0; i < 3; ++i) ExpectSamePose(world[i], again[i], 1e-12, tree.name(i));
}

TEST(KinematicTree, RerootingABranchedTreeAtALeafKeepsEveryPose) {
  // pelvis -> torso -> {head, arm -> forearm -> hand}, pelvis -> {thigh -> shank}
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  auto random_link = [&] {
    return ToRigid(
        {Eigen::Vector3d(u(rng), u(rng), u(rng)), Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.3});
  };
  KinematicTree tree;
  const int pelvis = tree.AddSegment("pelvis", -1, Rigid3{});
  const int torso = tree.AddSegment("torso", pelvis, random_link());
  tree.AddSegment("head", torso, random_link());
  const int arm = tree.AddSegment("arm", torso, random_link());
  const int forearm = tree.AddSegment("forearm", arm, random_link());
  const int hand = tree.AddSegment("hand", forearm, random_link());
  const int thigh = tree.AddSegment("thigh", pelvis, random_link());
  tree.AddSegment("shank", thigh, random_link());
  const Rigid3 world_from_pelvis = random_link();
  const auto world = tree.ForwardKinematics(world_from_pelvis);
  const KinematicTree hand_root = tree.RerootedAt(hand);
  EXPECT_EQ(hand_root.root(), hand);
  EXPECT_EQ(hand_root.parent(forearm), hand);
  EXPECT_EQ(hand_root.parent(torso), arm);
  EXPECT_EQ(hand_root.parent(pelvis), torso);
  EXPECT_EQ(hand_root.parent(thigh), pelvis);  // off the path: unchanged
  EXPECT_EQ(hand_root.TopologicalOrder().size(), 8u);
  const auto from_hand = hand_root.ForwardKinematics(world[hand]);
  for (int i = 0; i < tree.size(); ++i) ExpectSamePose(world[i], from_hand[i], 1e-12, tree.name(i));
  // Re-rooting back at the pelvis restores the original links.
  const KinematicTree back = hand_root.RerootedAt(pelvis);
  for (int i = 0; i < tree.size(); ++i) {
    EXPECT_EQ(back.parent(i), tree.parent(i));
    if (i != pelvis)
      ExpectSamePose(back.parent_from_segment(i), tree.parent_from_segment(i), 1e-12, tree.name(i));
  }
}

TEST(KinematicTree, LinkParametersRoundTrip) {
  const LinkParameters p{Eigen::Vector3d(0.3, -1.2, 0.5), Eigen::Vector3d(0.1, 0.2, 0.3)};
  const LinkParameters q = ToLinkParameters(ToRigid(p));
  EXPECT_LT((p.rotation_vector - q.rotation_vector).norm(), 1e-12);
  EXPECT_LT((p.translation - q.translation).norm(), 1e-15);
}

TEST(KinematicTree, RejectsSecondRootAndUnknownParent) {
  KinematicTree tree;
  tree.AddSegment("a", -1, Rigid3{});
  EXPECT_THROW(tree.AddSegment("b", -1, Rigid3{}), std::invalid_argument);
  EXPECT_THROW(tree.AddSegment("c", 5, Rigid3{}), std::invalid_argument);
  EXPECT_EQ(tree.Find("a"), 0);
  EXPECT_EQ(tree.Find("zz"), -1);
}

}  // namespace
}  // namespace swimcap::body
