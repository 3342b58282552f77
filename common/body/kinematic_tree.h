// A kinematic tree of rigid segments. Each segment has a pose relative to its parent,
// parent_from_segment (point_in_parent = parent_from_segment * point_in_segment), and the
// root has world_from_root. Forward kinematics composes them:
//   world_from_segment = world_from_parent * parent_from_segment.
// Any segment can be the root: RerootedAt() reverses the parent links on the path to the
// new root so that forward kinematics from the new root gives the same world poses (hand
// root for a swim arm, pelvis root for gait; DESIGN.md "track").
//
// Each link is 6 DOF: rotation as an exponential map (rotation vector) plus translation.
// Segment indices never change under re-rooting, so labels in meshes stay valid.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera.h"

namespace swimcap::body {

/// 6-DOF parameters of one link: rotation vector (axis * angle, radians) and translation.
struct LinkParameters {
  Eigen::Vector3d rotation_vector = Eigen::Vector3d::Zero();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  ///< metres
};
Rigid3 ToRigid(const LinkParameters& parameters);
LinkParameters ToLinkParameters(const Rigid3& transform);

class KinematicTree {
 public:
  KinematicTree() = default;

  /// Adds a segment; parent -1 makes it the root (exactly one root). Parents must be added
  /// before their children. Returns the new segment's index. Throws std::invalid_argument
  /// on a second root or an unknown parent (a programming error, not bad input).
  int AddSegment(std::string name, int parent, const Rigid3& parent_from_segment);

  int size() const { return static_cast<int>(names_.size()); }
  int root() const { return root_; }
  int parent(int segment) const { return parents_.at(segment); }
  const std::string& name(int segment) const { return names_.at(segment); }
  /// Index of the segment with this name, -1 if none.
  int Find(const std::string& name) const;
  /// Children of a segment, in index order.
  std::vector<int> Children(int segment) const;
  /// Segments in an order where every parent precedes its children (root first).
  const std::vector<int>& TopologicalOrder() const { return order_; }

  const Rigid3& parent_from_segment(int segment) const { return parent_from_segment_.at(segment); }
  void set_parent_from_segment(int segment, const Rigid3& parent_from_segment);
  /// The root's entry is ignored by ForwardKinematics (the root pose is passed in).

  /// world_from_segment for every segment (indexed by segment).
  std::vector<Rigid3> ForwardKinematics(const Rigid3& world_from_root) const;

  /// The same tree hanging from `new_root`: links on the path from the old root to the
  /// new root are reversed (child_from_parent = parent_from_child^-1); all other links
  /// are unchanged. ForwardKinematics(world_from_new_root) of the result equals the
  /// original's world poses when world_from_new_root is the original's pose of new_root.
  KinematicTree RerootedAt(int new_root) const;

 private:
  void RebuildOrder();

  std::vector<std::string> names_;
  std::vector<int> parents_;
  std::vector<Rigid3> parent_from_segment_;
  std::vector<int> order_;
  int root_ = -1;
};

}  // namespace swimcap::body
