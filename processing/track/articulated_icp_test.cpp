#include "processing/track/articulated_icp.h"

#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "common/body/humanoid.h"
#include "common/body/motion.h"
#include "common/body/rotation.h"
#include "common/body/surface.h"
#include "processing/io/input_error.h"
#include "processing/track/icp_test_support.h"

namespace swimcap::track {
namespace {

using body::BodyPose;
using body::Posture;
using testing::kArmJoints;
using testing::MaxJointError;
using testing::Perturb;
using testing::SampleData;
using testing::SwimArmScene;

// A sparser model surface (2000 points/m^2, ~2.2 cm spacing) than the default: 1 s in
// release (unoptimized ASan still takes minutes, hence the `slow` label).
const TrackModelOptions kSparse{.points_per_square_metre = 2000, .seed = 7};

TEST(ArticulatedIcp, RecoversFullBodyPoseFromExactSurfaceSamples) {
  body::GaitMotion gait;
  const auto& model = gait.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  const Posture truth = gait.PostureAt(Milliseconds(300));
  const BodyPose truth_pose = body::ForwardKinematics(model, truth);
  const Chain chain = Chain::FullBody(model);
  const PointSet data = SampleData(model, truth_pose, chain.matched, 99, 3000);
  ArticulatedIcp icp(track_model, chain);
  std::mt19937 rng(3);
  std::vector<int> all;
  for (int s = 1; s < body::kHumanoidSegmentCount; ++s) all.push_back(s);
  const BodyPose start = body::ForwardKinematics(model, Perturb(truth, all, 6, 20, rng));
  const FitResult fit = icp.Fit(data, start);
  const double error = MaxJointError(model, fit.pose, truth_pose, {});
  std::printf("full body: start error %.1f mm -> %.2f mm after %d iterations, rms %.2f mm\n",
              1e3 * MaxJointError(model, start, truth_pose, {}), 1e3 * error, fit.iterations, 1e3 * fit.rms);
  EXPECT_LT(error, 0.002);
  for (int s = 0; s < body::kHumanoidSegmentCount; ++s) EXPECT_FALSE(fit.segments[s].lost) << s;
}

// Small basin check (the full table is processing/track_icp_basin): the
// hand-rooted chain recovers the arm from 5 deg per joint and from 10 deg + 30 mm.
TEST(ArticulatedIcp, SwimArmChainRootedAtTheHandRecoversTheArm) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  const Chain chain = Chain::SwimArm(model);
  EXPECT_EQ(chain.root, body::kRightHand);
  ArticulatedIcp icp(track_model, chain);
  EXPECT_EQ(icp.tree_parent()[body::kRightForearm], body::kRightHand);
  EXPECT_EQ(icp.tree_parent()[body::kTorso], body::kRightUpperArm);
  std::mt19937 rng(5);
  const std::vector<int> arm = {body::kRightUpperArm, body::kRightForearm, body::kRightHand, body::kTorso};
  for (const auto& [degrees, mm] : {std::pair{5.0, 0.0}, std::pair{10.0, 30.0}}) {
    const Posture truth = swim.PostureAt(Milliseconds(200));
    const BodyPose truth_pose = body::ForwardKinematics(model, truth);
    const PointSet data = SampleData(model, truth_pose, chain.matched, 10, 3000);
    const BodyPose start = body::ForwardKinematics(model, Perturb(truth, arm, degrees, mm, rng));
    const FitResult fit = icp.Fit(data, start);
    EXPECT_LT(MaxJointError(model, fit.pose, truth_pose, kArmJoints), 0.002) << degrees << " deg " << mm << " mm";
  }
}

TEST(ArticulatedIcp, MatchingDirectionsAllRecoverASmallPerturbation) {
  const SwimArmScene scene(kSparse, 500, 21, 6000, 8, 5, 10);
  for (Matching m : {Matching::kDataToModel, Matching::kModelToData, Matching::kSymmetric}) {
    IcpOptions options;
    options.matching = m;
    options.threads = 1;
    const FitResult fit = ArticulatedIcp(scene.track_model, scene.chain, options).Fit(scene.data, scene.start);
    EXPECT_LT(MaxJointError(scene.model, fit.pose, scene.truth_pose, kArmJoints), 0.003) << static_cast<int>(m);
  }
}

TEST(ArticulatedIcp, FlagsASegmentWithoutDataAsLost) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  const Chain chain = Chain::SwimArm(model);
  const BodyPose truth_pose = swim.PoseAt(Milliseconds(500));
  std::vector<bool> keep = chain.matched;
  keep[body::kRightHand] = false;  // the hand left the volume
  const FitResult fit = ArticulatedIcp(track_model, chain).Fit(SampleData(model, truth_pose, keep, 4), truth_pose);
  EXPECT_TRUE(fit.segments[body::kRightHand].lost);
  EXPECT_FALSE(fit.segments[body::kTorso].lost);
  EXPECT_FALSE(fit.segments[body::kLeftHand].matched);
}

