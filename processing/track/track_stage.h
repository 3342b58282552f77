// The track stage over a take: hull point sets per frame in, segment poses, joint centres
// and fit reports out (docs/processing.md "track").
//
// Input (what the hull stage writes): <hulls_dir>/frame_NNNNNN.points.ply (surface
// vertices with normals; frame_NNNNNN.ply meshes are used when no .points.ply exist).
// Frames are tracked in increasing frame number; each frame starts from the previous fit
// advanced by a constant-velocity prediction.
//
// Output in <out_dir>/:
//   model.json   the body model used (joints file, common/body/joints_file.h)
//   poses.csv    frame,segment,rx,ry,rz,tx,ty,tz   world_from_segment per frame and
//                segment: rotation vector (rad) and translation (m); the layout of the
//                simulator's segments.csv with the frame number in place of the time
//   joints.csv   frame,joint,x,y,z                 joint centres in the world, m
//   fit.csv      frame,segment,matched,rms_mm,correspondences,lost,kept,out_of_view
//                residual per segment (data-to-model RMS), the lost-fit flag (also the
//                swim arm's hand above hand_lost_rms),
//                whether the segment kept its predicted pose (too few correspondences
//                or a non-finite solve; such a segment is also lost) and whether it was
//                out of view (no data reached it: not fitted, its pose is a carried
//                prediction, not a measurement; tracker.h)
//   track.csv    frame,points,iterations,converged,rms_mm,lost_segments,kept_segments,
//                low_confidence,attempts,out_of_view_segments,ms
//                one row per frame; *_segments are ';'-separated names; low_confidence
//                is 1 when a segment kept its prediction; attempts = fits tried (> 1:
//                retried, tracker.h). Poses are always finite.
//   chain.csv    segment,joint,active,matched   the chain tracked (1/0 flags); the
//                kinematics stage compares the joints of active segments by default
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "processing/track/articulated_icp.h"
#include "processing/track/tracker.h"

