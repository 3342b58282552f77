#include "common/body/surface.h"

#include <cmath>
#include <numbers>
#include <random>

namespace swimcap::body {

namespace {

constexpr double kPi = std::numbers::pi;

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  while (true) {
    const Eigen::Vector3d v(gauss(rng), gauss(rng), gauss(rng));
    const double n = v.norm();
    if (n > 1e-9) return v / n;
  }
}

int Count(double area, double density) {
  return static_cast<int>(std::llround(area * density));
}

}  // namespace

double SurfaceArea(const Capsule& c) {
  return 2 * kPi * c.radius * (c.b_in_world - c.a_in_world).norm() + 4 * kPi * c.radius * c.radius;
}

double SurfaceArea(const Ellipsoid& e) {
  constexpr double p = 1.6075;
  const double a = std::pow(e.radii.x(), p), b = std::pow(e.radii.y(), p),
               c = std::pow(e.radii.z(), p);
  return 4 * kPi * std::pow((a * b + a * c + b * c) / 3.0, 1.0 / p);
}

double SurfaceArea(const Box& b) {
  const Eigen::Vector3d s = 2 * b.half_extents;
  return 2 * (s.x() * s.y() + s.x() * s.z() + s.y() * s.z());
}

std::vector<SurfaceSample> SampleSurface(const PosedPrimitives& primitives,
                                         const SurfaceSamplingOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<SurfaceSample> out;
  const double density = options.points_per_square_metre;
  if (!(density > 0)) return out;

  // Everything except primitive (kind, index): the occluders of its surface.
  auto others = [&](int kind, std::size_t index) {
    PosedPrimitives rest = primitives;
    if (kind == 0) rest.capsules.erase(rest.capsules.begin() + static_cast<std::ptrdiff_t>(index));
    if (kind == 1)
      rest.ellipsoids.erase(rest.ellipsoids.begin() + static_cast<std::ptrdiff_t>(index));
    if (kind == 2) rest.boxes.erase(rest.boxes.begin() + static_cast<std::ptrdiff_t>(index));
    return rest;
  };
  auto keep = [&](const PosedPrimitives& rest, const SurfaceSample& s) {
    if (!options.outer_surface_only || !rest.Contains(s.point_in_world)) out.push_back(s);
  };

  for (std::size_t i = 0; i < primitives.capsules.size(); ++i) {
    const Capsule& c = primitives.capsules[i];
    const PosedPrimitives rest = others(0, i);
    const Eigen::Vector3d ab = c.b_in_world - c.a_in_world;
    const double length = ab.norm();
    const Eigen::Vector3d w =
        length > 1e-12 ? Eigen::Vector3d(ab / length) : Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d u = w.unitOrthogonal();
    const Eigen::Vector3d v = w.cross(u);
    const double cylinder = 2 * kPi * c.radius * length;
    const double total = SurfaceArea(c);
    const int n = Count(total, density);
    for (int k = 0; k < n; ++k) {
      SurfaceSample s;
      s.segment = c.segment;
      if (uniform(rng) * total < cylinder) {
        const double theta = 2 * kPi * uniform(rng);
        s.normal_in_world = std::cos(theta) * u + std::sin(theta) * v;
        s.point_in_world = c.a_in_world + uniform(rng) * ab + c.radius * s.normal_in_world;
      } else {
        // A uniform direction on the sphere: the half facing b belongs to b's cap.
        s.normal_in_world = RandomUnit(rng);
        const Eigen::Vector3d& centre = s.normal_in_world.dot(w) > 0 ? c.b_in_world : c.a_in_world;
        s.point_in_world = centre + c.radius * s.normal_in_world;
      }
      keep(rest, s);
    }
  }

  for (std::size_t i = 0; i < primitives.ellipsoids.size(); ++i) {
    const Ellipsoid& e = primitives.ellipsoids[i];
    const PosedPrimitives rest = others(1, i);
    const int n = Count(SurfaceArea(e), density);
    // Mapping the unit sphere by diag(radii) scales the area element by
    // abc * |s / radii|; accept s with probability |s / radii| / max(1 / radii).
    const double max_factor = e.radii.cwiseInverse().maxCoeff();
    for (int k = 0; k < n;) {
      const Eigen::Vector3d s = RandomUnit(rng);
      const Eigen::Vector3d gradient = s.cwiseQuotient(e.radii);
      if (uniform(rng) * max_factor > gradient.norm()) continue;
      SurfaceSample sample;
      sample.segment = e.segment;
      sample.point_in_world = e.centre_in_world + e.world_from_ellipsoid * e.radii.cwiseProduct(s);
      sample.normal_in_world = (e.world_from_ellipsoid * gradient).normalized();
      keep(rest, sample);
      ++k;
    }
  }

  for (std::size_t i = 0; i < primitives.boxes.size(); ++i) {
    const Box& b = primitives.boxes[i];
    const PosedPrimitives rest = others(2, i);
    const Eigen::Vector3d h = b.half_extents;
    const double face_area[3] = {4 * h.y() * h.z(), 4 * h.x() * h.z(), 4 * h.x() * h.y()};
    const double total = SurfaceArea(b);
    const int n = Count(total, density);
    for (int k = 0; k < n; ++k) {
      double pick = uniform(rng) * total / 2;
      int axis = 0;
      while (axis < 2 && pick > face_area[axis]) pick -= face_area[axis++];
      const double sign = uniform(rng) < 0.5 ? -1.0 : 1.0;
      Eigen::Vector3d local(uniform(rng) * 2 - 1, uniform(rng) * 2 - 1, uniform(rng) * 2 - 1);
      local = local.cwiseProduct(h);
      local[axis] = sign * h[axis];
      Eigen::Vector3d normal = Eigen::Vector3d::Zero();
      normal[axis] = sign;
      SurfaceSample s;
      s.segment = b.segment;
      s.point_in_world = b.centre_in_world + b.world_from_box * local;
      s.normal_in_world = b.world_from_box * normal;
      keep(rest, s);
    }
  }
  return out;
}

}  // namespace swimcap::body