// A foot whose points are gone keeps its start link to the shank instead of being
// steered by the stray pairs it takes from the shank's ankle, is flagged, and its pose
// stays finite. The stray pairs are counted as too few by a threshold above them (a
// foot fully seen has ~270 pairs in both directions here, ~60 without its points).
TEST(ArticulatedIcp, AFootWithoutPointsKeepsItsPredictedLink) {
  body::GaitMotion gait;
  const auto& model = gait.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  const Chain chain = Chain::GaitLegs(model);
  const Posture truth = gait.PostureAt(Milliseconds(300));
  const BodyPose truth_pose = body::ForwardKinematics(model, truth);
  std::vector<bool> keep = chain.matched;
  keep[body::kRightFoot] = false;
  std::mt19937 rng(11);
  const BodyPose start = body::ForwardKinematics(model, Perturb(truth, {body::kRightFoot, body::kLeftShank}, 4, 5, rng));
  IcpOptions options;
  options.threads = 1;
  options.lost_min_correspondences = 150;
  const FitResult seen = ArticulatedIcp(track_model, chain, options).Fit(SampleData(model, truth_pose, chain.matched, 12, 3000), start);
  EXPECT_FALSE(seen.segments[body::kRightFoot].kept_prediction);
  std::printf("right foot correspondences: seen %d\n", seen.segments[body::kRightFoot].correspondences);
  const FitResult fit = ArticulatedIcp(track_model, chain, options).Fit(SampleData(model, truth_pose, keep, 12, 3000), start);
  std::printf("right foot correspondences: points removed %d\n", fit.segments[body::kRightFoot].correspondences);
  ASSERT_TRUE(IsFinite(fit.pose));
  const auto& foot = fit.segments[body::kRightFoot];
  EXPECT_TRUE(foot.kept_prediction);
  EXPECT_TRUE(foot.lost);
  EXPECT_FALSE(fit.non_finite);
  auto link = [&](const BodyPose& p) {
    return p.world_from_segment[body::kRightShank].Inverse() * p.world_from_segment[body::kRightFoot];
  };
  EXPECT_LT((link(fit.pose).rotation - link(start).rotation).norm(), 1e-9);
  EXPECT_LT((link(fit.pose).translation - link(start).translation).norm(), 1e-9);
  // The rest of the legs still fit their data.
  for (int s : {body::kPelvis, body::kRightThigh, body::kRightShank, body::kLeftShank, body::kLeftFoot}) {
    EXPECT_FALSE(fit.segments[s].lost) << model.segments[s].name;
    EXPECT_FALSE(fit.segments[s].kept_prediction) << model.segments[s].name;
  }
  EXPECT_LT(MaxJointError(model, fit.pose, truth_pose, {"right_knee", "left_ankle"}), 0.002);
}

