#include "processing/track/tracker.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "common/body/motion.h"
#include "common/body/rotation.h"
#include "common/body/surface.h"
#include "processing/track/icp_test_support.h"

namespace swimcap::track {
namespace {

// The crawl, its model and the hand-rooted swim chain the tests here track.
struct SwimArmSetup {
  body::FrontCrawlMotion swim;
  const body::BodyModel& model = swim.model();
  TrackModel track_model = BuildTrackModel(model);
  Chain chain = Chain::SwimArm(model);
};

// Surface samples (6000 per m^2) of the chain's matched segments at `pose`, without the
// right forearm and hand when the arm is `gone` (above the water).
PointSet ArmSamples(const SwimArmSetup& setup, const body::BodyPose& pose, std::uint64_t seed, bool gone) {
  body::SurfaceSamplingOptions sampling;
  sampling.points_per_square_metre = 6000;
  sampling.seed = seed;
  PointSet data;
  for (const auto& s : body::SampleSurface(body::Pose(setup.model, pose), sampling)) {
    if (!setup.chain.matched[s.segment]) continue;
    if (gone && (s.segment == body::kRightHand || s.segment == body::kRightForearm)) continue;
    data.points_in_world.push_back(s.point_in_world);
    data.normals_in_world.push_back(s.normal_in_world);
  }
  return data;
}

// A carving box that ends 30 % into the right hand at `truth`: the plane across the world
// axis the hand points along (the hand past the volume's end).
Eigen::AlignedBox3d BoxEndingInTheHand(const SwimArmSetup& setup, const body::BodyPose& truth) {
  const Rigid3& hand = truth.world_from_segment[body::kRightHand];
  const Eigen::Vector3d along = hand.translation - truth.world_from_segment[body::kRightForearm].translation;
  int axis = 0;
  along.cwiseAbs().maxCoeff(&axis);
  const double sign = along[axis] > 0 ? 1 : -1;
  std::vector<double> coordinate;
  for (std::size_t i = 0; i < setup.track_model.segment.size(); ++i) {
    if (setup.track_model.segment[i] == body::kRightHand)
      coordinate.push_back(sign * (hand * setup.track_model.point_in_segment[i])[axis]);
  }
  std::sort(coordinate.begin(), coordinate.end());
  Eigen::AlignedBox3d box(Eigen::Vector3d::Constant(-10), Eigen::Vector3d::Constant(10));
  (sign > 0 ? box.max() : box.min())[axis] = sign * coordinate[coordinate.size() * 3 / 10];
  return box;
}

// A short crawl sequence of surface samples (no hull): 16 frames at 25 Hz (0.64 s, the
// downsweep and insweep of the right arm), the hand-rooted swim chain initialized from the
// ground truth of frame 0, then tracked.
TEST(Tracker, TracksACrawlSequenceOfSurfaceSamples) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, chain] = setup;
  ArticulatedIcp icp(track_model, chain);
  std::vector<PointSet> frames;
  std::vector<body::BodyPose> truth;
  for (int f = 0; f < 16; ++f) {
    truth.push_back(swim.PoseAt(Milliseconds(200 + 40 * f)));
    body::SurfaceSamplingOptions sampling;
    sampling.points_per_square_metre = 6000;
    sampling.seed = 100 + f;
    PointSet data;
    for (const auto& s : body::SampleSurface(body::Pose(model, truth.back()), sampling)) {
      if (!chain.matched[s.segment]) continue;
      data.points_in_world.push_back(s.point_in_world);
      data.normals_in_world.push_back(s.normal_in_world);
    }
    frames.push_back(std::move(data));
  }
  const auto fits = TrackSequence(icp, frames, truth[0]);
  ASSERT_EQ(fits.size(), frames.size());
  std::printf("crawl, 16 frames at 25 Hz, surface samples: joint-centre RMSE / max (mm)\n");
  for (int s : {body::kRightUpperArm, body::kRightForearm, body::kRightHand}) {
    double sum = 0, worst = 0;
    for (std::size_t f = 0; f < fits.size(); ++f) {
      const double e = (fits[f].pose.world_from_segment[s].translation - truth[f].world_from_segment[s].translation).norm();
      sum += e * e;
      worst = std::max(worst, e);
      EXPECT_FALSE(fits[f].segments[s].lost) << f << " rms " << fits[f].segments[s].rms << " n " << fits[f].segments[s].correspondences;
    }
    const double rmse = std::sqrt(sum / static_cast<double>(fits.size()));
    std::printf("  %-15s %6.2f %6.2f\n", model.segments[s].joint.c_str(), 1e3 * rmse, 1e3 * worst);
    EXPECT_LT(rmse, 0.003) << model.segments[s].joint;
  }
  // The arm really moved: the wrist travels more than 20 cm over the sequence.
  EXPECT_GT((truth.back().world_from_segment[body::kRightHand].translation -
             truth.front().world_from_segment[body::kRightHand].translation).norm(), 0.2);
}

