// Articulated ICP (DESIGN.md "track"): fits the body model to a point set of one frame.
//
// Model: surface points fixed in each segment frame (sampled once from the model's
// primitives). Chain: any segment as root (6 DOF in the world) and any subset of segments
// active (6 DOF relative to their parent in the tree re-rooted at the root: rotation about
// the shared joint centre plus a small joint translation); inactive segments ride rigidly
// on their parent in the re-rooted tree.
//
// Each iteration matches points (data-to-model, model-to-data or both) through KD-trees
// (nanoflann), then takes Levenberg-Marquardt steps on point-to-plane + point-to-point
// residuals with a Huber loss. Increments are world-frame twists per link: a point x of
// segment s moves by sum over active ancestors k of (w_k x (x - c_k) + v_k), c_k the
// pivot (joint centre) of link k, so the Jacobian is analytic and the normal equations
// have 6 x (active links) unknowns (<= 90): a small dense LM solved with Eigen is exact
// and cheaper than a general solver's per-residual bookkeeping. Joint translations are
// held by a soft spring (limit per joint, relaxed at the shoulders as in the reference
// study) and clipped to the limit; joint angles outside their limits are pulled back by a
// soft penalty and clipped after every iteration.
#pragma once

#include <array>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/body/body_model.h"
#include "common/camera.h"
#include "processing/io/point_kdtree.h"

namespace swimcap::processing::io {
class WorkerPool;
}  // namespace swimcap::processing::io

