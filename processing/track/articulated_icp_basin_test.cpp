// The swim-arm basin table (reported in docs/processing.md): how far off the start may be
// and still converge. Labelled slow: 16 fits, minutes under unoptimized ASan.
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "common/body/motion.h"
#include "processing/track/icp_test_support.h"

namespace swimcap::track {
namespace {

using body::BodyPose;
using body::Posture;
using testing::kArmJoints;
using testing::MaxJointError;
using testing::Perturb;
using testing::SampleData;

TEST(ArticulatedIcpBasin, SwimArmStartErrorsThatStillConverge) {
  body::FrontCrawlMotion swim;
  const auto& model = swim.model();
  const TrackModel track_model = BuildTrackModel(model);
  const Chain chain = Chain::SwimArm(model);
  EXPECT_EQ(chain.root, body::kRightHand);
  ArticulatedIcp icp(track_model, chain);
  EXPECT_EQ(icp.tree_parent()[body::kRightForearm], body::kRightHand);
  EXPECT_EQ(icp.tree_parent()[body::kTorso], body::kRightUpperArm);
  std::mt19937 rng(5);
  const std::vector<int> arm = {body::kRightUpperArm, body::kRightForearm, body::kRightHand, body::kTorso};
  // Basin: every arm joint and the torso joint turned by `deg` about a random axis, the
  // pelvis shifted by `mm` (and turned by 0.3 deg): the hand-rooted chain starts this far
  // off. Cells: max shoulder/elbow/wrist error before -> after the fit (2 poses each).
  std::printf("swim arm basin: start -> final max joint-centre error (mm)\n");
  std::printf("  deg\\mm            0                30\n");
  for (double degrees : {0.0, 5.0, 10.0, 20.0}) {
    std::printf("  %5.0f", degrees);
    for (double mm : {0.0, 30.0}) {
      double worst = 0, start_worst = 0;
      for (int k = 0; k < 2; ++k) {
        const Posture truth = swim.PostureAt(Milliseconds(200 + 550 * k));
        const BodyPose truth_pose = body::ForwardKinematics(model, truth);
        const PointSet data = SampleData(model, truth_pose, chain.matched, 10 + k);
        const BodyPose start = body::ForwardKinematics(model, Perturb(truth, arm, degrees, mm, rng));
        const FitResult fit = icp.Fit(data, start);
        worst = std::max(worst, MaxJointError(model, fit.pose, truth_pose, kArmJoints));
        start_worst = std::max(start_worst, MaxJointError(model, start, truth_pose, kArmJoints));
      }
      std::printf("  %6.1f -> %6.1f", 1e3 * start_worst, 1e3 * worst);
      if ((degrees <= 10 && mm == 0) || degrees <= 5) {
        EXPECT_LT(worst, 0.002) << degrees << " deg " << mm << " mm";
      }
    }
    std::printf("\n");
  }
}

}  // namespace
}  // namespace swimcap::track