TEST(ArticulatedIcp, ClipHoldsJointLimitsAndSlip) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  IcpOptions limited;
  limited.joint_angle_limits = true;
  limited.shoulder_angle_limits = true;
  limited.max_clip_rotation = 4;  // these violations are large on purpose
  ArticulatedIcp icp(track_model, Chain::FullBody(model), limited);
  Posture posture = Posture::Rest(model);
  posture.joint_rotations[body::kRightShank] = body::RotationZ(1.0);  // knee hyperextended or flexed past limit
  posture.joint_rotations[body::kRightForearm] = body::RotationZ(-3.0);
  BodyPose pose = body::ForwardKinematics(model, posture);
  pose.world_from_segment[body::kLeftForearm].translation += Eigen::Vector3d(0.05, 0, 0);
  icp.Clip(pose);
  for (int s = 1; s < body::kHumanoidSegmentCount; ++s) {
    const int p = model.segments[s].parent;
    const Eigen::Matrix3d joint = pose.world_from_segment[p].rotation.transpose() * pose.world_from_segment[s].rotation;
    EXPECT_TRUE(body::WithinLimits(model.segments[s], joint, 1e-6)) << model.segments[s].name;
    const Eigen::Vector3d slip = pose.world_from_segment[s].translation -
                                 pose.world_from_segment[p] * model.segments[s].joint_centre_in_parent;
    EXPECT_LE(slip.norm(), 0.04 + 1e-9) << model.segments[s].name;
  }
  const Eigen::Vector3d elbow_slip = pose.world_from_segment[body::kLeftForearm].translation -
                                     pose.world_from_segment[body::kLeftUpperArm] *
                                         model.segments[body::kLeftForearm].joint_centre_in_parent;
  EXPECT_NEAR(elbow_slip.norm(), 0.01, 1e-9);
}

// The lumbar and neck are clipped to their ranges even without joint_angle_limits, with
// flexion and lateral bending held to trunk_bend_limit: a jointed pelvis turned half a
// turn about its long axis (its ellipsoid looks the same) and bent comes back inside;
// with trunk_angle_limits off nothing is clipped.
TEST(ArticulatedIcp, ClipHoldsTheTrunkJointsOfAJointedPelvisAndHead) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  Chain chain = Chain::SwimArm(model);
  for (int s : {body::kPelvis, body::kHead}) chain.active[s] = chain.matched[s] = true;
  Posture posture = Posture::Rest(model);
  // pelvis_from_torso and torso_from_head: a half turn about the long axis (y), bent 40 deg.
  posture.joint_rotations[body::kTorso] = body::ExpSO3(Eigen::Vector3d(0, 3.0, 0)) * body::RotationZ(0.7);
  posture.joint_rotations[body::kHead] = body::RotationX(0.7);
  const BodyPose bent = body::ForwardKinematics(model, posture);
  const double bend = 15 * M_PI / 180;
  IcpOptions options;
  ASSERT_FALSE(options.joint_angle_limits);
  ASSERT_NEAR(options.trunk_bend_limit, bend, 1e-12);
  BodyPose pose = bent;
  ArticulatedIcp(track_model, chain, options).Clip(pose);
  for (int s : {body::kTorso, body::kHead}) {
    const body::Segment& joint = model.segments[s];
    const int p = joint.parent;
    const body::ClinicalAngles a = body::ClinicalFromJointRotation(
        joint, pose.world_from_segment[p].rotation.transpose() * pose.world_from_segment[s].rotation);
    EXPECT_LE(std::abs(a.flexion), bend + 1e-6) << joint.name;
    EXPECT_LE(std::abs(a.adduction), bend + 1e-6) << joint.name;
    EXPECT_GE(a.internal_rotation, joint.limits[2].min - 1e-6) << joint.name;
    EXPECT_LE(a.internal_rotation, joint.limits[2].max + 1e-6) << joint.name;
  }
  options.trunk_angle_limits = false;
  pose = bent;
  ArticulatedIcp(track_model, chain, options).Clip(pose);
  for (int s : {body::kPelvis, body::kTorso, body::kHead})
    EXPECT_TRUE(pose.world_from_segment[s].rotation.isApprox(bent.world_from_segment[s].rotation, 1e-9));
}

