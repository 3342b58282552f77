#include "processing/track/tracker.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "common/body/motion.h"
#include "common/body/surface.h"

namespace swimcap::track {
namespace {

// A short crawl sequence of surface samples (no hull): 16 frames at 25 Hz (0.64 s, the
// downsweep and insweep of the right arm), the hand-rooted swim chain initialized from the
// ground truth of frame 0, then tracked.
TEST(Tracker, TracksACrawlSequenceOfSurfaceSamples) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model);
  const Chain chain = Chain::SwimArm(model);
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

}  // namespace
}  // namespace swimcap::track