namespace swimcap::track {

/// Surface points of the model, fixed in their segment frames.
struct TrackModel {
  const body::BodyModel* body = nullptr;  ///< not owned; must outlive the TrackModel
  std::vector<Eigen::Vector3d> point_in_segment;
  std::vector<Eigen::Vector3d> normal_in_segment;  ///< unit, outward
  std::vector<int> segment;                        ///< label of each point
};

struct TrackModelOptions {
  double points_per_square_metre = 4000;  ///< sample density (4000 ~ 1.6 cm spacing), > 0
  std::uint64_t seed = 7;                 ///< sampling seed
};

/// Samples every segment's primitives in the rest posture. Points inside the segment's
/// own other primitives or inside an adjacent segment's primitives (joint overlaps, never
/// visible) are dropped.
TrackModel BuildTrackModel(const body::BodyModel& model, const TrackModelOptions& options = {});

/// Which segments move and from where the chain hangs.
struct Chain {
  int root = 0;                  ///< segment with 6 DOF in the world
  std::vector<bool> active;      ///< per segment: 6 DOF relative to its parent (root: always)
  std::vector<bool> matched;     ///< per segment: its model points take part in matching
  /// Swim arm (reference study): hand root -> forearm -> upper arm -> torso active; head,
  /// the other arm, pelvis and legs rigid with the torso; matched = the active four (the
  /// head turns to breathe and the pelvis rolls less than the torso).
  static Chain SwimArm(const body::BodyModel& model, bool right = true);
  /// Gait: pelvis root, both thighs, shanks and feet active; trunk, head, arms rigid with
  /// the pelvis; every segment matched.
  static Chain GaitLegs(const body::BodyModel& model);
  /// Every segment active and matched, rooted at `root`.
  static Chain FullBody(const body::BodyModel& model, int root = 0);
  /// Throws std::invalid_argument when sizes do not match the model or root is invalid.
  void Check(const body::BodyModel& model) const;
};

enum class Matching { kDataToModel, kModelToData, kSymmetric };

struct IcpOptions {
  Matching matching = Matching::kSymmetric;  ///< which nearest-neighbour directions are used
  int max_iterations = 30;             ///< correspondence updates per frame, >= 1
  int lm_steps_per_iteration = 2;      ///< LM steps with fixed correspondences, >= 1
  double max_distance = 0.08;          ///< correspondences farther apart are dropped, m
  double min_normal_dot = 0.3;         ///< data with normals: drop pairs facing apart
  double huber_delta = 0.01;           ///< Huber loss threshold on the residual, m
  double point_to_point_weight = 0.3;  ///< weight of the point-to-point term (plane = 1)
  /// Rotational DOF weight: the LM damping of a rotation unknown is this length squared
  /// times that of a translation unknown, so a radian counts like this many metres.
  double rotation_weight = 0.15;
  double translation_limit = 0.01;           ///< max joint-centre slip, m (every joint)
  double shoulder_translation_limit = 0.04;  ///< relaxed at the shoulders (shoulder girdle)
  /// Clinical joint-angle limits of the model (soft penalty + clipping). Off by default:
  /// on the crawl sequence test the clamp of the Z-X-Y angles made the chain diverge
  /// (under investigation); with it off the fit recovers the truth to < 1 mm.
  bool joint_angle_limits = false;
  /// Clinical angle limits at the shoulders (only with joint_angle_limits). Off by default: the Z-X-Y Cardan sequence of
  /// the joint coordinate system wraps for an overhead arm (ISB recommends Y-X-Y for the
  /// humerus), and the crawl's recovery leaves any box of Z-X-Y angles.
  bool shoulder_angle_limits = false;
  /// Clinical angle limits at the lumbar and neck joints whatever joint_angle_limits says,
  /// clipped however far out (the trunk's ranges lie far from the Z-X-Y sequence's gimbal
  /// lock). An active pelvis or head otherwise turns freely about its own long axis: the
  /// pelvis's ellipsoid is symmetric under a half turn about it, and a swim chain's pelvis
  /// flipped by 165-180 deg and then let the torso slide 0.3-0.5 m.
  bool trunk_angle_limits = true;
  /// ... and there flexion and lateral bending are also held within +-this (rad; 15 deg).
  /// The sim's crawl bends neither joint (its head is flexed 10 deg); with the model's
  /// clinical ranges (lumbar flexion to 60, lateral bending to 35 deg) a jointed pelvis and
  /// head bent while the arm was out of view, and the torso slid 0.45 m along them.
  double trunk_bend_limit = 15 * std::numbers::pi / 180;
  /// Joint-limit corrections larger than this (rad) are skipped: they come from the
  /// Z-X-Y decomposition near gimbal lock, not from a real limit violation.
  double max_clip_rotation = 0.1;
  double translation_stiffness = 30;  ///< spring weight on slip, per (slip / limit)
  double joint_limit_stiffness = 30;  ///< penalty weight per radian outside the limits
  /// A prior on the start: weight per squared radian of a link's turn away from its turn
  /// in the start pose, for each link whose two segments are both flagged in
  /// start_segments (per model segment; the swim arm's upper arm, forearm and hand: its
  /// elbow and wrist). The tracker starts a frame at the constant-velocity prediction and
  /// a re-acquisition at a template posture. 0 = none.
  double start_stiffness = 0;
  std::vector<bool> start_segments;
  /// Stop when, over one whole iteration, no segment's joint centre or surface-point
  /// centre moved more than this, m.
  double convergence_translation = 5e-5;
  /// Coarse to fine: iterations use every coarse_stride-th data and model point until an
  /// iteration moves less than coarse_until (m), then all points (1 = always all).
  int coarse_stride = 4;
  double coarse_until = 1e-3;
  /// The region data can come from (the hull's carving volume less a margin, see
  /// CropToVolume); unset = everywhere. Model points outside it take no part in
  /// model-to-data matching: a body leaving the volume (a swimmer's head passing its end,
  /// the recovering arm above the water surface) is not pulled back into it.
  std::optional<Eigen::AlignedBox3d> observed;
  int threads = 2;                        ///< threads for matching and normal equations
  /// A segment lost its fit when its residual RMS exceeds this (m) ...
  double lost_rms = 0.025;
  /// ... or fewer data-to-model correspondences than this reach it.
  int lost_min_correspondences = 20;
  /// Throws swimcap::processing::OptionsError naming the field.
  void Check() const;
};

/// A point set of one frame (e.g. hull surface points); normals are optional.
struct PointSet {
  std::vector<Eigen::Vector3d> points_in_world;
  std::vector<Eigen::Vector3d> normals_in_world;  ///< empty or one per point
  /// Optional KD-tree over points_in_world (IndexPoints), shared by every fit of the set;
  /// a fit whose set's points differ from the indexed ones builds its own.
  std::shared_ptr<const processing::io::OwnedPointIndex> index;
};

/// `data` with its KD-tree built (fits then share it instead of each building one).
PointSet IndexPoints(PointSet data);
/// The KD-tree over data's points: its shared index when that indexes exactly them, else
/// one built into `own`.
const processing::io::PointIndex& IndexOf(const PointSet& data, std::optional<processing::io::PointIndex>& own);

/// One point per cell of a `spacing` grid (the first in input order), normals kept;
/// spacing <= 0 returns the input. Hull surfaces at 1 cm voxels are denser than the fit
/// needs: a 1.5 cm grid keeps about half the points.
PointSet SubsampleGrid(const PointSet& data, double spacing);

/// The points of `data` inside `volume` shrunk by `margin` on every side. A hull carved in
/// a box is closed by flat caps where the body crosses the box's faces (the water surface,
/// the ends of the calibrated volume): those points are the box, not the body.
PointSet CropToVolume(const PointSet& data, const Eigen::AlignedBox3d& volume, double margin);

struct SegmentFit {
  /// RMS distance of data points to their nearest model point on this segment, m (the
  /// model-to-data direction is left out: it includes model surface hidden in the data).
  double rms = 0;
  int correspondences = 0;       ///< data-to-model + model-to-data pairs
  bool lost = false;             ///< see IcpOptions::lost_rms / lost_min_correspondences
  bool matched = false;          ///< whether the segment took part in matching
  /// The segment kept the start (predicted) pose: its link to its tree parent, when fewer
  /// than lost_min_correspondences data points reached it (a limb that lost its points
  /// is not steered by a handful of stray pairs), or every segment when the solve gave a
  /// non-finite pose. Such a segment is also lost.
  bool kept_prediction = false;
  int data_points = 0;  ///< data-to-model correspondences alone (data points nearest to it)
  /// The segment had no data (outside every camera's view, e.g. the recovering arm above
  /// the water): it was not fitted in this frame (it rides with its tree parent at the
  /// predicted link, see tracker.h) and its pose is not a measurement. Not also `lost`.
  bool out_of_view = false;
};

struct FitResult {
  body::BodyPose pose;               ///< world_from_segment of every segment
  std::vector<SegmentFit> segments;  ///< per segment
  int iterations = 0;
  bool converged = false;
  /// The solve gave a non-finite pose: `pose` is the start pose and every matched segment
  /// is flagged kept_prediction and lost. Fit never returns a non-finite pose.
  bool non_finite = false;
  double rms = 0;  ///< data-to-model RMS over all matched segments, m
  /// RMS over all data of the distance to the nearest model point of any segment, capped
  /// at max_distance: ArticulatedIcp::Explain(data, pose).rms of the returned pose (to
  /// rounding), computed with the final residuals at no extra search, m.
  double explained_rms = 0;
};

/// The rotation nearest to `m` (SVD projection onto SO(3)). Compositions of rotation
/// matrices drift off orthonormality by rounding; Rigid3::Inverse (a transpose) does not
/// undo the drift, and extrapolations such as the constant-velocity prediction amplify it
/// (the demo take's passenger feet reached non-finite poses after 28 frames).
Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m);
/// Whether every rotation and translation of `pose` is finite.
bool IsFinite(const body::BodyPose& pose);