// The crawl rolls the pelvis and head against the torso (the sim: +-16 and +-24 deg). A
// swim chain whose matched pelvis and head ride rigid at another phase's links rolls the
// torso toward them; jointed at the lumbar and neck, they follow their own data and the
// shoulder stays on the truth.
TEST(ArticulatedIcp, JointedPelvisAndHeadKeepTheTorsoRollOfTheCrawl) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  // The phase where the pelvis is turned furthest from the torso.
  double turn = 0;
  Posture truth;
  for (int ms = 0; ms < 1500; ms += 20) {
    const Posture p = swim.PostureAt(Milliseconds(ms));
    const double angle = body::RotationAngle(p.joint_rotations[body::kTorso]);
    if (angle > turn) turn = angle, truth = p;
  }
  ASSERT_GT(turn, 10 * M_PI / 180);
  const BodyPose truth_pose = body::ForwardKinematics(model, truth);
  // The start: the truth with the pelvis and head at the torso's own orientation.
  Posture start_posture = truth;
  start_posture.joint_rotations[body::kTorso] = Eigen::Matrix3d::Identity();
  start_posture.joint_rotations[body::kHead] = Eigen::Matrix3d::Identity();
  BodyPose start = body::ForwardKinematics(model, start_posture);
  // Keep the torso where it is: the pelvis and head move, the rest follows the torso.
  const swimcap::Rigid3 torso_fix = truth_pose.world_from_segment[body::kTorso] * start.world_from_segment[body::kTorso].Inverse();
  for (auto& w : start.world_from_segment) w = torso_fix * w;
  Chain chain = Chain::SwimArm(model);
  for (int s : {body::kPelvis, body::kHead}) chain.matched[s] = true;
  const PointSet data = SampleData(model, truth_pose, chain.matched, 11);
  const std::vector<std::string> shoulder = {"right_shoulder"};
  const FitResult rigid = ArticulatedIcp(track_model, chain, {}).Fit(data, start);
  for (int s : {body::kPelvis, body::kHead}) chain.active[s] = true;
  const FitResult jointed = ArticulatedIcp(track_model, chain, {}).Fit(data, start);
  const double rigid_error = MaxJointError(model, rigid.pose, truth_pose, shoulder);
  const double jointed_error = MaxJointError(model, jointed.pose, truth_pose, shoulder);
  auto torso_turn = [&](const FitResult& fit) {
    return body::RotationAngle(truth_pose.world_from_segment[body::kTorso].rotation.transpose() *
                               fit.pose.world_from_segment[body::kTorso].rotation) * 180 / M_PI;
  };
  std::printf("pelvis turned %.1f deg against the torso: shoulder %.1f mm, torso %.2f deg off rigid; "
              "%.1f mm, %.2f deg jointed\n", turn * 180 / M_PI, 1e3 * rigid_error, torso_turn(rigid),
              1e3 * jointed_error, torso_turn(jointed));
  // On exact surface samples the arm holds the torso well (on the hulls of the demo-like
  // takes the rigid ends rolled it up to 17 deg); the bias is still there.
  EXPECT_GT(rigid_error, 0.002);
  EXPECT_GT(torso_turn(rigid), 1.5);
  EXPECT_LT(jointed_error, 0.001);
  EXPECT_LT(torso_turn(jointed), 0.5);
}

// A body crossing the end of the carving volume: the data stops at the box. Model
// points outside the box (IcpOptions::observed) take no pairs, so the fit stays on the
// truth; without it, model-to-data pairs pull the torso back into the box (a small
// effect on exact samples; on real hulls it comes with the caps CropToVolume drops).
TEST(ArticulatedIcp, ModelOutsideTheObservedVolumeIsNotPulledIntoIt) {
  body::FrontCrawlMotion crawl;
  const auto& model = crawl.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  const BodyPose truth_pose = body::ForwardKinematics(model, crawl.PostureAt(Milliseconds(200)));
  Chain chain = Chain::SwimArm(model, true);
  for (const char* name : {"pelvis", "head"}) chain.matched[model.FindSegment(name)] = true;
  const Eigen::Vector3d neck = truth_pose.world_from_segment[model.FindSegment("head")].translation;
  const Eigen::Vector3d lumbar = truth_pose.world_from_segment[model.FindSegment("torso")].translation;
  // The box ends half-way between the lumbar joint and the neck.
  const Eigen::Vector3d axis = (neck - lumbar).normalized();
  ASSERT_GT(std::abs(axis.x()), 0.8) << "the crawl swims along x";
  const double end = 0.5 * (neck.x() + lumbar.x());
  Eigen::AlignedBox3d box(Eigen::Vector3d(-5, -5, -5), Eigen::Vector3d(5, 5, 5));
  (axis.x() > 0 ? box.max() : box.min()).x() = end;
  const PointSet all = SampleData(model, truth_pose, chain.matched, 5, 3000);
  const PointSet data = CropToVolume(all, box, 0.0);
  ASSERT_LT(data.points_in_world.size(), all.points_in_world.size() * 9 / 10);
  for (const auto& p : data.points_in_world) ASSERT_TRUE(box.contains(p));
  EXPECT_EQ(data.normals_in_world.size(), data.points_in_world.size());
  EXPECT_EQ(CropToVolume(all, box, 0.05).points_in_world.size() < data.points_in_world.size(), true);

  IcpOptions options;
  options.observed = box;
  const FitResult with = ArticulatedIcp(track_model, chain, options).Fit(data, truth_pose);
  const FitResult without = ArticulatedIcp(track_model, chain).Fit(data, truth_pose);
  const double e_with = MaxJointError(model, with.pose, truth_pose, {"lumbar", "right_shoulder", "right_elbow", "right_wrist"});
  const double e_without = MaxJointError(model, without.pose, truth_pose, {"lumbar", "right_shoulder", "right_elbow", "right_wrist"});
  std::printf("body past the volume's end: joint error %.2f mm with the observed box, %.2f mm without\n", 1e3 * e_with,
              1e3 * e_without);
  EXPECT_LT(e_with, 0.003);
  EXPECT_LT(e_with, e_without);  // 0.46 against 0.97 mm here; on hulls with caps the slide reached 388 mm
}

