// Phantom-volume report: where a hull is unreliable. A visual hull keeps everything no
// camera can rule out, so (a) voxels seen by few cameras are weakly constrained and (b)
// blobs apart from the subject (6-connected components other than the largest) are
// usually phantoms -- regions hidden behind the body from every camera at once, or
// silhouette noise agreed on by chance.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "processing/hull/carver.h"

namespace swimcap::processing::hull {

struct HullReport {
  std::size_t voxels = 0;              ///< occupied voxels
  double volume_m3 = 0;                ///< voxels x voxel volume
  std::size_t components = 0;          ///< 6-connected components
  std::size_t largest_component_voxels = 0;
  std::size_t phantom_component_voxels = 0;  ///< voxels in components other than the largest
  std::size_t low_view_voxels = 0;     ///< occupied voxels seen by fewer than low_view_threshold cameras
  int low_view_threshold = 0;
  Eigen::AlignedBox3d bounds;          ///< world box of the occupied voxels (empty if none)
};

/// `views`: Carver::views(). When `largest_only` is given it receives the occupancy of
/// the largest component alone.
HullReport AnalyzeHull(const Occupancy& occupancy, const VoxelGrid& grid, const std::vector<std::uint8_t>& views,
                       int low_view_threshold, Occupancy* largest_only = nullptr);
/// As above, with voxels outside `within` taken as empty (pass CarveStats::kept: only that
/// box is labelled).
HullReport AnalyzeHull(const Occupancy& occupancy, const VoxelGrid& grid, const std::vector<std::uint8_t>& views,
                       int low_view_threshold, Occupancy* largest_only, const VoxelRange& within);

}  // namespace swimcap::processing::hull
