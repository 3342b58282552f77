// Triangle meshes of posed bodies: tessellation of primitives (each primitive becomes a
// closed, outward-oriented surface; overlapping primitives are not merged) with a
// per-vertex segment label, so a mesh exported per pose can serve as a tracking model.
// File I/O is in common/body/ply.h.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "common/body/body_model.h"
#include "common/body/primitives.h"
#include "common/result.h"

namespace swimcap::body {

struct Mesh {
  std::vector<Eigen::Vector3d> vertices;   ///< metres
  std::vector<Eigen::Vector3d> normals;    ///< empty, or one unit normal per vertex
  std::vector<int> segments;               ///< empty, or one label per vertex (-1 = none)
  std::vector<Eigen::Vector3i> triangles;  ///< counter-clockwise seen from outside

  /// Attribute sizes match the vertex count and every index is in range.
  Status Check() const;
  /// Appends another mesh (indices shifted). Attributes present in only one mesh are
  /// dropped from the result.
  void Append(const Mesh& other);
  /// Signed volume enclosed (divergence theorem); positive for outward orientation.
  /// Overlapping closed parts count twice.
  double SignedVolume() const;
  double SurfaceArea() const;
};

struct TessellationOptions {
  int slices = 24;  ///< vertices around each ring, >= 3
  int rings = 6;    ///< latitude rings per hemisphere (ellipsoids: per half), >= 1
};

/// Every primitive as a closed triangle mesh with smooth normals and its segment label.
Mesh Tessellate(const PosedPrimitives& primitives, const TessellationOptions& options = {});
/// The body's surface for one pose: Tessellate(Pose(model, pose)).
Mesh BodyMesh(const BodyModel& model, const BodyPose& pose,
              const TessellationOptions& options = {});

}  // namespace swimcap::body
