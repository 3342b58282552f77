#include "processing/track/tracker.h"

namespace swimcap::track {

body::BodyPose PredictConstantVelocity(const ArticulatedIcp& icp, const body::BodyPose& before,
                                       const body::BodyPose& last) {
  const auto& parent = icp.tree_parent();
  const int n = static_cast<int>(parent.size());
  auto link = [&](const body::BodyPose& pose, int s) {
    return parent[s] < 0 ? pose.world_from_segment[s]
                         : pose.world_from_segment[parent[s]].Inverse() * pose.world_from_segment[s];
  };
  std::vector<int> order;  // parents first
  std::vector<bool> placed(n, false);
  while (static_cast<int>(order.size()) < n) {
    for (int s = 0; s < n; ++s) {
      if (!placed[s] && (parent[s] < 0 || placed[parent[s]])) {
        placed[s] = true;
        order.push_back(s);
      }
    }
  }
  body::BodyPose predicted = last;
  for (int s : order) {
    // Links and their step are projected onto SO(3): the transposes taken as inverses
    // here would otherwise grow any rounding drift of the inputs by a factor of about 4
    // per frame (non-finite passenger feet after 28 frames of the demo take).
    Rigid3 l0 = link(before, s), l1 = link(last, s);
    l0.rotation = NearestRotation(l0.rotation);
    l1.rotation = NearestRotation(l1.rotation);
    Rigid3 step = l0.Inverse() * l1;
    step.rotation = NearestRotation(step.rotation);
    Rigid3 l2 = l1 * step;
    l2.rotation = NearestRotation(l2.rotation);
    Rigid3& w = predicted.world_from_segment[s];
    w = parent[s] < 0 ? l2 : predicted.world_from_segment[parent[s]] * l2;
    w.rotation = NearestRotation(w.rotation);
  }
  icp.Clip(predicted);
  return predicted;
}

std::vector<FitResult> TrackSequence(const ArticulatedIcp& icp, const std::vector<PointSet>& frames,
                                     const body::BodyPose& first_pose) {
  std::vector<FitResult> results;
  results.reserve(frames.size());
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const body::BodyPose start =
        f == 0   ? first_pose
        : f == 1 ? results[0].pose
                 : PredictConstantVelocity(icp, results[f - 2].pose, results[f - 1].pose);
    results.push_back(icp.Fit(frames[f], start));
  }
  return results;
}

}  // namespace swimcap::track