// Out of view and re-acquisition: the same crawl, but the forearm's and hand's samples
// are removed at frames 4-7 (as when they leave the water): those frames flag both out
// of view (not lost) and keep fitting the upper arm and torso; from frame 8 the samples
// are back and the hand and forearm must be re-acquired and tracked within 5 mm.
TEST(Tracker, OutOfViewSegmentsAreFlaggedAndReacquired) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, chain] = setup;
  ArticulatedIcp icp(track_model, chain);
  std::vector<body::BodyPose> truth;
  SequenceTracker tracker(icp);
  for (int f = 0; f < 14; ++f) {
    truth.push_back(swim.PoseAt(Milliseconds(200 + 40 * f)));
    const bool gone = f >= 4 && f < 8;
    const FitResult fit = tracker.Next(ArmSamples(setup, truth.back(), 300 + f, gone), &truth[0]);
    for (int s : {body::kRightHand, body::kRightForearm}) {
      EXPECT_EQ(fit.segments[s].out_of_view, gone) << "frame " << f << " " << model.segments[s].name;
      EXPECT_FALSE(fit.segments[s].lost) << "frame " << f << " " << model.segments[s].name;
    }
    for (int s : {body::kTorso, body::kRightUpperArm}) {
      EXPECT_FALSE(fit.segments[s].out_of_view) << "frame " << f;
      const double e = (fit.pose.world_from_segment[s].translation - truth.back().world_from_segment[s].translation).norm();
      EXPECT_LT(e, 0.005) << "frame " << f << " " << model.segments[s].name;
    }
    if (f >= 9) {
      for (int s : {body::kRightHand, body::kRightForearm}) {
        const double e = (fit.pose.world_from_segment[s].translation - truth.back().world_from_segment[s].translation).norm();
        EXPECT_LT(e, 0.005) << "frame " << f << " " << model.segments[s].name << " not re-acquired";
      }
    }
  }
}

