#include "processing/hull/phantom.h"

#include <algorithm>

namespace swimcap::processing::hull {

HullReport AnalyzeHull(const Occupancy& occupancy, const VoxelGrid& grid, const std::vector<std::uint8_t>& views,
                       int low_view_threshold, Occupancy* largest_only) {
  return AnalyzeHull(occupancy, grid, views, low_view_threshold, largest_only, VoxelRange::All(grid));
}

HullReport AnalyzeHull(const Occupancy& occupancy, const VoxelGrid& grid, const std::vector<std::uint8_t>& views,
                       int low_view_threshold, Occupancy* largest_only, const VoxelRange& within) {
  HullReport report;
  report.low_view_threshold = low_view_threshold;
  if (largest_only) largest_only->assign(occupancy.size(), 0);
  const VoxelRange w{within.lo.cwiseMax(Eigen::Vector3i::Zero()),
                     within.hi.cwiseMin(Eigen::Vector3i(grid.nx, grid.ny, grid.nz))};
  if (w.Empty()) return report;
  // Labels over the box only (index (k * by + j) * bx + i in box coordinates).
  const int bx = w.hi.x() - w.lo.x(), by = w.hi.y() - w.lo.y(), bz = w.hi.z() - w.lo.z();
  std::vector<std::int32_t> label(static_cast<std::size_t>(bx) * by * bz, 0);
  std::vector<std::size_t> sizes{0};  // sizes[label], label 0 = empty
  std::vector<std::size_t> stack;
  Eigen::Vector3i lo(grid.nx, grid.ny, grid.nz), hi(-1, -1, -1);
  const std::size_t sx = 1, sy = bx, sz = static_cast<std::size_t>(bx) * by;
  const std::size_t gy = grid.nx, gz = static_cast<std::size_t>(grid.nx) * grid.ny;
  auto grid_index = [&](std::size_t v) {  // box index -> grid index
    const int vi = static_cast<int>(v % sy), vj = static_cast<int>((v / sy) % by), vk = static_cast<int>(v / sz);
    return grid.Index(vi + w.lo.x(), vj + w.lo.y(), vk + w.lo.z());
  };
  for (int k = 0; k < bz; ++k)
    for (int j = 0; j < by; ++j) {
      const std::uint8_t* row = occupancy.data() + grid.Index(w.lo.x(), j + w.lo.y(), k + w.lo.z());
      for (int i = 0; i < bx; ++i) {
        if (!row[i]) continue;
        const std::size_t idx = (static_cast<std::size_t>(k) * by + j) * bx + i;
        ++report.voxels;
        if (views[grid.Index(i + w.lo.x(), j + w.lo.y(), k + w.lo.z())] < low_view_threshold) ++report.low_view_voxels;
        lo = lo.cwiseMin(Eigen::Vector3i(i, j, k));
        hi = hi.cwiseMax(Eigen::Vector3i(i, j, k));
        if (label[idx]) continue;
        // Flood fill of a new component (6-connectivity).
        const auto id = static_cast<std::int32_t>(sizes.size());
        std::size_t size = 0;
        label[idx] = id;
        stack.push_back(idx);
        while (!stack.empty()) {
          const std::size_t v = stack.back();
          stack.pop_back();
          ++size;
          const int vi = static_cast<int>(v % sy), vj = static_cast<int>((v / sy) % by), vk = static_cast<int>(v / sz);
          const std::size_t g = grid_index(v);
          auto visit = [&](bool inside, std::size_t n, std::size_t gn) {
            if (inside && occupancy[gn] && !label[n]) {
              label[n] = id;
              stack.push_back(n);
            }
          };
          visit(vi > 0, v - sx, g - 1);
          visit(vi + 1 < bx, v + sx, g + 1);
          visit(vj > 0, v - sy, g - gy);
          visit(vj + 1 < by, v + sy, g + gy);
          visit(vk > 0, v - sz, g - gz);
          visit(vk + 1 < bz, v + sz, g + gz);
        }
        sizes.push_back(size);
      }
    }
  report.components = sizes.size() - 1;
  report.volume_m3 = static_cast<double>(report.voxels) * grid.voxel_size * grid.voxel_size * grid.voxel_size;
  const auto largest = static_cast<std::int32_t>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  report.largest_component_voxels = sizes[largest];
  report.phantom_component_voxels = report.voxels - report.largest_component_voxels;
  if (report.voxels) {
    lo += w.lo, hi += w.lo;
    report.bounds = Eigen::AlignedBox3d(grid.Centre(lo.x(), lo.y(), lo.z()).array() - 0.5 * grid.voxel_size,
                                        grid.Centre(hi.x(), hi.y(), hi.z()).array() + 0.5 * grid.voxel_size);
  }
  if (largest_only && report.voxels)
    for (std::size_t v = 0; v < label.size(); ++v)
      if (label[v] == largest) (*largest_only)[grid_index(v)] = 1;
  return report;
}

}  // namespace swimcap::processing::hull
