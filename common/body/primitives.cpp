#include "common/body/primitives.h"

#include <algorithm>

namespace swimcap::body {

namespace {

bool InCapsule(const Capsule& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d ab = c.b_in_world - c.a_in_world;
  const double ab2 = ab.squaredNorm();
  const double s = ab2 > 0 ? std::clamp((p - c.a_in_world).dot(ab) / ab2, 0.0, 1.0) : 0.0;
  return (p - (c.a_in_world + s * ab)).squaredNorm() <= c.radius * c.radius;
}

bool InEllipsoid(const Ellipsoid& e, const Eigen::Vector3d& p) {
  const Eigen::Vector3d local = e.world_from_ellipsoid.transpose() * (p - e.centre_in_world);
  return local.cwiseQuotient(e.radii).squaredNorm() <= 1.0;
}

bool InBox(const Box& b, const Eigen::Vector3d& p) {
  const Eigen::Vector3d local = b.world_from_box.transpose() * (p - b.centre_in_world);
  return (local.cwiseAbs().array() <= b.half_extents.array()).all();
}

}  // namespace

bool PosedPrimitives::Contains(const Eigen::Vector3d& point_in_world) const {
  return std::any_of(capsules.begin(), capsules.end(),
                     [&](const Capsule& c) { return InCapsule(c, point_in_world); }) ||
         std::any_of(ellipsoids.begin(), ellipsoids.end(),
                     [&](const Ellipsoid& e) { return InEllipsoid(e, point_in_world); }) ||
         std::any_of(boxes.begin(), boxes.end(),
                     [&](const Box& b) { return InBox(b, point_in_world); });
}

int PosedPrimitives::SegmentAt(const Eigen::Vector3d& point_in_world) const {
  // "First" is capsules, then ellipsoids, then boxes, each in vector order.
  for (const Capsule& c : capsules) {
    if (InCapsule(c, point_in_world)) return c.segment;
  }
  for (const Ellipsoid& e : ellipsoids) {
    if (InEllipsoid(e, point_in_world)) return e.segment;
  }
  for (const Box& b : boxes) {
    if (InBox(b, point_in_world)) return b.segment;
  }
  return -1;
}

}  // namespace swimcap::body