namespace swimcap::processing::track {

struct TrackStageOptions {
  std::string hulls_dir;   ///< hull stage output (frame_NNNNNN.points.ply), required
  std::string out_dir;     ///< created if missing, required
  std::string model_path;  ///< joints file (JSON); "" = the default humanoid (1.80 m)
  /// Chain: "swim-right" / "swim-left" (hand root, arm + torso), "gait" (pelvis root,
  /// legs) or "full" (every segment, pelvis root).
  std::string chain = "swim-right";
  /// Swim chains: also match the pelvis and the head (rigid passengers of the torso), so
  /// the torso's slide along its own long axis is pinned by the body's ends.
  bool match_pelvis_head = false;
  /// Swim chains, with match_pelvis_head: the pelvis and head turn at the lumbar and neck
  /// joints (active links within IcpOptions::trunk_angle_limits) instead of riding rigid
  /// with the torso. A crawl rolls the pelvis about +-16 deg and the head about +-24 deg
  /// relative to the torso; held rigid, their points rolled the torso up to 17 deg the
  /// wrong way (the shoulder 40-60 mm off).
  bool pelvis_head_joints = false;
  /// Swim chains: the tracked arm's hand is reported lost (fit.csv, track.csv) when its
  /// residual RMS exceeds this, m, instead of icp.lost_rms (0 = icp.lost_rms). The hull
  /// wraps a tracked hand within 9-15 mm; at the arm's exit from the water the hand settles
  /// on the hull below the surfacing hand (30-38 mm, the wrist 80-330 mm off) and was
  /// reported as tracked. The tracker's own decisions (retries, re-acquisition, start
  /// scores) keep icp.lost_rms: with the hand lost at 30 mm there, the elbow tracked worse.
  double hand_lost_rms = 0.03;
  /// Swim chains: a prior on the arm's elbow and wrist (IcpOptions::start_stiffness, per
  /// squared radian of their turn away from the fit's start): a frame's fit starts at the constant-velocity prediction, a re-acquisition at a
  /// template posture. The hull's phantoms above the arm in the pull and under it at the
  /// exit had drawn the forearm and hand 90-470 mm off for 2-4 sets per stroke; 0 = none.
  double motion_prior = 0.00025;
  /// Swim chains: how far the arm's elbow and wrist may cross the torso's midline toward
  /// the other side, m (track::Workspace); < 0 = no limit.
  double midline_crossing = 0.15;
  /// Swim chains: the tightest the elbow may fold, deg between upper arm and forearm
  /// (track::Workspace::min_fold; 180 = straight), [0, 180); with midline_crossing < 0 off too.
  double min_elbow_angle = 40;
  /// First-frame pose: a CSV of segment,rx,ry,rz,tx,ty,tz rows (world_from_segment; a
  /// leading time or frame column, as in the simulator's segments.csv or our poses.csv,
  /// is accepted and the rows of its first value are used). "" = automatic: the model's
  /// reference posture (prone for swim chains, upright otherwise) placed on the first
  /// hull's principal axes, each of the candidate headings fitted, the best kept.
  std::string init_pose_path;
  /// The world's up direction (unit after normalising), for the automatic start of swim
  /// chains: only prone candidates are tried (the pool rigs' world has z up, water
  /// surface z = 0).
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  /// Automatic start only: a second opinion at this frame (position in the frame range;
  /// 0 = none). The automatic start is run again there; when its placement explains that
  /// frame's data better than the tracked fit by start_check_gain (the explained RMS, + 10 mm
  /// per lost segment) and puts the torso more than TrackerOptions::max_anchor_step away, the
  /// first frame's start was wrong: the frames before are tracked backward from the new
  /// start and the rest forward. One take's first hull held the arm reaching forward, and
  /// its start put the torso 0.25 m ahead for 17 sets; a start on any of its frames 3-10 was
  /// right.
  int start_check_frame = 8;
  double start_check_gain = 0.003;  ///< m
  /// ... and when the torso's steps from the first frame to start_check_frame differ from
  /// their median by more than this (m; 0 = not checked), those frames are tracked again
  /// backward from that frame's fit: a wrong start the tracking recovered from by then (the
  /// arm's motion prior brings the body back within a few frames).
  double start_check_step = 0.05;
  int first_frame = -1;  ///< frames [first, last] only; -1 = no bound
  int last_frame = -1;
  int workers = 0;  ///< ICP threads; 0 = hardware threads (at most 8)
  /// Hull points are thinned to one per cell of this grid before fitting, m (0 = all).
  double data_spacing = 0.015;
  /// The box the hulls were carved in (the hull stage's voxel grid bounds). Set, hull
  /// points within volume_margin of its faces are dropped (the caps that close a hull
  /// where the body crosses the box: the water surface, the ends of the volume) and the
  /// model's points outside the box less that margin are not matched to data (a swimmer
  /// leaving the volume is not pulled back into it). Unset = no volume (hull points
  /// everywhere are body).
  std::optional<Eigen::AlignedBox3d> volume;
  double volume_margin = 0.015;  ///< m, >= 0 (1.5 voxels of the default 1 cm)
  /// Solver (threads overridden by workers). Default lost_rms here is 40 mm, not 25: a
  /// 6-camera hull over-approximates the body, and on correctly tracked sim swim frames
  /// the upper arm's residual reaches 32 mm (the hull fills the armpit).
  ::swimcap::track::IcpOptions icp = [] {
    ::swimcap::track::IcpOptions o;
    o.lost_rms = 0.04;
    return o;
  }();
  ::swimcap::track::TrackModelOptions model_sampling;  ///< model surface density
  ::swimcap::track::TrackerOptions tracker;            ///< retries of doubtful frames
  void Check() const;  ///< throws OptionsError naming the option
};

struct TrackStageSummary {
  int frames = 0;
  int diverged = 0;               ///< frames where a matched segment lost its fit
  int low_confidence = 0;         ///< frames where a segment kept its predicted pose
  int retried = 0;                ///< frames fitted again from other starts (tracker.h)
  int out_of_view = 0;            ///< frames with a chain segment out of view (tracker.h)
  int reacquire_searches = 0;     ///< re-acquisition searches (tracker.h)
  int reacquired = 0;             ///< ... of them accepted
  bool restarted = false;         ///< the second opinion (start_check_frame) replaced the start
  double mean_rms_mm = 0;         ///< mean data-to-model RMS over frames, mm
  double mean_ms_per_frame = 0;   ///< fitting time only (no file I/O)
};

/// Runs the stage; progress and per-frame warnings on `log` (nullptr: silent). Throws
/// InputError (file and field named) on bad input, OptionsError on bad options.
TrackStageSummary RunTrackStage(const TrackStageOptions& options, std::FILE* log);

/// Reads a pose CSV (see init_pose_path) for `model`. Throws InputError naming the file,
/// line and segment when a segment is unknown or missing.
body::BodyPose ReadPoseCsv(const std::string& path, const body::BodyModel& model);
/// Every pose of a pose CSV keyed by its leading column (frame or time; 0 without one),
/// e.g. the stage's poses.csv. Same errors as ReadPoseCsv.
std::map<std::int64_t, body::BodyPose> ReadPoseSequenceCsv(const std::string& path, const body::BodyModel& model);

/// The chain called `name` (see TrackStageOptions::chain); throws OptionsError.
::swimcap::track::Chain ChainByName(const std::string& name, const body::BodyModel& model);

}  // namespace swimcap::processing::track