// A fit's searches keep each point's previous nearest while no other point can have come
// closer, and bound the others' searches by it (an answer only when provably the same):
// the residuals of the fitted pose, both directions, are those of a brute-force nearest
// over every model / data point, and explained_rms is Explain's at that pose (to
// rounding: the kept distances are world-frame, the trees' are in the segment frame). The
// data has a second arm's worth of noise so that some points are beyond max_distance or
// nearest to a passenger segment.
TEST(ArticulatedIcp, WarmStartedNearestPointsAreTheExactOnes) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  const Chain chain = Chain::SwimArm(model);
  const Posture truth = swim.PostureAt(Milliseconds(400));
  const BodyPose truth_pose = body::ForwardKinematics(model, truth);
  // No hand: its model points' reach to the forearm's data changes as the fit moves them.
  std::vector<bool> seen(model.segments.size(), true);
  seen[body::kRightHand] = false;
  PointSet data = SampleData(model, truth_pose, seen, 17, 4000);
  std::mt19937 rng(12);
  std::normal_distribution<double> noise(0, 0.03);
  for (std::size_t j = 0; j < data.points_in_world.size(); j += 7) {
    data.points_in_world[j] += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  data.normals_in_world.clear();
  const BodyPose start = body::ForwardKinematics(
      model, Perturb(truth, {body::kRightUpperArm, body::kRightForearm, body::kRightHand}, 8, 20, rng));
  IcpOptions options;
  options.threads = 2;
  const ArticulatedIcp icp(track_model, chain, options);
  const FitResult fit = icp.Fit(data, start);
  ASSERT_GT(fit.iterations, 1);

  const double max_sq = options.max_distance * options.max_distance;
  const int n = static_cast<int>(model.segments.size());
  std::vector<int> count(n, 0);
  std::vector<double> sum(n, 0.0);
  double explained = 0;
  int far = 0, passenger = 0;
  for (const Eigen::Vector3d& q : data.points_in_world) {
    double best = max_sq;
    int segment = -1;
    for (std::size_t i = 0; i < track_model.segment.size(); ++i) {
      const int s = track_model.segment[i];
      const double d2 = (fit.pose.world_from_segment[s] * track_model.point_in_segment[i] - q).squaredNorm();
      if (d2 < best) {
        best = d2;
        segment = s;
      }
    }
    explained += best;
    if (segment < 0) {
      ++far;
    } else if (!chain.matched[segment]) {
      ++passenger;
    } else {
      ++count[segment];
      sum[segment] += best;
    }
  }
  EXPECT_GT(far + passenger, 0);
  // Model-to-data: a matched model point counts when some data point is within reach.
  std::vector<int> reached(n, 0);
  for (std::size_t i = 0; i < track_model.segment.size(); ++i) {
    const int s = track_model.segment[i];
    if (!chain.matched[s]) continue;
    const Eigen::Vector3d x = fit.pose.world_from_segment[s] * track_model.point_in_segment[i];
    for (const Eigen::Vector3d& q : data.points_in_world) {
      if ((x - q).squaredNorm() < max_sq) {
        ++reached[s];
        break;
      }
    }
  }
  for (int s = 0; s < n; ++s) {
    EXPECT_EQ(fit.segments[s].correspondences, count[s] + reached[s]) << model.segments[s].name;
    EXPECT_EQ(fit.segments[s].data_points, count[s]) << model.segments[s].name;
    if (count[s] > 0) {
      EXPECT_NEAR(fit.segments[s].rms, std::sqrt(sum[s] / count[s]), 1e-12) << model.segments[s].name;
    }
  }
  const double brute = std::sqrt(explained / static_cast<double>(data.points_in_world.size()));
  EXPECT_NEAR(fit.explained_rms, brute, 1e-12);
  EXPECT_NEAR(fit.explained_rms, icp.Explain(data, fit.pose).rms, 1e-12);
}

