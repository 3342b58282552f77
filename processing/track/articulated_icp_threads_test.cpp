// The articulated ICP's threads: its matching and normal equations run on a worker pool
// shared by every solver of a thread count. Its own small test so that the TSan preset
// runs it (processing/track_icp is too slow under the sanitizers).
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "common/body/humanoid.h"
#include "common/body/motion.h"
#include "processing/track/articulated_icp.h"
#include "processing/track/icp_test_support.h"

namespace swimcap::track {
namespace {

using body::BodyPose;
using testing::kArmJoints;
using testing::MaxJointError;

const TrackModelOptions kSparse{.points_per_square_metre = 1000, .seed = 7};

// Matching and the normal equations run in fixed blocks merged in block order: the fit
// is bit for bit the same for any thread count (a take tracked with --workers 1 or 2
// gives the same trajectories), and solvers running at once share one pool.
TEST(ArticulatedIcp, FitIsTheSameForAnyThreadCount) {
  const testing::SwimArmScene scene(kSparse, 300, 31, 3000, 4, 8, 20);
  const TrackModel& track_model = scene.track_model;
  const Chain& chain = scene.chain;
  const PointSet& data = scene.data;
  const BodyPose& start = scene.start;
  std::vector<FitResult> fits;
  for (int threads : {1, 2, 3}) {
    IcpOptions options;
    options.threads = threads;
    fits.push_back(ArticulatedIcp(track_model, chain, options).Fit(data, start));
  }
  // Two solvers of the same thread count, from two threads at once.
  IcpOptions two;
  two.threads = 2;
  const ArticulatedIcp a(track_model, chain, two), b(track_model, chain, two);
  FitResult from_a, from_b;
  std::thread other([&] { from_a = a.Fit(data, start); });
  from_b = b.Fit(data, start);
  other.join();
  fits.push_back(from_a);
  fits.push_back(from_b);
  for (std::size_t k = 1; k < fits.size(); ++k) {
    EXPECT_EQ(fits[k].iterations, fits[0].iterations) << k;
    EXPECT_EQ(fits[k].rms, fits[0].rms) << k;
    for (int s = 0; s < body::kHumanoidSegmentCount; ++s) {
      EXPECT_EQ(fits[k].pose.world_from_segment[s].translation, fits[0].pose.world_from_segment[s].translation)
          << k << " segment " << s;
      EXPECT_EQ(fits[k].pose.world_from_segment[s].rotation, fits[0].pose.world_from_segment[s].rotation)
          << k << " segment " << s;
    }
  }
  EXPECT_LT(MaxJointError(scene.model, fits[0].pose, scene.truth_pose, kArmJoints), 0.003);
}

}  // namespace
}  // namespace swimcap::track