// The back-off: an arm out of view next to a splash the body cannot explain (a small
// blob of hull points, the same every frame) is searched for once every
// reacquire_backoff + 1 frames, not every frame; when the arm comes back its own points
// make it return at once.
TEST(Tracker, ReacquisitionBacksOffWhileTheUnexplainedDataStaysTheSame) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, chain] = setup;
  ArticulatedIcp icp(track_model, chain);
  std::vector<body::BodyPose> truth;
  for (int f = 0; f < 12; ++f) truth.push_back(swim.PoseAt(Milliseconds(200 + 40 * f)));
  constexpr int kGone = 3, kBack = 9;  // hand and forearm out of view in [kGone, kBack)
  auto frame = [&](int f) {
    PointSet data = ArmSamples(setup, truth[f], 500 + f, f >= kGone && f < kBack);
    // The splash: 40 points within 2 cm, 0.6 m below the pelvis of frame 0.
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-0.02, 0.02);
    const Eigen::Vector3d splash = truth[0].world_from_segment[body::kPelvis].translation + Eigen::Vector3d(0, 0, -0.6);
    for (int k = 0; k < 40; ++k) {
      data.points_in_world.push_back(splash + Eigen::Vector3d(u(rng), u(rng), u(rng)));
      data.normals_in_world.push_back(Eigen::Vector3d::UnitZ());
    }
    return data;
  };
  for (const int backoff : {0, 3}) {
    TrackerOptions options;
    options.reacquire_backoff = backoff;
    SequenceTracker tracker(icp, options);
    for (int f = 0; f < 12; ++f) {
      const FitResult fit = tracker.Next(frame(f), &truth[0]);
      const bool gone = f >= kGone && f < kBack;
      EXPECT_EQ(fit.segments[body::kRightHand].out_of_view, gone) << "backoff " << backoff << " frame " << f;
      if (f == kBack - 1) {
        // Searched in every frame out of view, or in kGone and kGone + 4.
        EXPECT_EQ(tracker.reacquire_searches(), backoff == 0 ? kBack - kGone : 2) << "backoff " << backoff;
        EXPECT_EQ(tracker.reacquired(), 0);
      }
      if (f >= kBack) {
        for (int s : {body::kRightHand, body::kRightForearm}) {
          const double e = (fit.pose.world_from_segment[s].translation - truth[f].world_from_segment[s].translation).norm();
          EXPECT_LT(e, 0.005) << "backoff " << backoff << " frame " << f << " " << model.segments[s].name;
        }
      }
    }
  }
}

// Pre-ranked re-acquisition: with the crawl's eight template postures (17 starts with the
// limb re-placed), a forearm and hand gone for 0.4 s come back onto their own data when
// only the best-ranked start is screened, as when every start is. (From the current
// links alone, without templates, the hand stays 0.47 m off.)
TEST(Tracker, PrescreenedReacquisitionStartsNearTheReturningArm) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, chain] = setup;
  ArticulatedIcp icp(track_model, chain);
  std::vector<body::BodyPose> templates;
  for (int k = 0; k < 8; ++k) {
    body::Posture posture = swim.PostureAt(swim.period() * k / 8);
    posture.world_from_root.translation.setZero();
    templates.push_back(body::ForwardKinematics(model, posture));
  }
  constexpr int kFrames = 16, kGone = 3, kBack = 13;
  std::vector<body::BodyPose> truth;
  for (int f = 0; f < kFrames; ++f) truth.push_back(swim.PoseAt(Milliseconds(200 + 40 * f)));
  for (const int prescreen : {0, 1}) {
    TrackerOptions options;
    options.reacquire_poses = templates;
    options.reacquire_prescreen = prescreen;
    SequenceTracker tracker(icp, options);
    for (int f = 0; f < kFrames; ++f) {
      const bool gone = f >= kGone && f < kBack;
      const FitResult fit = tracker.Next(ArmSamples(setup, truth[f], 700 + f, gone), &truth[0]);
      EXPECT_EQ(fit.segments[body::kRightHand].out_of_view, gone) << "prescreen " << prescreen << " frame " << f;
      for (int s : {body::kRightHand, body::kRightForearm}) {
        const double e = (fit.pose.world_from_segment[s].translation - truth[f].world_from_segment[s].translation).norm();
        if (f >= kBack) {
          EXPECT_LT(e, 0.005) << "prescreen " << prescreen << " frame " << f << " " << model.segments[s].name;
        }
      }
    }
    EXPECT_GE(tracker.reacquired(), 1) << "prescreen " << prescreen;
  }
}

