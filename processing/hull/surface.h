// Surface of an occupancy grid: marching cubes (Lorensen & Cline 1987) on the voxel
// centres with iso-level 0.5 between occupied (1) and empty (0) voxels, the grid padded
// with empty voxels so the surface is closed. Vertices sit on the midpoints of the edges
// between an occupied and an empty voxel centre, then optional Taubin smoothing
// (lambda/mu, "Curve and surface smoothing without shrinkage", ICCV 1995) removes the
// voxel staircase without shrinking the hull.
//
// Why not VTK: it is not installed and is a large install for one algorithm. The 256-case
// triangle table is not typed in: it is generated once at start-up from the cube's faces
// (each face's contour segments, ambiguous faces resolved by separating the occupied
// corners, chained into loops and fan-triangulated), which gives the same surfaces as the
// classic tables with one consistent face rule, so neighbouring cubes always agree and
// the mesh is closed and consistently oriented (tested; where one cube's loop crosses an
// ambiguous face twice an edge can be shared by four triangles).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "common/body/mesh.h"
#include "processing/hull/carver.h"

namespace swimcap::processing::hull {

struct SurfaceOptions {
  /// Taubin smoothing iterations (one lambda and one mu step each); 0 - 100. 0 keeps the
  /// raw marching-cubes vertices (within half a voxel of the carved boundary).
  int smoothing_iterations = 4;
  double lambda = 0.5;   ///< shrink step, (0, 1)
  double mu = -0.53;     ///< inflate step, (-1, -lambda)

  void Check() const;  ///< throws OptionsError
};

/// Closed triangle mesh (outward, counter-clockwise seen from outside) with unit vertex
/// normals (area-weighted face normals), world metres. Empty occupancy -> empty mesh.
body::Mesh SurfaceMesh(const Occupancy& occupancy, const VoxelGrid& grid, const SurfaceOptions& options = {});
/// As above, with voxels outside `within` taken as empty: pass CarveStats::kept so that
/// the empty rest of the grid is not scanned.
body::Mesh SurfaceMesh(const Occupancy& occupancy, const VoxelGrid& grid, const SurfaceOptions& options,
                       const VoxelRange& within);
/// As above on `pool`'s threads (e.g. &Carver::pool(); null: the calling thread only): the
/// cube layers are cut into slabs in z meshed in parallel and stitched so that the slabs'
/// boundary vertices are shared, then smoothing and normals run over chunks of vertices.
/// The mesh is identical to the single-thread one (same vertices, triangles and order).
body::Mesh SurfaceMesh(const Occupancy& occupancy, const VoxelGrid& grid, const SurfaceOptions& options,
                       const VoxelRange& within, WorkerPool* pool);

/// Triangles of marching-cubes case `config` (bit c set = corner c occupied; corner c at
/// offset (c & 1, c >> 1 & 1, c >> 2 & 1)) as edge indices (edge e joins corners
/// kEdgeCorners[e]); exposed for tests.
const std::vector<Eigen::Vector3i>& CubeCase(int config);
extern const int kEdgeCorners[12][2];

}  // namespace swimcap::processing::hull
