#include "processing/hull/surface.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <fmt/format.h>

#include "processing/io/input_error.h"

namespace swimcap::processing::hull {

// Edges 0-3 along x, 4-7 along y, 8-11 along z (lower corner first).
const int kEdgeCorners[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                 {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

namespace {

int EdgeBetween(int a, int b) {
  for (int e = 0; e < 12; ++e)
    if ((kEdgeCorners[e][0] == a && kEdgeCorners[e][1] == b) || (kEdgeCorners[e][0] == b && kEdgeCorners[e][1] == a))
      return e;
  return -1;
}

std::array<std::vector<Eigen::Vector3i>, 256> BuildCases() {
  std::array<std::vector<Eigen::Vector3i>, 256> cases;
  for (int config = 0; config < 256; ++config) {
    int next[12];
    std::fill(next, next + 12, -1);
    for (int axis = 0; axis < 3; ++axis)
      for (int side = 0; side < 2; ++side) {
        // Face corners counter-clockwise seen from outside the cube.
        const int u = (axis + 1) % 3, v = (axis + 2) % 3;
        const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        int q[4];
        for (int n = 0; n < 4; ++n) q[n] = side << axis | uv[n][0] << u | uv[n][1] << v;
        if (side == 0) std::reverse(q, q + 4);
        bool in[4];
        for (int n = 0; n < 4; ++n) in[n] = (config >> q[n]) & 1;
        // A segment runs from each inside->outside crossing back to the previous
        // outside->inside crossing: occupied corners are cut off separately.
        for (int k = 0; k < 4; ++k) {
          if (!(in[k] && !in[(k + 1) % 4])) continue;
          for (int back = 1; back < 4; ++back) {
            const int j = (k + 4 - back) % 4;
            if (in[j] != in[(j + 1) % 4]) {
              next[EdgeBetween(q[k], q[(k + 1) % 4])] = EdgeBetween(q[j], q[(j + 1) % 4]);
              break;
            }
          }
        }
      }
    bool used[12] = {};
    for (int start = 0; start < 12; ++start) {
      if (next[start] < 0 || used[start]) continue;
      std::vector<int> loop;
      for (int e = start; !used[e]; e = next[e]) {
        used[e] = true;
        loop.push_back(e);
      }
      // The loops run clockwise seen from outside the solid: reverse for outward faces.
      for (std::size_t n = 1; n + 1 < loop.size(); ++n) cases[config].emplace_back(loop[0], loop[n + 1], loop[n]);
    }
  }
  return cases;
}

const std::array<std::vector<Eigen::Vector3i>, 256>& Cases() {
  static const auto cases = BuildCases();
  return cases;
}

}  // namespace

const std::vector<Eigen::Vector3i>& CubeCase(int config) { return Cases().at(config); }

void SurfaceOptions::Check() const {
  if (smoothing_iterations < 0 || smoothing_iterations > 100)
    throw OptionsError("smoothing_iterations", fmt::format("must be in [0, 100], got {}", smoothing_iterations));
  if (!(lambda > 0 && lambda < 1)) throw OptionsError("lambda", "must be in (0, 1)");
  if (!(mu > -1 && mu < -lambda)) throw OptionsError("mu", "must be in (-1, -lambda)");
}

body::Mesh SurfaceMesh(const Occupancy& occupancy, const VoxelGrid& grid, const SurfaceOptions& options) {
  options.Check();
  body::Mesh mesh;
  if (occupancy.size() != grid.size()) throw OptionsError("occupancy", "size does not match the grid");
  // Bounding box of the occupied voxels.
  Eigen::Vector3i lo(grid.nx, grid.ny, grid.nz), hi(-1, -1, -1);
  for (int k = 0; k < grid.nz; ++k)
    for (int j = 0; j < grid.ny; ++j) {
      const std::uint8_t* row = occupancy.data() + grid.Index(0, j, k);
      const std::uint8_t* first = std::find(row, row + grid.nx, std::uint8_t{1});
      if (first == row + grid.nx) continue;
      const std::uint8_t* last = std::find(std::make_reverse_iterator(row + grid.nx), std::make_reverse_iterator(row),
                                           std::uint8_t{1}).base() - 1;
      lo = lo.cwiseMin(Eigen::Vector3i(static_cast<int>(first - row), j, k));
      hi = hi.cwiseMax(Eigen::Vector3i(static_cast<int>(last - row), j, k));
    }
  if (hi.x() < 0) return mesh;
  // Cube corners run over lo-1 .. hi+1 (empty padding); cubes over lo-1 .. hi.
  const Eigen::Vector3i p0 = lo.array() - 1;
  const Eigen::Vector3i np = (hi - lo).array() + 3;
  auto value = [&](int i, int j, int k) -> int {
    if (i < 0 || j < 0 || k < 0 || i >= grid.nx || j >= grid.ny || k >= grid.nz) return 0;
    return occupancy[grid.Index(i, j, k)];
  };
  std::vector<std::int32_t> edge_vertex(static_cast<std::size_t>(np.prod()) * 3, -1);
  auto vertex_of = [&](int i, int j, int k, int edge) -> std::int32_t {
    const int c = kEdgeCorners[edge][0];
    const int ci = i + (c & 1), cj = j + ((c >> 1) & 1), ck = k + ((c >> 2) & 1);
    const int axis = edge / 4;
    const std::size_t key =
        ((static_cast<std::size_t>(ck - p0.z()) * np.y() + (cj - p0.y())) * np.x() + (ci - p0.x())) * 3 + axis;
    std::int32_t& id = edge_vertex[key];
    if (id < 0) {
      id = static_cast<std::int32_t>(mesh.vertices.size());
      Eigen::Vector3d p = grid.Centre(ci, cj, ck);
      p[axis] += 0.5 * grid.voxel_size;
      mesh.vertices.push_back(p);
    }
    return id;
  };
  for (int k = p0.z(); k <= hi.z(); ++k)
    for (int j = p0.y(); j <= hi.y(); ++j)
      for (int i = p0.x(); i <= hi.x(); ++i) {
        int config = 0;
        for (int c = 0; c < 8; ++c) config |= value(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) << c;
        if (config == 0 || config == 255) continue;
        for (const Eigen::Vector3i& t : Cases()[config])
          mesh.triangles.emplace_back(vertex_of(i, j, k, t[0]), vertex_of(i, j, k, t[1]), vertex_of(i, j, k, t[2]));
      }

  const std::size_t nv = mesh.vertices.size();
  if (options.smoothing_iterations > 0) {
    // Vertex neighbours (CSR) from the triangle edges.
    std::vector<std::pair<std::int32_t, std::int32_t>> edges;
    edges.reserve(mesh.triangles.size() * 6);
    for (const Eigen::Vector3i& t : mesh.triangles)
      for (int e = 0; e < 3; ++e) {
        edges.emplace_back(t[e], t[(e + 1) % 3]);
        edges.emplace_back(t[(e + 1) % 3], t[e]);
      }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    std::vector<std::int32_t> start(nv + 1, 0);
    for (const auto& e : edges) ++start[e.first + 1];
    for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
    std::vector<Eigen::Vector3d> moved(nv);
    auto step = [&](double factor) {
      for (std::size_t v = 0; v < nv; ++v) {
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (std::int32_t n = start[v]; n < start[v + 1]; ++n) mean += mesh.vertices[edges[n].second];
        const int count = start[v + 1] - start[v];
        moved[v] = count ? mesh.vertices[v] + factor * (mean / count - mesh.vertices[v]) : mesh.vertices[v];
      }
      mesh.vertices.swap(moved);
    };
    for (int it = 0; it < options.smoothing_iterations; ++it) {
      step(options.lambda);
      step(options.mu);
    }
  }
  mesh.normals.assign(nv, Eigen::Vector3d::Zero());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d n =
        (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (int e = 0; e < 3; ++e) mesh.normals[t[e]] += n;
  }
  for (Eigen::Vector3d& n : mesh.normals) {
    const double len = n.norm();
    n = len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::UnitZ();
  }
  return mesh;
}

}  // namespace swimcap::processing::hull