// A segment mostly outside the carving volume (IcpOptions::observed) is out of view even
// with some data of its own inside: a hand reaching past the end of the volume is not
// fitted to the stub of it the hull keeps. The box here cuts off 70 % of the hand.
TEST(Tracker, SegmentMostlyOutsideTheVolumeIsOutOfView) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, chain] = setup;
  const body::BodyPose truth = swim.PoseAt(Milliseconds(360));
  const Eigen::AlignedBox3d box = BoxEndingInTheHand(setup, truth);
  IcpOptions options;
  options.observed = box;
  ArticulatedIcp icp(track_model, chain, options);
  const std::vector<double> outside = icp.OutsideObserved(truth);
  ASSERT_GT(outside[body::kRightHand], 0.6);
  ASSERT_LT(outside[body::kRightForearm], 0.3);
  ASSERT_EQ(outside[body::kTorso], 0.0);
  PointSet data;
  for (const auto& s : body::SampleSurface(body::Pose(model, truth), {.points_per_square_metre = 6000, .seed = 7})) {
    if (!chain.matched[s.segment] || !box.contains(s.point_in_world)) continue;
    data.points_in_world.push_back(s.point_in_world);
    data.normals_in_world.push_back(s.normal_in_world);
  }
  VisibilityFitter fitter(icp, TrackerOptions{});
  const FitResult fit = fitter.Fit(data, truth);
  EXPECT_TRUE(fit.segments[body::kRightHand].out_of_view);
  for (int s : {body::kTorso, body::kRightUpperArm, body::kRightForearm}) {
    EXPECT_FALSE(fit.segments[s].out_of_view) << model.segments[s].name;
    EXPECT_LT((fit.pose.world_from_segment[s].translation - truth.world_from_segment[s].translation).norm(), 0.005)
        << model.segments[s].name;
  }
  // The stub alone has points enough: without the volume rule the hand is fitted to it.
  TrackerOptions no_rule;
  no_rule.max_outside_fraction = 1;
  VisibilityFitter plain(icp, no_rule);
  EXPECT_FALSE(plain.Fit(data, truth).segments[body::kRightHand].out_of_view);
}

// Partial re-acquisition: the forearm's points are back but the hand's are not. With the
// hand in the water (inside the carving volume) at the candidate's pose, a hand that does
// not fit says the forearm is on the wrong data (the hull's phantom under the arm just
// after the exit): nothing returns. With the hand past the volume's end, the forearm
// returns alone and the hand stays out of view.
TEST(Tracker, AForearmReturnsWithoutItsHandOnlyWhenTheHandCannotBeSeen) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, chain] = setup;
  const body::BodyPose truth = swim.PoseAt(Milliseconds(360));
  TrackerOptions options;
  options.partial_reacquire = true;
  auto samples = [&](const std::optional<Eigen::AlignedBox3d>& box, bool forearm) {
    PointSet data;
    for (const auto& s : body::SampleSurface(body::Pose(model, truth), {.points_per_square_metre = 6000, .seed = 9})) {
      if (!chain.matched[s.segment] || s.segment == body::kRightHand) continue;
      if (!forearm && s.segment == body::kRightForearm) continue;
      if (box && !box->contains(s.point_in_world)) continue;
      data.points_in_world.push_back(s.point_in_world);
      data.normals_in_world.push_back(s.normal_in_world);
    }
    return data;
  };
  auto reacquire = [&](const ArticulatedIcp& icp, const std::optional<Eigen::AlignedBox3d>& box) {
    VisibilityFitter fitter(icp, options);
    FitResult fit = fitter.Fit(samples(box, false), truth);  // forearm and hand out of view
    EXPECT_TRUE(fit.segments[body::kRightForearm].out_of_view);
    EXPECT_TRUE(fit.segments[body::kRightHand].out_of_view);
    fitter.Reacquire(samples(box, true), fit);
    return fit;
  };
  {
    const ArticulatedIcp icp(track_model, chain);
    const FitResult fit = reacquire(icp, std::nullopt);
    EXPECT_TRUE(fit.segments[body::kRightForearm].out_of_view) << "returned without its hand in the water";
    EXPECT_TRUE(fit.segments[body::kRightHand].out_of_view);
  }
  {
    const Eigen::AlignedBox3d box = BoxEndingInTheHand(setup, truth);
    IcpOptions icp_options;
    icp_options.observed = box;
    const ArticulatedIcp icp(track_model, chain, icp_options);
    const FitResult fit = reacquire(icp, box);
    EXPECT_FALSE(fit.segments[body::kRightForearm].out_of_view) << "not returned with its hand past the volume's end";
    EXPECT_TRUE(fit.segments[body::kRightHand].out_of_view);
    EXPECT_LT((fit.pose.world_from_segment[body::kRightForearm].translation -
               truth.world_from_segment[body::kRightForearm].translation)
                  .norm(),
              0.01);
  }
}

