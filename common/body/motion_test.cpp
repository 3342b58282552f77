#include "common/body/motion.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "common/body/rotation.h"

namespace swimcap::body {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Duration At(const Motion& motion, double fraction, std::int64_t cycle = 0) {
  return motion.period() * cycle +
         Duration(static_cast<std::int64_t>(std::llround(fraction * motion.period().count())));
}

// Largest change of any segment (translation m, rotation rad) between two poses.
std::pair<double, double> PoseChange(const BodyPose& a, const BodyPose& b) {
  double dt = 0, dr = 0;
  for (std::size_t i = 0; i < a.world_from_segment.size(); ++i) {
    dt = std::max(
        dt, (a.world_from_segment[i].translation - b.world_from_segment[i].translation).norm());
    dr = std::max(dr, RotationAngle(a.world_from_segment[i].rotation.transpose() *
                                    b.world_from_segment[i].rotation));
  }
  return {dt, dr};
}

void ExpectContinuous(const Motion& motion) {
  const std::int64_t p = motion.period().count();
  std::vector<Duration> times;
  for (std::int64_t t = -p / 3; t < 2 * p; t += 3'000'000) times.push_back(Duration(t));
  // Cycle wrap and every phase boundary neighbourhood.
  for (double f : {0.0, 0.07, 0.12, 0.16, 0.38, 0.5, 0.55, 0.62, 0.70, 0.78, 0.87, 0.88}) {
    times.push_back(At(motion, f) - Nanoseconds(500));
    times.push_back(At(motion, f, 1) - Nanoseconds(500));
  }
  double worst_t = 0, worst_r = 0;
  for (Duration t : times) {
    const auto [dt, dr] = PoseChange(motion.PoseAt(t), motion.PoseAt(t + Microseconds(1)));
    worst_t = std::max(worst_t, dt);
    worst_r = std::max(worst_r, dr);
  }
  // 1 us at body speeds (< 20 m/s, < 100 rad/s) is < 2e-5 m and < 1e-4 rad.
  EXPECT_LT(worst_t, 2e-5) << motion.name();
  EXPECT_LT(worst_r, 1e-4) << motion.name();
  EXPECT_GT(worst_t, 0) << motion.name() << " does not move at all";
}

TEST(FrontCrawl, ArmReachesThePrescribedWristPathExactly) {
  const FrontCrawlMotion swim;
  double worst = 0;
  for (std::int64_t t = 0; t < 2 * swim.period().count(); t += 5'000'000) {
    const BodyPose pose = swim.PoseAt(Duration(t));
    for (bool right : {true, false}) {
      const int hand = right ? kRightHand : kLeftHand;
      worst = std::max(worst, (pose.world_from_segment[hand].translation -
                               swim.WristTargetInWorld(Duration(t), right))
                                  .norm());
    }
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(FrontCrawl, DownsweepMovesTheHandOutwardAndDown) {
  const FrontCrawlMotion swim({.forward_speed = 0});
  const Duration start = At(swim, FrontCrawlMotion::kDownsweepStart);
  const Duration end = At(swim, FrontCrawlMotion::kInsweepStart);
  EXPECT_EQ(swim.PhaseAt(start).name, "downsweep");
  EXPECT_EQ(swim.PhaseAt(end - Nanoseconds(1)).name, "downsweep");
  EXPECT_EQ(swim.PhaseAt(end).name, "insweep");
  const Eigen::Vector3d a = swim.PoseAt(start).world_from_segment[kRightHand].translation;
  const Eigen::Vector3d b = swim.PoseAt(end).world_from_segment[kRightHand].translation;
  // Right is world -y; down is -z.
  EXPECT_NEAR(-(b.y() - a.y()), 0.40, 0.01);
  EXPECT_NEAR(-(b.z() - a.z()), 0.26, 0.01);
  // Mirrored for the left arm half a cycle later.
  const Duration left_start = start + swim.period() / 2;
  const Duration left_end = end + swim.period() / 2;
  EXPECT_EQ(swim.ArmPhaseAt(left_start, false).name, "downsweep");
  const Eigen::Vector3d c = swim.PoseAt(left_start).world_from_segment[kLeftHand].translation;
  const Eigen::Vector3d d = swim.PoseAt(left_end).world_from_segment[kLeftHand].translation;
  EXPECT_NEAR(d.y() - c.y(), 0.40, 0.01);
  EXPECT_NEAR(-(d.z() - c.z()), 0.26, 0.01);
}

TEST(FrontCrawl, PhasesComeInStrokeOrderAndTheHandLeavesTheWater) {
  const FrontCrawlMotion swim({.forward_speed = 0});
  EXPECT_GE(ToSeconds(swim.period()), 1.2);
  EXPECT_LE(ToSeconds(swim.period()), 1.6);
  std::vector<std::string> seen;
  for (int i = 0; i < 200; ++i) {
    const std::string name = swim.PhaseAt(At(swim, i / 200.0)).name;
    if (seen.empty() || seen.back() != name) seen.push_back(name);
  }
  EXPECT_EQ(seen, (std::vector<std::string>{"entry_glide", "downsweep", "insweep", "upsweep",
                                            "recovery"}));
  // Water surface is z = 0: the wrist is over the water in mid-recovery, deepest in the pull.
  EXPECT_GT(swim.PoseAt(At(swim, 0.88)).world_from_segment[kRightHand].translation.z(), 0.05);
  const double deep = swim.PoseAt(At(swim, 0.55)).world_from_segment[kRightHand].translation.z();
  EXPECT_LT(deep, -0.45);
  EXPECT_GT(deep, -0.70);
  // The hand stays within the 1.07 m width and 1.40 m depth of the reference volume
  // (centred on the swimmer's line); the elbow may leave it briefly at the catch.
  double widest = 0;
  for (int i = 0; i < 200; ++i) {
    const BodyPose pose = swim.PoseAt(At(swim, i / 200.0));
    for (const char* tip : {"right_fingertip", "left_fingertip"}) {
      const Eigen::Vector3d p = LandmarkInWorld(swim.model(), pose, tip);
      widest = std::max(widest, std::abs(p.y()));
      EXPECT_GT(p.z(), -1.40);
    }
    for (int hand : {kRightHand, kLeftHand}) {
      widest = std::max(widest, std::abs(pose.world_from_segment[hand].translation.y()));
    }
  }
  EXPECT_LT(widest, 1.07 / 2);
  EXPECT_GT(widest, 0.40);
}

TEST(FrontCrawl, TravelsAtTheSetSpeedOrHoldsStill) {
  const FrontCrawlMotion moving({.forward_speed = 0.3});
  const FrontCrawlMotion still({.forward_speed = 0});
  const Duration t = Milliseconds(2500);
  EXPECT_NEAR(moving.PoseAt(t).world_from_segment[kPelvis].translation.x() -
                  moving.PoseAt(Duration(0)).world_from_segment[kPelvis].translation.x(),
              0.75, 1e-9);
  EXPECT_NEAR(still.PoseAt(t).world_from_segment[kPelvis].translation.x(), 0.0, 1e-12);
  // The stroke itself is the same in both (relative to the pelvis).
  const Eigen::Vector3d rel_moving = moving.PoseAt(t).world_from_segment[kRightHand].translation -
                                     moving.PoseAt(t).world_from_segment[kPelvis].translation;
  const Eigen::Vector3d rel_still = still.PoseAt(t).world_from_segment[kRightHand].translation -
                                    still.PoseAt(t).world_from_segment[kPelvis].translation;
  EXPECT_LT((rel_moving - rel_still).norm(), 1e-9);
}

TEST(FrontCrawl, ElbowKneeAndAnkleStayWithinTheirLimits) {
  const FrontCrawlMotion swim;
  for (int i = 0; i < 280; ++i) {
    const Duration t = At(swim, i / 280.0);
    const Posture posture = swim.PostureAt(t);
    for (int s : {kRightForearm, kLeftForearm, kRightHand, kLeftHand, kRightShank, kLeftShank,
                  kRightFoot, kLeftFoot, kRightThigh, kLeftThigh, kHead, kTorso}) {
      EXPECT_TRUE(WithinLimits(swim.model().segments[s], posture.joint_rotations[s]))
          << swim.model().segments[s].joint << " at " << i / 280.0;
    }
    const auto angles = swim.JointAnglesAt(t);
    EXPECT_GE(angles[kRightForearm].flexion, 0);
  }
}

TEST(FrontCrawl, HandRootedTreeGivesTheSameWorldPoses) {
  // The swim-arm tracker's view: the same body hanging from the right hand.
  const FrontCrawlMotion swim;
  for (int i = 0; i < 20; ++i) {
    const Duration t = At(swim, i / 20.0);
    const BodyPose pose = swim.PoseAt(t);
    const KinematicTree from_hand =
        ToKinematicTree(swim.model(), swim.PostureAt(t)).RerootedAt(kRightHand);
    EXPECT_EQ(from_hand.parent(kRightForearm), kRightHand);
    EXPECT_EQ(from_hand.parent(kPelvis), kTorso);
    const auto world = from_hand.ForwardKinematics(pose.world_from_segment[kRightHand]);
    for (int s = 0; s < kHumanoidSegmentCount; ++s) {
      EXPECT_LT((world[s].translation - pose.world_from_segment[s].translation).norm(), 1e-12);
      EXPECT_LT((world[s].rotation - pose.world_from_segment[s].rotation).norm(), 1e-12);
    }
  }
}

TEST(FrontCrawl, IsContinuousAndPure) {
  const FrontCrawlMotion swim;
  ExpectContinuous(swim);
  const FrontCrawlMotion again;
  const auto [dt, dr] = PoseChange(swim.PoseAt(Milliseconds(777)), again.PoseAt(Milliseconds(777)));
  EXPECT_EQ(dt, 0);
  EXPECT_EQ(dr, 0);
}

TEST(Gait, SagittalAnglesHaveNormativeRanges) {
  const GaitMotion walk;
  EXPECT_NEAR(ToSeconds(walk.period()), 1.1, 1e-12);
  double knee_loading = -1e9, knee_swing = -1e9, hip_max = -1e9, hip_min = 1e9;
  double ankle_max = -1e9, ankle_min = 1e9;
  for (int i = 0; i < 1000; ++i) {
    const double u = i / 1000.0;
    const auto a = walk.JointAnglesAt(At(walk, u));
    const double knee = a[kRightShank].flexion / kDeg;
    if (u < 0.3) knee_loading = std::max(knee_loading, knee);
    if (u > 0.6) knee_swing = std::max(knee_swing, knee);
    hip_max = std::max(hip_max, a[kRightThigh].flexion / kDeg);
    hip_min = std::min(hip_min, a[kRightThigh].flexion / kDeg);
    ankle_max = std::max(ankle_max, a[kRightFoot].flexion / kDeg);
    ankle_min = std::min(ankle_min, a[kRightFoot].flexion / kDeg);
  }
  const double knee_strike = walk.JointAnglesAt(Duration(0))[kRightShank].flexion / kDeg;
  EXPECT_GE(knee_strike, 0);
  EXPECT_LE(knee_strike, 5);
  EXPECT_GE(knee_loading, 15);
  EXPECT_LE(knee_loading, 20.5);
  EXPECT_GE(knee_swing, 57);
  EXPECT_LE(knee_swing, 66);
  EXPECT_NEAR(hip_max, 32, 3);
  EXPECT_NEAR(hip_min, -10, 2);
  EXPECT_NEAR(ankle_max, 10, 2);
  EXPECT_NEAR(ankle_min, -15, 2);
  // The left leg is the right leg half a cycle later.
  const double left = walk.JointAnglesAt(At(walk, 0.5))[kLeftShank].flexion;
  EXPECT_NEAR(left, walk.JointAnglesAt(Duration(0))[kRightShank].flexion, 1e-12);
}

TEST(Gait, GroodSuntayOfThePostureRecoversTheGeneratingAngles) {
  const GaitMotion walk;
  for (int i = 0; i < 110; ++i) {
    const Duration t = At(walk, i / 110.0);
    const Posture posture = walk.PostureAt(t);
    const BodyPose pose = walk.PoseAt(t);
    const auto truth = walk.JointAnglesAt(t);
    for (int s = 1; s < kHumanoidSegmentCount; ++s) {
      const Segment& segment = walk.model().segments[s];
      EXPECT_TRUE(WithinLimits(segment, posture.joint_rotations[s])) << segment.joint;
      // Joint coordinate system from the two world segment poses only.
      const Eigen::Matrix3d& proximal = pose.world_from_segment[segment.parent].rotation;
      const Eigen::Matrix3d& distal = pose.world_from_segment[s].rotation;
      const Eigen::Vector3d e1 = proximal.col(2);  // flexion axis, fixed in the proximal segment
      const Eigen::Vector3d e3 = distal.col(1);    // long axis, fixed in the distal segment
      const Eigen::Vector3d e2 = e3.cross(e1).normalized();  // floating axis
      const double flexion = std::atan2(e2.dot(proximal.col(1)), e2.dot(proximal.col(0)));
      EXPECT_NEAR(segment.clinical_sign[0] * flexion, truth[s].flexion, 1e-9) << segment.joint;
      EXPECT_NEAR(segment.clinical_sign[1] * std::asin(std::clamp(e3.dot(e1), -1.0, 1.0)),
                  truth[s].adduction, 1e-9)
          << segment.joint;
    }
  }
}

TEST(Gait, FeetTouchTheFloorAndTheStanceFootBarelySlides) {
  const GaitMotion walk;
  EXPECT_GT(walk.speed(), 1.0);
  EXPECT_LT(walk.speed(), 1.7);
  for (int i = 0; i < 220; ++i) {
    const BodyPose pose = walk.PoseAt(At(walk, i / 220.0));
    const PosedPrimitives solid = Pose(walk.model(), pose);
    double lowest = 1e9;
    for (const Capsule& c : solid.capsules) {
      lowest = std::min({lowest, c.a_in_world.z() - c.radius, c.b_in_world.z() - c.radius});
    }
    EXPECT_NEAR(lowest, 0.0, 1e-9);
  }
  // Mid-stance of the right leg: the ankle moves far less than the pelvis.
  const Duration a = At(walk, 0.15), b = At(walk, 0.40);
  const double ankle = walk.PoseAt(b).world_from_segment[kRightFoot].translation.x() -
                       walk.PoseAt(a).world_from_segment[kRightFoot].translation.x();
  const double pelvis = walk.PoseAt(b).world_from_segment[kPelvis].translation.x() -
                        walk.PoseAt(a).world_from_segment[kPelvis].translation.x();
  EXPECT_LT(std::abs(ankle), 0.2 * pelvis) << "ankle " << ankle << " pelvis " << pelvis;
  EXPECT_EQ(walk.PhaseAt(At(walk, 0.2)).name, "mid_stance");
  EXPECT_EQ(walk.PhaseAt(At(walk, 0.8)).name, "mid_swing");
  EXPECT_EQ(walk.PhaseAt(At(walk, 0.8, -2)).cycle, -2);
}

TEST(Gait, IsContinuous) {
  ExpectContinuous(GaitMotion());
}

TEST(Motion, FactoryAndOptionErrors) {
  auto crawl = MakeMotion("front_crawl");
  ASSERT_TRUE(crawl.ok());
  EXPECT_EQ((*crawl)->name(), "front_crawl");
  auto unknown = MakeMotion("butterfly");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().message.find("butterfly"), std::string::npos);
  EXPECT_FALSE(MakeMotion("gait", {.height = 9}).ok());
  EXPECT_NE(FrontCrawlOptions{.kicks_per_cycle = 5}.Check().error().message.find("kicks_per_cycle"),
            std::string::npos);
  EXPECT_NE(GaitOptions{.period = Milliseconds(100)}.Check().error().message.find("period"),
            std::string::npos);
  EXPECT_THROW(FrontCrawlMotion({.torso_roll_deg = 90}), ErrorException);
  const MotionPhase p = CyclePosition(Nanoseconds(-1), Nanoseconds(10));
  EXPECT_EQ(p.cycle, -1);
  EXPECT_NEAR(p.cycle_fraction, 0.9, 1e-12);
}

}  // namespace
}  // namespace swimcap::body
