// Frame-to-frame tracking: each frame's fit starts from the previous result advanced by a
// constant-velocity prediction of every link (parent_from_segment in the re-rooted tree).
#pragma once

#include <vector>

#include "processing/track/articulated_icp.h"

namespace swimcap::track {

/// Tracks `frames` in order starting from `first_pose` (manual initialization, e.g. a
/// posture file). Frame 0 is fitted from first_pose, frame 1 from fit 0, later frames
/// from the constant-velocity prediction of the two previous fits.
std::vector<FitResult> TrackSequence(const ArticulatedIcp& icp, const std::vector<PointSet>& frames,
                                     const body::BodyPose& first_pose);

/// The constant-velocity prediction: link k of the result is L1 * (L0^-1 * L1) with
/// L0, L1 the links of `before` and `last`; rotations projected onto SO(3) (see
/// NearestRotation), clipped to the chain's limits.
body::BodyPose PredictConstantVelocity(const ArticulatedIcp& icp, const body::BodyPose& before,
                                       const body::BodyPose& last);

}  // namespace swimcap::track