// The swim arm's workspace: an arm swung across the body (the wrist mirrored through the
// torso's midline, where the other arm's data drew it on a demo take), and a forearm
// folded back onto the upper arm, are out of view with the limits and tracked without
// them; over a whole crawl cycle of exact samples the limits never take the arm out of
// view.
TEST(Tracker, ArmAcrossTheMidlineOrFoldedBackIsOutOfView) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, chain] = setup;
  const Workspace workspace = SwimArmWorkspace(model, true);
  ASSERT_EQ(workspace.segment, body::kTorso);
  ASSERT_EQ(workspace.limited.size(), 3u);
  TrackerOptions limited;
  limited.workspace = workspace;
  ArticulatedIcp icp(track_model, chain);
  auto samples = [&](const body::BodyPose& pose) {
    PointSet data;
    for (const auto& s : body::SampleSurface(body::Pose(model, pose), {.points_per_square_metre = 4000, .seed = 3})) {
      if (!chain.matched[s.segment]) continue;
      data.points_in_world.push_back(s.point_in_world);
      data.normals_in_world.push_back(s.normal_in_world);
    }
    return data;
  };
  auto lateral = [&](const body::BodyPose& pose, int segment) {  // toward the arm's own side, m
    const Rigid3& t = pose.world_from_segment[workspace.segment];
    const Eigen::Vector3d local = t.rotation.transpose() * (pose.world_from_segment[segment].translation - t.translation);
    return workspace.normal_in_segment.dot(local - workspace.point_in_segment);
  };
  const std::array<int, 3> arm = {body::kRightUpperArm, body::kRightForearm, body::kRightHand};
  double closest = 1;
  for (int k = 0; k < 20; ++k) {
    const body::BodyPose truth = swim.PoseAt(swim.period() * k / 20);
    closest = std::min({closest, lateral(truth, body::kRightForearm), lateral(truth, body::kRightHand)});
    VisibilityFitter fitter(icp, limited);
    const FitResult fit = fitter.Fit(samples(truth), truth);
    for (int s : arm) EXPECT_FALSE(fit.segments[s].out_of_view) << "phase " << k << " " << model.segments[s].name;
  }
  std::printf("crawl: the right elbow and wrist stay >= %.3f m on their own side of the midline\n", closest);
  EXPECT_GT(closest, -workspace.max_crossing);

  // The arm swung about the shoulder until the wrist points at its mirror image.
  body::BodyPose across = swim.PoseAt(Milliseconds(360));
  const Rigid3& torso = across.world_from_segment[body::kTorso];
  const Eigen::Vector3d n = torso.rotation * workspace.normal_in_segment;
  const Eigen::Vector3d plane = torso * workspace.point_in_segment;
  const Eigen::Vector3d shoulder = across.world_from_segment[body::kRightUpperArm].translation;
  const Eigen::Vector3d wrist = across.world_from_segment[body::kRightHand].translation;
  const Eigen::Vector3d mirrored = wrist - 2 * n.dot(wrist - plane) * n - 0.2 * n;
  const Eigen::Matrix3d swing =
      Eigen::Quaterniond::FromTwoVectors(wrist - shoulder, mirrored - shoulder).toRotationMatrix();
  for (int s : arm) {
    Rigid3& w = across.world_from_segment[s];
    w.translation = shoulder + swing * (w.translation - shoulder);
    w.rotation = swing * w.rotation;
  }
  ASSERT_LT(lateral(across, body::kRightHand), -workspace.max_crossing - 0.05);
  const PointSet data = samples(across);
  VisibilityFitter plain(icp, TrackerOptions{});
  const FitResult free = plain.Fit(data, across);
  EXPECT_FALSE(free.segments[body::kRightHand].out_of_view);
  EXPECT_FALSE(free.segments[body::kRightForearm].out_of_view);
  VisibilityFitter fitter(icp, limited);
  const FitResult fit = fitter.Fit(data, across);
  EXPECT_TRUE(fit.segments[body::kRightHand].out_of_view);
  EXPECT_TRUE(fit.segments[body::kRightForearm].out_of_view);
  EXPECT_LT((fit.pose.world_from_segment[body::kTorso].translation - across.world_from_segment[body::kTorso].translation).norm(),
            0.01);

  // The forearm folded back about the elbow to 20 deg between upper arm and forearm.
  body::BodyPose folded = swim.PoseAt(Milliseconds(360));
  const Eigen::Vector3d elbow = folded.world_from_segment[body::kRightForearm].translation;
  const Eigen::Vector3d to_shoulder = folded.world_from_segment[body::kRightUpperArm].translation - elbow;
  const Eigen::Vector3d to_wrist = folded.world_from_segment[body::kRightHand].translation - elbow;
  const double angle = std::acos(to_shoulder.normalized().dot(to_wrist.normalized()));
  ASSERT_GT(angle, workspace.min_fold + 0.3);
  const Eigen::Matrix3d fold(
      Eigen::AngleAxisd(-(angle - 20 * std::numbers::pi / 180), to_shoulder.cross(to_wrist).normalized()));
  for (int s : {body::kRightForearm, body::kRightHand}) {
    Rigid3& w = folded.world_from_segment[s];
    w.translation = elbow + fold * (w.translation - elbow);
    w.rotation = fold * w.rotation;
  }
  const PointSet folded_data = samples(folded);
  const FitResult bent = VisibilityFitter(icp, TrackerOptions{}).Fit(folded_data, folded);
  EXPECT_FALSE(bent.segments[body::kRightForearm].out_of_view);
  const FitResult held = VisibilityFitter(icp, limited).Fit(folded_data, folded);
  EXPECT_TRUE(held.segments[body::kRightForearm].out_of_view);
  EXPECT_TRUE(held.segments[body::kRightHand].out_of_view);
  EXPECT_FALSE(held.segments[body::kRightUpperArm].out_of_view);

  Workspace bad = workspace;
  bad.normal_in_segment *= 2;
  TrackerOptions bad_options;
  bad_options.workspace = bad;
  EXPECT_THROW(VisibilityFitter(icp, bad_options), std::invalid_argument);
  bad = workspace;
  bad.hinges = {body::kRightForearm, body::kPelvis};  // not limited, and no parent
  bad_options.workspace = bad;
  EXPECT_THROW(VisibilityFitter(icp, bad_options), std::invalid_argument);
}

