#include "common/body/body_model.h"

#include <stdexcept>

#include "common/body/rotation.h"

namespace swimcap::body {

int BodyModel::root() const {
  for (int i = 0; i < static_cast<int>(segments.size()); ++i) {
    if (segments[i].parent < 0) return i;
  }
  return -1;
}

int BodyModel::FindSegment(const std::string& name) const {
  for (int i = 0; i < static_cast<int>(segments.size()); ++i) {
    if (segments[i].name == name) return i;
  }
  return -1;
}

int BodyModel::FindJoint(const std::string& joint) const {
  for (int i = 0; i < static_cast<int>(segments.size()); ++i) {
    if (!segments[i].joint.empty() && segments[i].joint == joint) return i;
  }
  return -1;
}

const Landmark* BodyModel::FindLandmark(const std::string& name) const {
  for (const Landmark& landmark : landmarks) {
    if (landmark.name == name) return &landmark;
  }
  return nullptr;
}

Posture Posture::Rest(const BodyModel& model, const Rigid3& world_from_root) {
  Posture posture;
  posture.world_from_root = world_from_root;
  posture.joint_rotations.assign(model.segments.size(), Eigen::Matrix3d::Identity());
  return posture;
}

Eigen::Matrix3d JointRotationFromClinical(const Segment& segment, const ClinicalAngles& angles) {
  return FromCardanZxy({segment.clinical_sign[0] * angles.flexion,
                        segment.clinical_sign[1] * angles.adduction,
                        segment.clinical_sign[2] * angles.internal_rotation});
}

ClinicalAngles ClinicalFromJointRotation(const Segment& segment,
                                         const Eigen::Matrix3d& parent_from_segment_rotation) {
  const CardanZxy cardan = ToCardanZxy(parent_from_segment_rotation);
  return {segment.clinical_sign[0] * cardan.z, segment.clinical_sign[1] * cardan.x,
          segment.clinical_sign[2] * cardan.y};
}

bool WithinLimits(const Segment& segment, const Eigen::Matrix3d& parent_from_segment_rotation,
                  double tolerance) {
  const ClinicalAngles a = ClinicalFromJointRotation(segment, parent_from_segment_rotation);
  return segment.limits[0].Contains(a.flexion, tolerance) &&
         segment.limits[1].Contains(a.adduction, tolerance) &&
         segment.limits[2].Contains(a.internal_rotation, tolerance);
}

namespace {

void CheckSizes(const BodyModel& model, const Posture& posture) {
  if (posture.joint_rotations.size() != model.segments.size()) {
    throw std::invalid_argument(
        "body posture has " + std::to_string(posture.joint_rotations.size()) +
        " joint rotations, model has " + std::to_string(model.segments.size()) + " segments");
  }
}

}  // namespace

KinematicTree ToKinematicTree(const BodyModel& model, const Posture& posture) {
  CheckSizes(model, posture);
  const int n = static_cast<int>(model.segments.size());
  for (int i = 0; i < n; ++i) {
    if (model.segments[i].parent >= i) {
      throw std::invalid_argument("body model: parent of '" + model.segments[i].name +
                                  "' must come before it");
    }
  }
  KinematicTree tree;
  for (int i = 0; i < n; ++i) {
    const Segment& segment = model.segments[i];
    tree.AddSegment(segment.name, segment.parent,
                    Rigid3{posture.joint_rotations[i], segment.joint_centre_in_parent});
  }
  return tree;
}

BodyPose ForwardKinematics(const BodyModel& model, const Posture& posture) {
  CheckSizes(model, posture);
  const int n = static_cast<int>(model.segments.size());
  BodyPose pose;
  pose.world_from_segment.resize(n);
  for (int i = 0; i < n; ++i) {
    const Segment& segment = model.segments[i];
    if (segment.parent < 0) {
      pose.world_from_segment[i] = posture.world_from_root;
    } else {
      if (segment.parent >= i) {
        throw std::invalid_argument("body model: parent of '" + segment.name +
                                    "' must come before it");
      }
      pose.world_from_segment[i] =
          pose.world_from_segment[segment.parent] *
          Rigid3{posture.joint_rotations[i], segment.joint_centre_in_parent};
    }
  }
  return pose;
}

PosedPrimitives Pose(const BodyModel& model, const BodyPose& pose) {
  if (pose.world_from_segment.size() != model.segments.size()) {
    throw std::invalid_argument("body pose has " + std::to_string(pose.world_from_segment.size()) +
                                " segments, model has " + std::to_string(model.segments.size()));
  }
  PosedPrimitives out;
  out.capsules.reserve(model.capsules.size());
  for (const SegmentCapsule& c : model.capsules) {
    const Rigid3& world_from_segment = pose.world_from_segment.at(c.segment);
    out.capsules.push_back(Capsule{world_from_segment * c.a_in_segment,
                                   world_from_segment * c.b_in_segment, c.radius, c.segment});
  }
  out.ellipsoids.reserve(model.ellipsoids.size());
  for (const SegmentEllipsoid& e : model.ellipsoids) {
    const Rigid3& world_from_segment = pose.world_from_segment.at(e.segment);
    out.ellipsoids.push_back(Ellipsoid{world_from_segment * e.centre_in_segment,
                                       world_from_segment.rotation * e.segment_from_ellipsoid,
                                       e.radii, e.segment});
  }
  return out;
}

std::vector<JointCentre> JointCentresInWorld(const BodyModel& model, const BodyPose& pose) {
  std::vector<JointCentre> out;
  for (int i = 0; i < static_cast<int>(model.segments.size()); ++i) {
    if (model.segments[i].parent < 0) continue;
    out.push_back({model.segments[i].joint, i, pose.world_from_segment.at(i).translation});
  }
  return out;
}

Eigen::Vector3d LandmarkInWorld(const BodyModel& model, const BodyPose& pose,
                                const std::string& name) {
  const Landmark* landmark = model.FindLandmark(name);
  if (landmark == nullptr) throw std::invalid_argument("body model has no landmark '" + name + "'");
  return pose.world_from_segment.at(landmark->segment) * landmark->point_in_segment;
}

}  // namespace swimcap::body
