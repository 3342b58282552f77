#include "processing/hull/phantom.h"

#include <algorithm>

namespace swimcap::processing::hull {

HullReport AnalyzeHull(const Occupancy& occupancy, const VoxelGrid& grid, const std::vector<std::uint8_t>& views,
                       int low_view_threshold, Occupancy* largest_only) {
  HullReport report;
  report.low_view_threshold = low_view_threshold;
  std::vector<std::int32_t> label(occupancy.size(), 0);
  std::vector<std::size_t> sizes{0};  // sizes[label], label 0 = empty
  std::vector<std::size_t> stack;
  Eigen::Vector3i lo(grid.nx, grid.ny, grid.nz), hi(-1, -1, -1);
  const std::size_t sx = 1, sy = grid.nx, sz = static_cast<std::size_t>(grid.nx) * grid.ny;
  for (int k = 0; k < grid.nz; ++k)
    for (int j = 0; j < grid.ny; ++j)
      for (int i = 0; i < grid.nx; ++i) {
        const std::size_t idx = grid.Index(i, j, k);
        if (!occupancy[idx]) continue;
        ++report.voxels;
        if (views[idx] < low_view_threshold) ++report.low_view_voxels;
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
          const int vi = static_cast<int>(v % sy), vj = static_cast<int>((v / sy) % grid.ny),
                    vk = static_cast<int>(v / sz);
          auto visit = [&](bool inside, std::size_t n) {
            if (inside && occupancy[n] && !label[n]) {
              label[n] = id;
              stack.push_back(n);
            }
          };
          visit(vi > 0, v - sx);
          visit(vi + 1 < grid.nx, v + sx);
          visit(vj > 0, v - sy);
          visit(vj + 1 < grid.ny, v + sy);
          visit(vk > 0, v - sz);
          visit(vk + 1 < grid.nz, v + sz);
        }
        sizes.push_back(size);
      }
  report.components = sizes.size() - 1;
  report.volume_m3 = static_cast<double>(report.voxels) * grid.voxel_size * grid.voxel_size * grid.voxel_size;
  const auto largest = static_cast<std::int32_t>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  report.largest_component_voxels = sizes[largest];
  report.phantom_component_voxels = report.voxels - report.largest_component_voxels;
  if (report.voxels)
    report.bounds = Eigen::AlignedBox3d(grid.Centre(lo.x(), lo.y(), lo.z()).array() - 0.5 * grid.voxel_size,
                                        grid.Centre(hi.x(), hi.y(), hi.z()).array() + 0.5 * grid.voxel_size);
  if (largest_only) {
    largest_only->assign(occupancy.size(), 0);
    if (report.voxels)
      for (std::size_t i = 0; i < label.size(); ++i) (*largest_only)[i] = label[i] == largest;
  }
  return report;
}

}  // namespace swimcap::processing::hull
