#include "processing/track/tracker.h"

#include <algorithm>
#include <stdexcept>

namespace swimcap::track {

body::BodyPose PredictConstantVelocity(const ArticulatedIcp& icp, const body::BodyPose& before,
                                       const body::BodyPose& last, bool root_only) {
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
    if (root_only && parent[s] >= 0) step = Rigid3{};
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

SequenceTracker::SequenceTracker(const ArticulatedIcp& icp, TrackerOptions options)
    : icp_(icp), options_(options) {
  if (options_.rms_window < 1) throw std::invalid_argument("TrackerOptions: rms_window must be >= 1");
}

namespace {
int Lost(const FitResult& fit) {
  int lost = 0;
  for (const auto& s : fit.segments) lost += s.lost ? 1 : 0;
  return lost;
}
double Score(const FitResult& fit) { return fit.rms + 0.01 * Lost(fit); }
}  // namespace

FitResult SequenceTracker::Next(const PointSet& data, const body::BodyPose* first_pose) {
  last_attempts_ = 1;
  if (history_.empty()) {
    if (first_pose == nullptr) throw std::invalid_argument("SequenceTracker::Next: the first frame needs a start pose");
    FitResult fit = icp_.Fit(data, *first_pose);
    history_ = {fit.pose};
    accepted_rms_ = {fit.rms};
    last_lost_ = Lost(fit);
    return fit;
  }
  const body::BodyPose& last = history_.back();
  const body::BodyPose predicted =
      history_.size() == 1 ? last : PredictConstantVelocity(icp_, history_.front(), last);
  FitResult best = icp_.Fit(data, predicted);
  std::vector<double> window(accepted_rms_.begin(), accepted_rms_.end());
  std::nth_element(window.begin(), window.begin() + static_cast<long>(window.size() / 2), window.end());
  const double bound = options_.retry_rms_ratio * window[window.size() / 2];
  const bool bad = options_.retry_rms_ratio > 0 && (best.rms > bound || Lost(best) > last_lost_);
  bool accepted = !bad;
  if (bad) {
    std::vector<body::BodyPose> retries = {last};
    if (history_.size() == 2) retries.push_back(PredictConstantVelocity(icp_, history_.front(), last, true));
    double best_score = Score(best);
    for (const auto& start : retries) {
      FitResult fit = icp_.Fit(data, start);
      ++last_attempts_;
      if (Score(fit) < best_score) {
        best_score = Score(fit);
        best = std::move(fit);
      }
    }
    accepted = best.rms <= bound;
  }
  last_lost_ = Lost(best);
  if (accepted) {
    history_.push_back(best.pose);
    if (history_.size() > 2) history_.erase(history_.begin());
    accepted_rms_.push_back(best.rms);
    while (static_cast<int>(accepted_rms_.size()) > options_.rms_window) accepted_rms_.pop_front();
  } else {
    history_ = {best.pose};  // no velocity from a doubtful fit
  }
  return best;
}

std::vector<FitResult> TrackSequence(const ArticulatedIcp& icp, const std::vector<PointSet>& frames,
                                     const body::BodyPose& first_pose, TrackerOptions options) {
  SequenceTracker tracker(icp, options);
  std::vector<FitResult> results;
  results.reserve(frames.size());
  for (const PointSet& frame : frames) results.push_back(tracker.Next(frame, &first_pose));
  return results;
}

}  // namespace swimcap::track
