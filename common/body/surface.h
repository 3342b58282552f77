// Points on the outer surface of posed primitives, uniformly distributed by area, with
// outward normals and segment labels: synthetic "hull" data for tracking tests.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/body/primitives.h"

namespace swimcap::body {

struct SurfaceSample {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_in_world = Eigen::Vector3d::UnitZ();  ///< unit, outward
  int segment = -1;
};

struct SurfaceSamplingOptions {
  /// Samples per square metre of primitive surface (10000 ~ 1 cm spacing); > 0.
  double points_per_square_metre = 10000;
  /// Seed of the generator: the same seed gives the same points.
  std::uint64_t seed = 1;
  /// Drop samples that lie inside another primitive, so only the union's outer
  /// surface remains (what cameras can see and a visual hull approximates).
  bool outer_surface_only = true;
};

/// Each primitive gets round(area * density) candidates (exact uniform by area: capsules
/// split cylinder and caps by area, ellipsoids by rejection on the area element).
std::vector<SurfaceSample> SampleSurface(const PosedPrimitives& primitives,
                                         const SurfaceSamplingOptions& options = {});

/// Surface area of one primitive (ellipsoid: Knud Thomsen's formula, within 1.1%).
double SurfaceArea(const Capsule& capsule);
double SurfaceArea(const Ellipsoid& ellipsoid);
double SurfaceArea(const Box& box);

}  // namespace swimcap::body
