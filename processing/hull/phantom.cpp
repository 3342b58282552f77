#include "processing/hull/phantom.h"

#include <algorithm>
#include <numeric>

namespace swimcap::processing::hull {

namespace {

// A run of occupied voxels [i0, i1) along x in one voxel row.
struct Run {
  int i0 = 0, i1 = 0;
};

std::int32_t Find(std::vector<std::int32_t>& parent, std::int32_t a) {
  while (parent[a] != a) a = parent[a] = parent[parent[a]];  // path halving
  return a;
}

void Unite(std::vector<std::int32_t>& parent, std::int32_t a, std::int32_t b) {
  a = Find(parent, a), b = Find(parent, b);
  if (a != b) parent[std::max(a, b)] = std::min(a, b);  // the root is the run first in raster order
}

// Runs [a0, a1) of one row against runs [b0, b1) of an earlier neighbouring row: runs
// overlapping along x touch (6-connectivity) and are united.
void UniteOverlapping(const std::vector<Run>& runs, std::vector<std::int32_t>& parent, std::int32_t a0,
                      std::int32_t a1, std::int32_t b0, std::int32_t b1) {
  while (a0 < a1 && b0 < b1) {
    if (runs[a0].i0 < runs[b0].i1 && runs[b0].i0 < runs[a0].i1) Unite(parent, a0, b0);
    if (runs[a0].i1 < runs[b0].i1) ++a0;
    else ++b0;
  }
}

}  // namespace

HullReport AnalyzeHull(const Occupancy& occupancy, const VoxelGrid& grid, const std::vector<std::uint8_t>& views,
                       int low_view_threshold, Occupancy* largest_only) {
  return AnalyzeHull(occupancy, grid, views, low_view_threshold, largest_only, VoxelRange::All(grid));
}

// Connected components by runs: each row's runs are united with the overlapping runs of
// the rows below (j - 1) and behind (k - 1), union-find over the runs.
HullReport AnalyzeHull(const Occupancy& occupancy, const VoxelGrid& grid, const std::vector<std::uint8_t>& views,
                       int low_view_threshold, Occupancy* largest_only, const VoxelRange& within) {
  HullReport report;
  report.low_view_threshold = low_view_threshold;
  if (largest_only) largest_only->assign(occupancy.size(), 0);
  const VoxelRange w{within.lo.cwiseMax(Eigen::Vector3i::Zero()),
                     within.hi.cwiseMin(Eigen::Vector3i(grid.nx, grid.ny, grid.nz))};
  if (w.Empty()) return report;
  const int by = w.hi.y() - w.lo.y(), bz = w.hi.z() - w.lo.z();
  std::vector<Run> runs;
  std::vector<std::int32_t> row_start(static_cast<std::size_t>(by) * bz + 1, 0);  // box row -> first run
  std::vector<std::int32_t> parent;
  Eigen::Vector3i lo(grid.nx, grid.ny, grid.nz), hi(-1, -1, -1);
  for (int k = w.lo.z(); k < w.hi.z(); ++k)
    for (int j = w.lo.y(); j < w.hi.y(); ++j) {
      const std::size_t row = static_cast<std::size_t>(k - w.lo.z()) * by + (j - w.lo.y());
      row_start[row] = static_cast<std::int32_t>(runs.size());
      const std::size_t base = grid.Index(0, j, k);
      const std::uint8_t* occ = occupancy.data() + base;
      const std::uint8_t* seen = views.data() + base;
      for (int i = w.lo.x(); i < w.hi.x();) {
        if (!occ[i]) {
          ++i;
          continue;
        }
        const int i0 = i;
        for (; i < w.hi.x() && occ[i]; ++i) report.low_view_voxels += seen[i] < low_view_threshold;
        runs.push_back({i0, i});
        parent.push_back(static_cast<std::int32_t>(parent.size()));
        report.voxels += static_cast<std::size_t>(i - i0);
        lo = lo.cwiseMin(Eigen::Vector3i(i0, j, k));
        hi = hi.cwiseMax(Eigen::Vector3i(i - 1, j, k));
      }
      const auto end = static_cast<std::int32_t>(runs.size());
      if (j > w.lo.y()) UniteOverlapping(runs, parent, row_start[row], end, row_start[row - 1], row_start[row]);
      if (k > w.lo.z())
        UniteOverlapping(runs, parent, row_start[row], end, row_start[row - by], row_start[row - by + 1]);
    }
  row_start.back() = static_cast<std::int32_t>(runs.size());
  // Component sizes at the roots; the largest, ties to the one first in raster order (the
  // root is its first run).
  std::vector<std::size_t> size(runs.size(), 0);
  for (std::size_t r = 0; r < runs.size(); ++r)
    size[Find(parent, static_cast<std::int32_t>(r))] += static_cast<std::size_t>(runs[r].i1 - runs[r].i0);
  std::int32_t largest = -1;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    if (parent[r] != static_cast<std::int32_t>(r)) continue;
    ++report.components;
    if (largest < 0 || size[r] > size[largest]) largest = static_cast<std::int32_t>(r);
  }
  report.volume_m3 = static_cast<double>(report.voxels) * grid.voxel_size * grid.voxel_size * grid.voxel_size;
  if (report.voxels == 0) return report;
  report.largest_component_voxels = size[largest];
  report.phantom_component_voxels = report.voxels - report.largest_component_voxels;
  report.bounds = Eigen::AlignedBox3d(grid.Centre(lo.x(), lo.y(), lo.z()).array() - 0.5 * grid.voxel_size,
                                      grid.Centre(hi.x(), hi.y(), hi.z()).array() + 0.5 * grid.voxel_size);
  if (largest_only)
    for (int k = 0; k < bz; ++k)
      for (int j = 0; j < by; ++j) {
        const std::size_t row = static_cast<std::size_t>(k) * by + j;
        std::uint8_t* out = largest_only->data() + grid.Index(0, j + w.lo.y(), k + w.lo.z());
        for (std::int32_t r = row_start[row]; r < row_start[row + 1]; ++r)
          if (Find(parent, r) == largest) std::fill(out + runs[r].i0, out + runs[r].i1, std::uint8_t{1});
      }
  return report;
}

}  // namespace swimcap::processing::hull
