// Frame-to-frame tracking: each frame's fit starts from the previous result advanced by a
// constant-velocity prediction of every link (parent_from_segment in the re-rooted tree).
// A fit that comes out clearly worse than the recent frames (residual above
// retry_rms_ratio x their median, or a matched segment newly lost) is retried, when it
// was predicted with a velocity, from the previous pose without it and from the
// prediction of the root alone (the links kept) (without a velocity the prediction is the
// previous pose, and a fit from it the one just made), and the best of the fits by
// residual (+ 10 mm per lost segment) is kept;
// a frame still worse than that bound does not feed the velocity of the next.
//
// Out of view: a matched segment of the chain that no data reaches (fewer than
// min_visible_points hull points nearest to it at the start pose, or after the fit) is
// out of view in that frame (the swim arm's forearm and hand above the water in the
// recovery): it is neither matched nor moved by the fit, rides with its tree parent at
// its predicted link, and is flagged `out_of_view`. The chain is re-rooted at the
// visible active segment nearest the model's root when its root is out of view (the
// torso for a hand-rooted swim arm). While segments are out of view, frames try to
// re-acquire them (every frame, or after a search that returned nothing only once the
// unexplained data grew or reacquire_backoff frames passed): each re-acquisition
// posture's links for those segments (the crawl's template postures) put on the fitted
// visible part, a fit each of the whole chain, and the best kept when it fits the
// returned segments (residual <= lost_rms, enough points) and explains the data better
// (Explain().rms at least reacquire_gain lower) with data of its own (at least half of
// each returned segment's points were unexplained before).
#pragma once

#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "processing/track/articulated_icp.h"