// A shared KD-tree over the data (IndexPoints) gives the fit built without it; one whose
// points no longer are the set's is not used.
TEST(ArticulatedIcp, SharedDataIndexGivesTheSameFitAndAStaleOneIsIgnored) {
  const SwimArmScene scene(kSparse, 300, 23, 6000, 5, 6, 10);
  const PointSet& data = scene.data;
  const BodyPose& start = scene.start;
  IcpOptions options;
  options.threads = 1;
  const ArticulatedIcp icp(scene.track_model, scene.chain, options);
  auto same = [&](const FitResult& a, const FitResult& b) {
    for (std::size_t s = 0; s < a.pose.world_from_segment.size(); ++s) {
      EXPECT_EQ(a.pose.world_from_segment[s].rotation, b.pose.world_from_segment[s].rotation) << s;
      EXPECT_EQ(a.pose.world_from_segment[s].translation, b.pose.world_from_segment[s].translation) << s;
    }
    EXPECT_EQ(a.rms, b.rms);
  };
  const PointSet indexed = IndexPoints(data);
  ASSERT_TRUE(indexed.index);
  same(icp.Fit(indexed, start), icp.Fit(data, start));

  // Every other point moved 5 cm after indexing: the tree would give the old ones.
  PointSet stale = indexed, moved = data;
  for (std::size_t j = 0; j < data.points_in_world.size(); j += 2) {
    stale.points_in_world[j].x() += 0.05;
    moved.points_in_world[j].x() += 0.05;
  }
  const FitResult fresh = icp.Fit(moved, start);
  same(icp.Fit(stale, start), fresh);
  EXPECT_GT(std::abs(fresh.rms - icp.Fit(indexed, start).rms), 1e-4);
}

