// Solid primitives the parametric humanoid is built from, posed in world coordinates.
// The simulator renders them; the hull tests carve them; tracking samples their surfaces.
// Units: metres. Every primitive carries the index of the body segment it belongs to
// (index into BodyModel's segments, or -1 for scene objects such as a test sphere).
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace swimcap::body {

/// All points within `radius` of the segment [a, b] (a sphere when a == b).
struct Capsule {
  Eigen::Vector3d a_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_in_world = Eigen::Vector3d::Zero();
  double radius = 0;
  int segment = -1;
};

/// Points p with |diag(1/radii) * world_from_ellipsoid^-1 * p| <= 1.
struct Ellipsoid {
  Eigen::Vector3d centre_in_world = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_ellipsoid = Eigen::Matrix3d::Identity();  ///< rotation only
  Eigen::Vector3d radii = Eigen::Vector3d::Ones();                     ///< semi-axes
  int segment = -1;
};

/// An axis-aligned box in its own frame, posed in the world (hull tests, calibration props).
struct Box {
  Eigen::Vector3d centre_in_world = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_box = Eigen::Matrix3d::Identity();  ///< rotation only
  Eigen::Vector3d half_extents = Eigen::Vector3d::Constant(0.5);
  int segment = -1;
};

/// A posed body (or test scene): the union of its primitives is the solid.
struct PosedPrimitives {
  std::vector<Capsule> capsules;
  std::vector<Ellipsoid> ellipsoids;
  std::vector<Box> boxes;

  /// True iff the point lies inside any primitive (exact, used as ground truth).
  bool Contains(const Eigen::Vector3d& point_in_world) const;
  /// Label of the first primitive containing the point, -1 if none.
  int SegmentAt(const Eigen::Vector3d& point_in_world) const;
};

}  // namespace swimcap::body
