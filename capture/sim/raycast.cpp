#include "capture/sim/raycast.h"

#include <cmath>
#include <limits>

namespace swimcap::sim {

std::optional<RayHit> IntersectSphere(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                      const Eigen::Vector3d& centre, double radius) {
  const Eigen::Vector3d oc = origin - centre;
  const double b = oc.dot(direction);
  const double c = oc.squaredNorm() - radius * radius;
  const double h = b * b - c;
  if (h < 0) return std::nullopt;
  const double s = -b - std::sqrt(h);
  if (s <= kMinDistance) return std::nullopt;
  return RayHit{s, (oc + s * direction) / radius};
}

std::optional<RayHit> IntersectCapsule(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                       const body::Capsule& capsule) {
  // The capsule is the union of a finite cylinder and two end spheres; from outside, the
  // first entry into the union is the nearest entry into any of the three.
  std::optional<RayHit> best = IntersectSphere(origin, direction, capsule.a_in_world, capsule.radius);
  const Eigen::Vector3d ba = capsule.b_in_world - capsule.a_in_world;
  const double baba = ba.squaredNorm();
  if (baba > 1e-18) {
    if (auto hit = IntersectSphere(origin, direction, capsule.b_in_world, capsule.radius);
        hit && (!best || hit->distance < best->distance)) {
      best = hit;
    }
    const Eigen::Vector3d oa = origin - capsule.a_in_world;
    const double bard = ba.dot(direction);
    const double baoa = ba.dot(oa);
    const double a = baba - bard * bard;
    if (a > 1e-14 * baba) {  // not parallel to the axis (then the caps decide)
      const double b = baba * direction.dot(oa) - baoa * bard;
      const double c = baba * oa.squaredNorm() - baoa * baoa - capsule.radius * capsule.radius * baba;
      const double h = b * b - a * c;
      if (h >= 0) {
        const double s = (-b - std::sqrt(h)) / a;
        const double y = baoa + s * bard;
        if (s > kMinDistance && y > 0 && y < baba && (!best || s < best->distance)) {
          const Eigen::Vector3d point = origin + s * direction;
          const Eigen::Vector3d on_axis = capsule.a_in_world + (y / baba) * ba;
          best = RayHit{s, (point - on_axis) / capsule.radius};
        }
      }
    }
  }
  return best;
}

std::optional<RayHit> IntersectEllipsoid(const Eigen::Vector3d& origin,
                                         const Eigen::Vector3d& direction,
                                         const body::Ellipsoid& ellipsoid) {
  const Eigen::Matrix3d& world_from_ellipsoid = ellipsoid.world_from_ellipsoid;
  const Eigen::Vector3d inv_radii = ellipsoid.radii.cwiseInverse();
  const Eigen::Vector3d o =
      (world_from_ellipsoid.transpose() * (origin - ellipsoid.centre_in_world)).cwiseProduct(inv_radii);
  const Eigen::Vector3d d = (world_from_ellipsoid.transpose() * direction).cwiseProduct(inv_radii);
  const double a = d.squaredNorm();
  const double b = o.dot(d);
  const double c = o.squaredNorm() - 1;
  const double h = b * b - a * c;
  if (h < 0) return std::nullopt;
  const double s = (-b - std::sqrt(h)) / a;
  if (s <= kMinDistance) return std::nullopt;
  const Eigen::Vector3d unit_point = o + s * d;  // on the unit sphere
  const Eigen::Vector3d normal =
      (world_from_ellipsoid * unit_point.cwiseProduct(inv_radii)).normalized();
  return RayHit{s, normal};
}

std::optional<RayHit> IntersectBox(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                   const body::Box& box) {
  const Eigen::Vector3d o = box.world_from_box.transpose() * (origin - box.centre_in_world);
  const Eigen::Vector3d d = box.world_from_box.transpose() * direction;
  double entry = -std::numeric_limits<double>::infinity();
  double exit = std::numeric_limits<double>::infinity();
  int entry_axis = -1;
  double entry_sign = 1;
  for (int axis = 0; axis < 3; ++axis) {
    const double h = box.half_extents[axis];
    if (std::abs(d[axis]) < 1e-15) {
      if (o[axis] < -h || o[axis] > h) return std::nullopt;
      continue;
    }
    double s0 = (-h - o[axis]) / d[axis];
    double s1 = (h - o[axis]) / d[axis];
    double sign = -1;  // entering through the -h face
    if (s0 > s1) {
      std::swap(s0, s1);
      sign = 1;
    }
    if (s0 > entry) {
      entry = s0;
      entry_axis = axis;
      entry_sign = sign;
    }
    exit = std::min(exit, s1);
  }
  if (entry_axis < 0 || entry > exit || entry <= kMinDistance) return std::nullopt;
  Eigen::Vector3d normal_in_box = Eigen::Vector3d::Zero();
  normal_in_box[entry_axis] = entry_sign;
  return RayHit{entry, box.world_from_box * normal_in_box};
}

Eigen::AlignedBox3d Bounds(const body::Capsule& capsule) {
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(capsule.radius);
  Eigen::AlignedBox3d box(capsule.a_in_world.cwiseMin(capsule.b_in_world) - r,
                          capsule.a_in_world.cwiseMax(capsule.b_in_world) + r);
  return box;
}

Eigen::AlignedBox3d Bounds(const body::Ellipsoid& ellipsoid) {
  // Half-width along world axis i: sqrt(sum_j (R_ij r_j)^2).
  const Eigen::Matrix3d scaled = ellipsoid.world_from_ellipsoid * ellipsoid.radii.asDiagonal();
  const Eigen::Vector3d half = scaled.rowwise().norm();
  return Eigen::AlignedBox3d(ellipsoid.centre_in_world - half, ellipsoid.centre_in_world + half);
}

Eigen::AlignedBox3d Bounds(const body::Box& box) {
  const Eigen::Vector3d half = (box.world_from_box.cwiseAbs() * box.half_extents);
  return Eigen::AlignedBox3d(box.centre_in_world - half, box.centre_in_world + half);
}

Eigen::AlignedBox3d Bounds(const body::PosedPrimitives& primitives) {
  Eigen::AlignedBox3d out;  // empty
  for (const auto& c : primitives.capsules) out.extend(Bounds(c));
  for (const auto& e : primitives.ellipsoids) out.extend(Bounds(e));
  for (const auto& b : primitives.boxes) out.extend(Bounds(b));
  return out;
}

bool AnyHit(const body::PosedPrimitives& primitives, const Eigen::Vector3d& origin,
            const Eigen::Vector3d& direction, double max_distance) {
  for (const auto& c : primitives.capsules) {
    if (auto hit = IntersectCapsule(origin, direction, c); hit && hit->distance < max_distance) return true;
  }
  for (const auto& e : primitives.ellipsoids) {
    if (auto hit = IntersectEllipsoid(origin, direction, e); hit && hit->distance < max_distance) return true;
  }
  for (const auto& b : primitives.boxes) {
    if (auto hit = IntersectBox(origin, direction, b); hit && hit->distance < max_distance) return true;
  }
  return false;
}

}  // namespace swimcap::sim
