// Exact ray / primitive intersections for the sim renderer (internal to capture/sim/).
// Rays are origin + s * direction with a unit direction; s is the distance in metres.
// Each test returns the nearest entry point with s > kMinDistance and the outward normal.
#pragma once

#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/body/primitives.h"

namespace swimcap::sim {

struct RayHit {
  double distance = 0;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
};

/// Rays start this far in front of their origin (avoids self-shadowing acne).
inline constexpr double kMinDistance = 1e-6;

std::optional<RayHit> IntersectSphere(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                      const Eigen::Vector3d& centre, double radius);
std::optional<RayHit> IntersectCapsule(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                       const body::Capsule& capsule);
std::optional<RayHit> IntersectEllipsoid(const Eigen::Vector3d& origin,
                                         const Eigen::Vector3d& direction,
                                         const body::Ellipsoid& ellipsoid);
std::optional<RayHit> IntersectBox(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                   const body::Box& box);

/// World-aligned bounds of each primitive (exact for capsules and ellipsoids).
Eigen::AlignedBox3d Bounds(const body::Capsule& capsule);
Eigen::AlignedBox3d Bounds(const body::Ellipsoid& ellipsoid);
Eigen::AlignedBox3d Bounds(const body::Box& box);
/// Union of all primitives' bounds (empty box if there are none).
Eigen::AlignedBox3d Bounds(const body::PosedPrimitives& primitives);

/// True iff the ray hits any primitive closer than max_distance (shadow rays).
bool AnyHit(const body::PosedPrimitives& primitives, const Eigen::Vector3d& origin,
            const Eigen::Vector3d& direction, double max_distance);

}  // namespace swimcap::sim