// The anchor (the swim arm's torso) of a fit: lost when it has no data, or when it moved
// more than a trunk can between frames (the fit then left the body; the tracker retries
// it and does not feed it forward).
TEST(Tracker, AnchorLostWhenTheTorsoHasNoDataOrJumped) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, chain] = setup;
  ArticulatedIcp icp(track_model, chain);
  const body::BodyPose truth = swim.PoseAt(Milliseconds(360));
  const PointSet data = testing::SampleData(model, truth, chain.matched, 11);
  VisibilityFitter fitter(icp, TrackerOptions{});
  FitResult fit = fitter.Fit(data, truth);
  EXPECT_FALSE(fitter.AnchorLost(fit));
  EXPECT_FALSE(fitter.AnchorLost(fit, &truth));
  body::BodyPose moved = truth;
  for (auto& w : moved.world_from_segment) w.translation.x() += 0.2;  // 20 cm in one frame
  EXPECT_TRUE(fitter.AnchorLost(fit, &moved));
  body::BodyPose turned = truth;
  for (auto& w : turned.world_from_segment) w.rotation = body::ExpSO3(Eigen::Vector3d(0, 0, 0.5)) * w.rotation;
  EXPECT_TRUE(fitter.AnchorLost(fit, &turned));
  fit.segments[body::kTorso].data_points = 3;  // the fit slid off the torso's points
  EXPECT_TRUE(fitter.AnchorLost(fit));
}