class ArticulatedIcp {
 public:
  /// Throws on invalid options or chain. `model` must outlive this object.
  ArticulatedIcp(const TrackModel& model, Chain chain, IcpOptions options = {});
  ~ArticulatedIcp();
  /// Fits from `initial` (a pose of every segment; joint slips of `initial` are kept as
  /// the starting point). Throws std::invalid_argument for an empty point set or a pose
  /// of the wrong size or with non-finite values. The result's rotations are projected
  /// onto SO(3). `max_iterations` > 0 overrides the options' (a short screening fit).
  FitResult Fit(const PointSet& data, const body::BodyPose& initial, int max_iterations = 0) const;
  /// Joint angle and slip limits applied to a pose (the clipping step), exposed for the
  /// tracker's predictions.
  void Clip(body::BodyPose& pose) const;

  /// Data points whose nearest model point (over every segment with points, within
  /// max_distance) lies on each segment at `pose`, and the RMS over all data points of
  /// the distance to the posed model capped at max_distance (how much of the data the
  /// whole body explains, whatever the chain).
  struct Explained {
    std::vector<int> points_per_segment;
    std::vector<int> nearest_segment;  ///< per data point, -1 when none within max_distance
    std::vector<double> distance;      ///< per data point, capped at max_distance, m
    double rms = 0;                    ///< m
    /// Per segment, the fraction of its model points outside IcpOptions::observed at
    /// `pose` (all 0 without a box): a segment mostly outside the carving volume has no
    /// data to be fitted to, whatever data lies near it.
    std::vector<double> outside_observed;
  };
  /// Segments flagged in `without` (one flag per segment) are left out, as if they had
  /// no points.
  Explained Explain(const PointSet& data, const body::BodyPose& pose, const std::vector<bool>* without = nullptr) const;
  /// Explained::outside_observed alone (no matching).
  std::vector<double> OutsideObserved(const body::BodyPose& pose) const;