namespace swimcap::track {

/// A half-space a tracked limb keeps to, in one segment's frame: the swim arm's elbow and
/// wrist stay on their own side of the torso's sagittal plane, at most max_crossing past
/// it (a crawl's pull brings the hand under the body, never to the other shoulder; the
/// sim's crawl keeps the wrist 5 cm on its own side). A limited segment whose origin or
/// whose children's origins (its joint centres) lie beyond is out of view in that fit,
/// and a re-acquisition that puts it there is not taken: the other arm's hull points
/// (rigid with the torso in the swim chain, so explained by nothing) once drew the right
/// arm across the body for 13 sets, 0.5-0.9 m off and flagged as tracked.
struct Workspace {
  int segment = -1;  ///< the frame of the plane (the torso); < 0 = no limit
  Eigen::Vector3d point_in_segment = Eigen::Vector3d::Zero();   ///< a point of the plane
  Eigen::Vector3d normal_in_segment = Eigen::Vector3d::UnitX();  ///< unit, toward the limb's side
  double max_crossing = 0.15;  ///< m past the plane, >= 0
  std::vector<int> limited;    ///< segments checked (the arm's upper arm, forearm and hand)
  /// Hinges among them: a segment whose joint folds tighter than min_fold (the angle at its
  /// origin between its parent's and its child's origins: the elbow between shoulder and
  /// wrist, pi = straight) is out of view with its limited children. A folded-back forearm
  /// (elbow 4-33 deg) explained the entering arm's data on three demo-like takes while the
  /// sim's crawl keeps the elbow at 50-158 deg; a human elbow flexes to about 145 deg
  /// clinical, 35 deg here.
  std::vector<int> hinges;
  double min_fold = 0.70;  ///< rad (40 deg), [0, pi)
};

/// The swim arm's workspace (see Workspace) for a humanoid-like model: the plane halfway
/// between the shoulders, normal toward `right` or left; the elbow a hinge.
/// Throws std::invalid_argument when the model lacks torso or arm segments.
Workspace SwimArmWorkspace(const body::BodyModel& model, bool right, double max_crossing = 0.15);

struct TrackerOptions {
  /// Where the tracked limb may be (default: anywhere).
  Workspace workspace;
  /// Retry a frame whose data-to-model RMS exceeds this times the median of the last
  /// accepted frames (<= 0: never retry).
  double retry_rms_ratio = 1.2;
  int rms_window = 7;  ///< accepted frames in that median, >= 1
  /// Out-of-view handling (see above); off = every chain segment is always fitted.
  bool out_of_view = true;
  /// Fit every frame with the chain re-rooted at its visible moving segment nearest the
  /// model root (the torso for the swim arm) instead of the chain's own root.
  bool proximal_root = false;
  /// A matched chain segment with fewer data points than this is out of view, >= 1 ...
  int min_visible_points = 20;
  /// ... or with fewer than this fraction of its typical count (median of its last
  /// visible frames): a hand half out of the water no longer steers the chain, [0, 1).
  double visible_fraction = 0.4;
  /// ... or with more than this fraction of its model surface outside the carving volume
  /// (IcpOptions::observed) at the start pose: an arm reaching past the volume's end is
  /// not fitted to the head's data near it. The chain's segment nearest the model root
  /// (the swim arm's torso) is exempt: the chain is anchored there. (0, 1]; 1 = off.
  double max_outside_fraction = 0.5;
  /// Poses (world_from_segment of every segment) whose links re-acquire out-of-view
  /// segments; empty = no re-acquisition search (the start pose's links are still tried).
  std::vector<body::BodyPose> reacquire_poses;
  /// Re-acquisition is accepted when the whole-body explained RMS drops by this, m.
  double reacquire_gain = 0.0005;
  /// ... and when at least half the data points of each returned segment were farther
  /// than this from the whole body before (new data, not the visible part's), m.
  double new_data_distance = 0.03;
  /// ... and when no visible matched segment moved more than these from its fitted pose
  /// (rad, m): re-acquisition adds segments, it does not re-place the visible part.
  double reacquire_max_rotation = 0.26;  // 15 deg
  double reacquire_max_translation = 0.05;
  /// ... except the turn of these segments (the swim chain's jointed pelvis and head: a
  /// candidate's fit turns them about their weakly seen long axes, and with the bound one
  /// demo take's arm was never re-acquired at its second entry, 28 sets out of view).
  std::vector<int> reacquire_turning;
  /// Re-acquisition may return some of the out-of-view segments (those nearest the
  /// visible part that fit) and leave the rest out of view; the chain's end (the swim
  /// arm's hand) only when it lies mostly outside the carving volume (max_outside_fraction)
  /// at the candidate's pose, since a hand in the water that does not fit says its forearm
  /// returned on a phantom. On for the swim chains (an arm whose hand is past the volume's
  /// end: the demo take's torso and shoulder stay within 5 / 45 mm with it, 78 mm / half
  /// coverage without); off for gait, where it cost the sim gait test 0.5 deg of hip
  /// flexion.
  bool partial_reacquire = false;
  /// Screening: every re-acquisition start is first fitted for this many iterations and
  /// only the reacquire_candidates best (by explained RMS) are fitted in full and tested
  /// (0 = every start fitted in full). Nine full fits per frame of an arm out of view were
  /// 65 % of the demo take's tracking time.
  int reacquire_screen_iterations = 6;
  int reacquire_candidates = 2;  ///< >= 1
  /// Before screening, the starts are ranked by how near their re-placed segments lie to
  /// data (out-of-view segments to the data the visible body leaves unexplained, a
  /// re-placed limb to any), and only this many best are screened (0 = every start).
  /// 6 of the 17 crawl starts: six takes' tracking 9-22 % faster, silent > 50 mm elbow /
  /// wrist sets 36 / 61 -> 21 / 50 (docs/processing.md).
  int reacquire_prescreen = 6;  ///< >= 0
  /// Back-off: after a search that returned nothing, the next this many frames search
  /// again only when the data the visible body leaves unexplained has grown by
  /// reacquire_growth or the out-of-view segments changed (an arm above the water leaves
  /// the same few splash points unexplained frame after frame; an arm entering the water
  /// adds its own). 0 = search every frame.
  int reacquire_backoff = 3;  ///< >= 0
  double reacquire_growth = 1.25;  ///< >= 1
  /// A fit whose anchor (the chain's segment nearest the model root) moved more than this
  /// from the previous frame is doubtful (retried; the least moved kept), m and rad: a
  /// swimmer's trunk moves 1-8 cm per frame at 25 Hz (0.25-2 m/s).
  double max_anchor_step = 0.12;
  /// The anchor segment when it is not the chain's matched moving segment nearest the
  /// model root (< 0): every matched moving segment up to its anatomical depth anchors
  /// (the swim chain's torso with a jointed pelvis: pelvis and torso).
  int anchor = -1;
  double max_anchor_turn = 0.35;  // 20 deg
};

/// Fits of one frame with the out-of-view handling (used by SequenceTracker and the
/// automatic start); caches one solver per visible subset.
class VisibilityFitter {
 public:
  /// `icp` must outlive the fitter.
  VisibilityFitter(const ArticulatedIcp& icp, TrackerOptions options);
  ~VisibilityFitter();
  /// Fits from `start` with the segments that data reaches; out-of-view segments flagged.
  /// Segments in `held` (out of view in the previous frame) stay out of view here however
  /// many points reach them: they return only through Reacquire, which checks that they
  /// explain data of their own.
  /// use_workspace = false: TrackerOptions::workspace does not take segments out of view.
  FitResult Fit(const PointSet& data, const body::BodyPose& start, const std::vector<bool>* held = nullptr,
                bool use_workspace = true);
  /// What a Reacquire call did.
  struct Search {
    bool searched = false;  ///< candidates were fitted
    int unexplained = 0;  ///< data points farther than new_data_distance from the visible body
  };
  /// When `current` has out-of-view segments: the re-acquisition search (see above);
  /// returns true and replaces `current` when a candidate is accepted. No search when
  /// fewer than max(min_visible_points, min_unexplained) data points are unexplained.
  bool Reacquire(const PointSet& data, FitResult& current, int min_unexplained = 0, Search* search = nullptr);
  /// Out-of-view matched segments of a fit.
  static int OutOfView(const FitResult& fit);
  /// Whether a fit lost the chain's anchor: a matched segment nearest the model root (the
  /// swim arm's torso, the gait pelvis) lost or reached by fewer than min_visible_points
  /// data points (the fit has left the body; its residual, over no data, can be 0), or,
  /// given the previous frame's pose, moved from it by more than max_anchor_step /
  /// max_anchor_turn (a trunk does not jump between frames).
  bool AnchorLost(const FitResult& fit, const body::BodyPose* previous = nullptr) const;
  /// Records the data points of the visible segments of an accepted fit (the typical
  /// counts of visible_fraction).
  void Accept(const FitResult& fit);