// With the pelvis jointed (nearer the model root than the torso) the torso stays the
// anchor when TrackerOptions::anchor names it: a torso without data is an anchor lost,
// while without the option only the pelvis anchors. An anchor outside the matched chain
// is refused.
TEST(Tracker, TorsoStaysTheAnchorOfAChainWithAJointedPelvis) {
  const SwimArmSetup setup;
  const auto& [swim, model, track_model, base] = setup;
  Chain chain = base;
  for (int s : {body::kPelvis, body::kHead}) chain.active[s] = chain.matched[s] = true;
  ArticulatedIcp icp(track_model, chain);
  const body::BodyPose truth = swim.PoseAt(Milliseconds(360));
  const PointSet data = testing::SampleData(model, truth, chain.matched, 11);
  TrackerOptions options;
  options.anchor = body::kTorso;
  VisibilityFitter fitter(icp, options);
  FitResult fit = fitter.Fit(data, truth);
  EXPECT_FALSE(fitter.AnchorLost(fit));
  fit.segments[body::kTorso].data_points = 3;
  EXPECT_TRUE(fitter.AnchorLost(fit));
  VisibilityFitter pelvis_anchored(icp, TrackerOptions{});
  EXPECT_FALSE(pelvis_anchored.AnchorLost(fit));
  options.anchor = body::kLeftHand;  // a passenger
  EXPECT_THROW(VisibilityFitter(icp, options), std::invalid_argument);
  options.anchor = body::kTorso;
  options.reacquire_turning = {body::kPelvis, body::kHead};
  EXPECT_NO_THROW(VisibilityFitter(icp, options));
  options.reacquire_turning = {body::kHumanoidSegmentCount};
  EXPECT_THROW(VisibilityFitter(icp, options), std::invalid_argument);
}

TEST(Tracker, ConstantVelocityPredictionExtrapolatesALink) {
  body::FrontCrawlMotion swim;
  const TrackModel track_model = BuildTrackModel(swim.model());
  ArticulatedIcp icp(track_model, Chain::FullBody(swim.model()));
  body::BodyPose a = swim.PoseAt(Duration{0}), b = a;
  for (auto& w : b.world_from_segment) w.translation += Eigen::Vector3d(0.01, 0, 0);
  const body::BodyPose c = PredictConstantVelocity(icp, a, b);
  for (std::size_t s = 0; s < c.world_from_segment.size(); ++s) {
    EXPECT_NEAR((c.world_from_segment[s].translation - a.world_from_segment[s].translation).x(), 0.02, 1e-9);
  }
}

// The demo take's NaN feet (make demo failed): the swim chain's passenger legs hang
// eight links below the hand root, and each frame's constant-velocity prediction took
// link rotations' transposes as inverses of matrices that had drifted off orthonormality
// by rounding, multiplying the drift by ~4.5 per frame: 1e-15 at frame 1, non-finite by
// frame 28. Here the prediction alone is iterated over 80 frames of a real crawl: every
// rotation must stay a rotation and every joint centre near the truth.
TEST(Tracker, RepeatedPredictionsStayRotationsAndFinite) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, TrackModelOptions{.points_per_square_metre = 500, .seed = 7});
  ArticulatedIcp icp(track_model, Chain::SwimArm(model));
  body::BodyPose before = swim.PoseAt(Milliseconds(0)), last = swim.PoseAt(Milliseconds(40));
  // Start from the drift a fit leaves behind (composed motions), not exact rotations.
  for (auto& w : last.world_from_segment) w.rotation = (w.rotation * body::ExpSO3(Eigen::Vector3d(0.3, -0.2, 0.1))) *
                                                       body::ExpSO3(Eigen::Vector3d(-0.3, 0.2, -0.1));
  double worst = 0;
  for (int f = 0; f < 80; ++f) {
    const body::BodyPose next = PredictConstantVelocity(icp, before, last);
    ASSERT_TRUE(IsFinite(next)) << "frame " << f;
    for (const auto& w : next.world_from_segment) {
      worst = std::max(worst, (w.rotation.transpose() * w.rotation - Eigen::Matrix3d::Identity()).norm());
    }
    ASSERT_LT(worst, 1e-9) << "frame " << f;
    // The passenger feet stay with the body (the legs' links are extrapolated too).
    for (int s : {body::kRightFoot, body::kLeftFoot}) {
      ASSERT_LT((next.world_from_segment[s].translation - next.world_from_segment[body::kTorso].translation).norm(), 2.0)
          << "frame " << f << " " << model.segments[s].name;
    }
    before = last;
    last = next;
  }
  std::printf("80 predictions: worst |R^T R - I| %.2g\n", worst);
}