  const Chain& chain() const { return chain_; }
  const TrackModel& model() const { return model_; }
  const IcpOptions& options() const { return options_; }
  /// Parent of each segment in the re-rooted tree (-1 for the root).
  const std::vector<int>& tree_parent() const { return tree_parent_; }
  /// Every segment, the root first and parents before their children (re-rooted tree).
  const std::vector<int>& tree_order() const { return order_; }

 private:
  struct SegmentIndex;
  /// Per segment with points: the world sphere around its point box at a pose (a query is
  /// first tested against it, before it is moved into the segment's frame).
  struct PosedBounds {
    std::vector<Eigen::Vector3d> centre;
    std::vector<double> radius;
  };
  PosedBounds Bounds(const body::BodyPose& pose) const;
  /// Nearest model point to world point `q` at `pose` (`bounds` = Bounds(pose)) over every
  /// segment with points (less those flagged in `without`) closer than sqrt(bound_sq);
  /// false when none. `second_sq` (optional) gets the second-nearest's squared distance,
  /// or bound_sq when no second is closer.
  bool NearestModelPoint(const PosedBounds& bounds, const body::BodyPose& pose, const Eigen::Vector3d& q,
                         double bound_sq,
                         const std::vector<bool>* without, int& segment, std::uint32_t& model_index,
                         double& distance_sq, double* second_sq = nullptr) const;
  const TrackModel& model_;
  Chain chain_;
  IcpOptions options_;
  std::vector<int> tree_parent_;
  std::vector<int> order_;  ///< root first, parents before children
  std::vector<std::vector<int>> subtree_;  ///< segment -> itself and all tree descendants
  std::vector<std::vector<int>> outside_;  ///< segment -> every segment not in subtree_
  std::vector<int> unknown_of_;            ///< segment -> index of its 6 unknowns, -1
  std::vector<std::vector<int>> active_ancestors_;  ///< segment -> active links moving it
  // Joint geometry per segment (link to its tree parent).
  std::vector<Eigen::Vector3d> joint_in_child_, joint_in_parent_;
  std::vector<int> anatomical_child_;  ///< segment whose joint this link is
  std::vector<bool> reversed_;         ///< tree parent is the anatomical child
  std::vector<double> slip_limit_;
  std::vector<bool> angle_limited_;
  std::vector<bool> trunk_;  ///< the link is the lumbar or neck joint and trunk_angle_limits is on
  std::vector<std::array<body::DofLimit, 3>> limits_;  ///< per link: the joint's limits applied
  std::vector<std::shared_ptr<const SegmentIndex>> segment_index_;  ///< per segment, static
  std::shared_ptr<processing::io::WorkerPool> pool_;  ///< options_.threads > 1: shared by every solver
};

}  // namespace swimcap::track
