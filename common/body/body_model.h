// The articulated body model: segments on a pelvis-rooted anatomical tree, each with a
// joint to its parent (3 rotational DOF with limits), solid primitives fixed in the
// segment frame, and named landmarks. Posing it gives world poses per segment
// (BodyPose) and world primitives (PosedPrimitives) for rendering, carving and sampling.
//
// Frames (docs/body-model.md): every segment frame follows the ISB convention in the
// anatomical rest posture (standing, arms hanging, palms forward): x anterior, y
// superior, z to the subject's right. A segment's origin is its proximal joint centre
// (pelvis: midway between the hip centres), so the joint centre of segment s in the
// world is world_from_segment[s].translation. In the rest posture all segment axes are
// parallel to the pelvis axes.
//
// Joint rotation parent_from_segment.rotation = RotationZ(z) RotationX(x) RotationY(y)
// (CardanZxy): z flexion axis of the parent, y long axis of the child, x floating — the
// Grood & Suntay joint coordinate system, so its flexion angle is exactly z (up to the
// clinical sign). Clinical angles: clinical = clinical_sign * Cardan angle per DOF.
#pragma once

#include <array>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/body/kinematic_tree.h"
#include "common/body/primitives.h"
#include "common/camera.h"

namespace swimcap::body {

/// A joint angle range in radians (clinical sign convention).
struct DofLimit {
  double min = -std::numbers::pi;
  double max = std::numbers::pi;
  bool Contains(double angle, double tolerance = 1e-9) const {
    return angle >= min - tolerance && angle <= max + tolerance;
  }
};

/// Clinical joint angles in radians. Positive: flexion (knee: flexion, ankle:
/// dorsiflexion, trunk/neck: forward bending), adduction (trunk/neck: bending to the
/// right; knee: varus; ankle: inversion), internal rotation (elbow: pronation; trunk/neck:
/// axial rotation to the left).
struct ClinicalAngles {
  double flexion = 0;
  double adduction = 0;
  double internal_rotation = 0;
};

struct Segment {
  std::string name;   ///< e.g. "right_forearm"
  int parent = -1;    ///< anatomical parent segment, -1 for the root (pelvis)
  std::string joint;  ///< joint to the parent, e.g. "right_elbow"; empty for the root
  /// Joint centre (= origin of this segment's frame) in the parent's frame, metres.
  Eigen::Vector3d joint_centre_in_parent = Eigen::Vector3d::Zero();
  /// Limits of flexion, adduction, internal rotation (clinical), radians.
  std::array<DofLimit, 3> limits{};
  /// Clinical angle = sign * Cardan angle, for (flexion <- z, adduction <- x,
  /// internal rotation <- y). Each sign is +1 or -1.
  std::array<double, 3> clinical_sign{1, 1, 1};
};

/// A capsule fixed in a segment frame.
struct SegmentCapsule {
  int segment = -1;
  Eigen::Vector3d a_in_segment = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_in_segment = Eigen::Vector3d::Zero();
  double radius = 0;  ///< metres
};

/// An ellipsoid fixed in a segment frame.
struct SegmentEllipsoid {
  int segment = -1;
  Eigen::Vector3d centre_in_segment = Eigen::Vector3d::Zero();
  Eigen::Matrix3d segment_from_ellipsoid = Eigen::Matrix3d::Identity();  ///< rotation only
  Eigen::Vector3d radii = Eigen::Vector3d::Ones();                       ///< semi-axes, m
};

/// A named point fixed in a segment (fingertip, toe, heel, head top).
struct Landmark {
  std::string name;
  int segment = -1;
  Eigen::Vector3d point_in_segment = Eigen::Vector3d::Zero();
};

struct BodyModel {
  std::vector<Segment> segments;  ///< index = segment label (PLY `segment` property)
  std::vector<SegmentCapsule> capsules;
  std::vector<SegmentEllipsoid> ellipsoids;
  std::vector<Landmark> landmarks;
  double height = 0;                ///< standing height, metres (0 if not a humanoid)
  double standing_root_height = 0;  ///< root origin above the floor when standing, metres

  int root() const;
  /// Index of the segment with this name, -1 if none.
  int FindSegment(const std::string& name) const;
  /// Index of the segment whose joint to its parent has this name, -1 if none.
  int FindJoint(const std::string& joint) const;
  const Landmark* FindLandmark(const std::string& name) const;
};

/// The generalized coordinates of a body: the root pose and each joint's rotation.
struct Posture {
  Rigid3 world_from_root;
  /// parent_from_segment rotation of each segment's joint (index = segment; the root's
  /// entry is ignored). The translation is fixed by the model (joint_centre_in_parent).
  std::vector<Eigen::Matrix3d> joint_rotations;

  /// Every joint at zero (the anatomical rest posture).
  static Posture Rest(const BodyModel& model, const Rigid3& world_from_root = {});
};

/// World pose of every segment (index = segment).
struct BodyPose {
  std::vector<Rigid3> world_from_segment;
};

/// Clinical angles <-> joint rotation for one segment's joint (see the header comment).
Eigen::Matrix3d JointRotationFromClinical(const Segment& segment, const ClinicalAngles& angles);
ClinicalAngles ClinicalFromJointRotation(const Segment& segment,
                                         const Eigen::Matrix3d& parent_from_segment_rotation);
/// True iff all three clinical angles of the rotation lie within the segment's limits.
bool WithinLimits(const Segment& segment, const Eigen::Matrix3d& parent_from_segment_rotation,
                  double tolerance = 1e-9);

/// The model and posture as a kinematic tree rooted at the model's root (re-root it with
/// KinematicTree::RerootedAt). Segment indices are the model's.
KinematicTree ToKinematicTree(const BodyModel& model, const Posture& posture);

/// World poses of every segment. Throws std::invalid_argument if the posture's size does
/// not match the model.
BodyPose ForwardKinematics(const BodyModel& model, const Posture& posture);

/// The model's primitives in the world for a pose, labelled with their segment.
PosedPrimitives Pose(const BodyModel& model, const BodyPose& pose);

struct JointCentre {
  std::string joint;  ///< e.g. "right_knee"
  int segment = -1;   ///< the distal segment (its origin is the joint centre)
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
};
/// Every joint centre in the world (one per non-root segment, in segment order).
std::vector<JointCentre> JointCentresInWorld(const BodyModel& model, const BodyPose& pose);
/// A landmark in the world. Throws std::invalid_argument for an unknown name.
Eigen::Vector3d LandmarkInWorld(const BodyModel& model, const BodyPose& pose,
                                const std::string& name);

}  // namespace swimcap::body