// The start prior (IcpOptions::start_stiffness) on the swim arm's elbow and wrist: hull
// points of a forearm and hand 40 deg further bent at the elbow than the start (the true
// ones gone: a phantom of the arm) draw the fit there without it, and with the track
// stage's weight the elbow turns away from the start by less than half as far. With
// exact data and a start 10 deg off at the elbow and wrist (a prediction that lags a fast
// arm), the prior costs a few millimetres.
TEST(ArticulatedIcp, TheStartPriorHoldsTheElbowAndWristNearTheirStart) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, kSparse);
  const Chain chain = Chain::SwimArm(model);
  const Posture truth = swim.PostureAt(Milliseconds(500));
  const BodyPose truth_pose = body::ForwardKinematics(model, truth);
  Posture ghost = truth;
  ghost.joint_rotations[body::kRightForearm] =
      ghost.joint_rotations[body::kRightForearm] * body::ExpSO3(Eigen::Vector3d::UnitX() * 40 * M_PI / 180);
  std::vector<bool> body_only = chain.matched, arm_end(chain.matched.size(), false);
  body_only[body::kRightForearm] = body_only[body::kRightHand] = false;
  arm_end[body::kRightForearm] = arm_end[body::kRightHand] = true;
  PointSet data = SampleData(model, truth_pose, body_only, 31);
  const PointSet phantom = SampleData(model, body::ForwardKinematics(model, ghost), arm_end, 32);
  data.points_in_world.insert(data.points_in_world.end(), phantom.points_in_world.begin(), phantom.points_in_world.end());
  data.normals_in_world.insert(data.normals_in_world.end(), phantom.normals_in_world.begin(), phantom.normals_in_world.end());
  auto options = [&](double stiffness) {
    IcpOptions o;
    o.threads = 1;
    o.start_stiffness = stiffness;
    o.start_segments.assign(model.segments.size(), false);
    for (int s : {body::kRightUpperArm, body::kRightForearm, body::kRightHand}) o.start_segments[s] = true;
    return o;
  };
  const double prior = 0.00025;  // TrackStageOptions::motion_prior
  auto elbow_turn = [&](const BodyPose& pose) {  // away from the start's (the truth's) elbow, deg
    const Eigen::Matrix3d a = truth_pose.world_from_segment[body::kRightUpperArm].rotation.transpose() *
                              truth_pose.world_from_segment[body::kRightForearm].rotation;
    const Eigen::Matrix3d b = pose.world_from_segment[body::kRightUpperArm].rotation.transpose() *
                              pose.world_from_segment[body::kRightForearm].rotation;
    return body::LogSO3(b * a.transpose()).norm() * 180 / M_PI;
  };
  const FitResult free = ArticulatedIcp(track_model, chain, options(0)).Fit(data, truth_pose);
  const FitResult held = ArticulatedIcp(track_model, chain, options(prior)).Fit(data, truth_pose);
  std::printf("phantom 40 deg: elbow turned %.1f deg without the prior, %.1f deg with it\n", elbow_turn(free.pose),
              elbow_turn(held.pose));
  EXPECT_GT(elbow_turn(free.pose), 25);
  EXPECT_LT(elbow_turn(held.pose), 0.5 * elbow_turn(free.pose));

  // Exact data, the start 10 deg off at the elbow and wrist.
  const PointSet exact = SampleData(model, truth_pose, chain.matched, 33);
  Posture lagging = truth;
  for (int s : {body::kRightForearm, body::kRightHand})
    lagging.joint_rotations[s] = lagging.joint_rotations[s] * body::ExpSO3(Eigen::Vector3d::UnitX() * 10 * M_PI / 180);
  const BodyPose lag = body::ForwardKinematics(model, lagging);
  const FitResult exact_free = ArticulatedIcp(track_model, chain, options(0)).Fit(exact, lag);
  const FitResult exact_held = ArticulatedIcp(track_model, chain, options(prior)).Fit(exact, lag);
  const double e_free = MaxJointError(model, exact_free.pose, truth_pose, kArmJoints);
  const double e_held = MaxJointError(model, exact_held.pose, truth_pose, kArmJoints);
  std::printf("start 10 deg off: arm joints within %.1f mm without the prior, %.1f mm with it\n", 1e3 * e_free,
              1e3 * e_held);
  EXPECT_LT(e_free, 0.003);
  EXPECT_LT(e_held, 0.008);
  // Nothing flagged, nothing held: the same fit as without the prior.
  IcpOptions unflagged = options(prior);
  unflagged.start_segments.clear();
  const FitResult same = ArticulatedIcp(track_model, chain, unflagged).Fit(exact, lag);
  EXPECT_EQ(MaxJointError(model, same.pose, exact_free.pose, {}), 0);
}

TEST(ArticulatedIcp, RejectsBadOptionsAndInput) {
  body::FrontCrawlMotion swim;
  const TrackModel track_model = BuildTrackModel(swim.model(), kSparse);
  IcpOptions bad;
  bad.max_distance = 0;
  EXPECT_THROW(ArticulatedIcp(track_model, Chain::FullBody(swim.model()), bad), processing::OptionsError);
  IcpOptions bad_bend;
  bad_bend.trunk_bend_limit = -0.1;
  EXPECT_THROW(ArticulatedIcp(track_model, Chain::FullBody(swim.model()), bad_bend), processing::OptionsError);
  IcpOptions bad_prior;
  bad_prior.start_stiffness = -1e-4;
  EXPECT_THROW(ArticulatedIcp(track_model, Chain::FullBody(swim.model()), bad_prior), processing::OptionsError);
  ArticulatedIcp icp(track_model, Chain::FullBody(swim.model()));
  EXPECT_THROW(icp.Fit(PointSet{}, swim.PoseAt(Duration{0})), std::invalid_argument);
  BodyPose not_finite = swim.PoseAt(Duration{0});
  not_finite.world_from_segment[body::kRightFoot].translation.x() = std::nan("");
  PointSet one;
  one.points_in_world.push_back(Eigen::Vector3d::Zero());
  EXPECT_THROW(icp.Fit(one, not_finite), std::invalid_argument);
  Chain wrong = Chain::FullBody(swim.model());
  wrong.active.pop_back();
  EXPECT_THROW(ArticulatedIcp(track_model, wrong), std::invalid_argument);
}

}  // namespace
}  // namespace swimcap::track