// A frame fitting clearly worse than the recent ones (here: 20 mm noise on the data) is
// fitted again from the previous pose and from the root-only prediction, and the best
// fit is kept; retry_rms_ratio <= 0 turns this off.
TEST(Tracker, RetriesADoubtfulFrameAndKeepsTheBestFit) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model, TrackModelOptions{.points_per_square_metre = 2000, .seed = 7});
  const Chain chain = Chain::SwimArm(model);
  IcpOptions options;
  options.threads = 1;
  ArticulatedIcp icp(track_model, chain, options);
  std::vector<PointSet> frames;
  std::vector<body::BodyPose> truth;
  for (int f = 0; f < 4; ++f) {
    truth.push_back(swim.PoseAt(Milliseconds(200 + 40 * f)));
    body::SurfaceSamplingOptions sampling;
    sampling.points_per_square_metre = 3000;
    sampling.seed = 50 + f;
    PointSet data;
    std::mt19937 rng(f);
    std::normal_distribution<double> noise(0, f == 3 ? 0.02 : 0.0);
    for (const auto& p : body::SampleSurface(body::Pose(model, truth.back()), sampling)) {
      if (!chain.matched[p.segment]) continue;
      data.points_in_world.push_back(p.point_in_world + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
      data.normals_in_world.push_back(p.normal_in_world);
    }
    frames.push_back(std::move(data));
  }
  SequenceTracker tracker(icp);
  std::vector<FitResult> fits;
  for (int f = 0; f < 3; ++f) {
    fits.push_back(tracker.Next(frames[f], &truth[0]));
    EXPECT_EQ(tracker.last_attempts(), 1) << f;
  }
  const body::BodyPose predicted = PredictConstantVelocity(icp, fits[1].pose, fits[2].pose);
  const FitResult plain = icp.Fit(frames[3], predicted);
  const FitResult retried = tracker.Next(frames[3]);
  EXPECT_EQ(tracker.last_attempts(), 3);
  EXPECT_GT(retried.rms, 1.2 * fits[2].rms);
  EXPECT_LE(retried.rms, plain.rms + 1e-12);
  EXPECT_LT(testing::MaxJointError(model, retried.pose, truth[3], testing::kArmJoints), 0.03);

  TrackerOptions never;
  never.retry_rms_ratio = 0;
  SequenceTracker single(icp, never);
  for (int f = 0; f < 4; ++f) {
    single.Next(frames[f], &truth[0]);
    EXPECT_EQ(single.last_attempts(), 1) << f;
  }
  EXPECT_THROW(SequenceTracker(icp).Next(frames[0]), std::invalid_argument);
}

TEST(Tracker, NearestRotationProjectsOntoSo3) {
  const Eigen::Matrix3d r = body::ExpSO3(Eigen::Vector3d(0.4, -1.1, 0.7));
  Eigen::Matrix3d drifted = r;
  drifted(0, 1) += 1e-4;
  drifted(2, 0) -= 2e-4;
  const Eigen::Matrix3d p = NearestRotation(drifted);
  EXPECT_LT((p.transpose() * p - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  EXPECT_NEAR(p.determinant(), 1.0, 1e-14);
  EXPECT_LT((p - r).norm(), 3e-4);
  EXPECT_LT((NearestRotation(r) - r).norm(), 1e-14);
  // A reflection is turned into the nearest proper rotation, never returned.
  EXPECT_NEAR(NearestRotation(-Eigen::Matrix3d::Identity()).determinant(), 1.0, 1e-14);
}

}  // namespace
}  // namespace swimcap::track
