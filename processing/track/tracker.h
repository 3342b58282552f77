// Frame-to-frame tracking: each frame's fit starts from the previous result advanced by a
// constant-velocity prediction of every link (parent_from_segment in the re-rooted tree).
// A fit that comes out clearly worse than the recent frames (residual above
// retry_rms_ratio x their median, or a matched segment newly lost) is retried from the
// previous pose without the velocity, and from the prediction of the root alone (the
// links kept), and the best of the fits by residual (+ 10 mm per lost segment) is kept;
// a frame still worse than that bound does not feed the velocity of the next.
#pragma once

#include <deque>
#include <optional>
#include <vector>

#include "processing/track/articulated_icp.h"

namespace swimcap::track {

struct TrackerOptions {
  /// Retry a frame whose data-to-model RMS exceeds this times the median of the last
  /// accepted frames (<= 0: never retry).
  double retry_rms_ratio = 1.2;
  int rms_window = 7;  ///< accepted frames in that median, >= 1
};

class SequenceTracker {
 public:
  /// `icp` must outlive the tracker.
  explicit SequenceTracker(const ArticulatedIcp& icp, TrackerOptions options = {});
  /// Fits the next frame. The first frame is fitted from `first_pose` (required then,
  /// ignored later).
  FitResult Next(const PointSet& data, const body::BodyPose* first_pose = nullptr);
  /// Fits of the last frame tried (1 = no retry).
  int last_attempts() const { return last_attempts_; }

 private:
  const ArticulatedIcp& icp_;
  TrackerOptions options_;
  std::vector<body::BodyPose> history_;  ///< up to two poses feeding the prediction
  std::deque<double> accepted_rms_;
  int last_attempts_ = 0;
  int last_lost_ = 0;  ///< lost segments of the previous frame
};

/// Tracks `frames` in order starting from `first_pose` (manual initialization, e.g. a
/// posture file) with a SequenceTracker: frame 0 is fitted from first_pose, frame 1 from
/// fit 0, later frames from the constant-velocity prediction of the two previous fits.
std::vector<FitResult> TrackSequence(const ArticulatedIcp& icp, const std::vector<PointSet>& frames,
                                     const body::BodyPose& first_pose, TrackerOptions options = {});

/// The constant-velocity prediction: link k of the result is L1 * (L0^-1 * L1) with
/// L0, L1 the links of `before` and `last`; rotations projected onto SO(3) (see
/// NearestRotation), clipped to the chain's limits. With `root_only`, only the root is
/// extrapolated and every other link is that of `last`.
body::BodyPose PredictConstantVelocity(const ArticulatedIcp& icp, const body::BodyPose& before,
                                       const body::BodyPose& last, bool root_only = false);

}  // namespace swimcap::track