 private:
  const ArticulatedIcp& SolverFor(const std::vector<bool>& visible, bool all_active);
  /// Visibility from the data points nearest to each segment at the start pose.
  std::vector<bool> Visible(const ArticulatedIcp::Explained& at_start) const;
  const ArticulatedIcp& icp_;
  TrackerOptions options_;
  std::vector<int> depth_;  ///< anatomical depth of each segment (root 0)
  std::vector<std::deque<int>> typical_;  ///< per segment: data points of its last visible frames
  int proximal_depth_ = 0;  ///< depth of the chain's moving matched segment nearest the root
  int Threshold(int s) const;
  /// Whether segment s is limited by options_.workspace and one of its joint centres at
  /// `pose` lies beyond it.
  bool OutsideWorkspace(const body::BodyPose& pose, int s) const;
  std::vector<bool> limited_;  ///< per segment: in options_.workspace.limited
  std::vector<bool> hinge_;    ///< per segment: in options_.workspace.hinges
  std::vector<bool> turning_;  ///< per segment: in options_.reacquire_turning
  std::vector<std::vector<int>> children_;  ///< anatomical children of each segment
  std::map<std::vector<bool>, std::unique_ptr<ArticulatedIcp>> solvers_;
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
  /// Re-acquisition searches so far (candidates fitted), and those accepted.
  int reacquire_searches() const { return searches_; }
  int reacquired() const { return reacquired_; }

 private:
  void Hold(const FitResult& fit);
  const ArticulatedIcp& icp_;
  TrackerOptions options_;
  VisibilityFitter fitter_;
  std::vector<body::BodyPose> history_;  ///< up to two poses feeding the prediction
  std::deque<double> accepted_rms_;
  int last_attempts_ = 0;
  int last_lost_ = 0;  ///< lost segments of the previous frame
  std::vector<bool> held_;  ///< segments out of view in the previous frame
  // Back-off after a search that returned nothing (TrackerOptions::reacquire_backoff).
  int searches_ = 0, reacquired_ = 0;
  int backoff_left_ = 0;  ///< frames it still holds
  int backoff_unexplained_ = 0;  ///< unexplained points of that search
  std::vector<bool> backoff_unseen_;  ///< out-of-view segments of that search
  bool ReacquireWithBackoff(const PointSet& data, FitResult& fit);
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
