#include "processing/hull/surface.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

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

// The cases flattened for the hot loop, with each edge's lower corner offset and axis.
struct FlatCases {
  std::uint16_t offset[257] = {};   // triangles of case c: edges[offset[c] .. offset[c + 1])
  std::vector<std::uint8_t> edges;  // 3 per triangle
  int corner[12][4] = {};           // dx, dy, dz, axis of each edge
};

const FlatCases& Flat() {
  static const FlatCases flat = [] {
    FlatCases f;
    for (int config = 0; config < 256; ++config) {
      f.offset[config] = static_cast<std::uint16_t>(f.edges.size());
      for (const Eigen::Vector3i& t : Cases()[config])
        for (int n = 0; n < 3; ++n) f.edges.push_back(static_cast<std::uint8_t>(t[n]));
    }
    f.offset[256] = static_cast<std::uint16_t>(f.edges.size());
    for (int e = 0; e < 12; ++e) {
      const int c = kEdgeCorners[e][0];
      f.corner[e][0] = c & 1, f.corner[e][1] = (c >> 1) & 1, f.corner[e][2] = c >> 2, f.corner[e][3] = e / 4;
    }
    return f;
  }();
  return flat;
}

// Cube configuration from the 4-voxel columns at i (bits 0-3) and i + 1 (bits 4-7):
// column bit dy + 2 dz goes to corner bit dx + 2 dy + 4 dz.
struct ConfigTable {
  std::uint8_t config[256];
  constexpr ConfigTable() : config() {
    for (int v = 0; v < 256; ++v) {
      int c = 0;
      for (int b = 0; b < 4; ++b) c |= ((v >> b) & 1) << (2 * b) | ((v >> (b + 4)) & 1) << (2 * b + 1);
      config[v] = static_cast<std::uint8_t>(c);
    }
  }
};
constexpr ConfigTable kConfigs;

// Any non-zero byte among n, 8 at a time.
bool AnyNonZero(const std::uint8_t* p, int n) {
  std::uint64_t acc = 0;
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);
    acc |= w;
  }
  for (; i < n; ++i) acc |= p[i];
  return acc != 0;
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
  return SurfaceMesh(occupancy, grid, options, VoxelRange::All(grid));
}

body::Mesh SurfaceMesh(const Occupancy& occupancy, const VoxelGrid& grid, const SurfaceOptions& options,
                       const VoxelRange& within) {
  options.Check();
  body::Mesh mesh;
  if (occupancy.size() != grid.size()) throw OptionsError("occupancy", "size does not match the grid");
  const int nx = grid.nx, ny = grid.ny, nz = grid.nz;
  const VoxelRange w{within.lo.cwiseMax(Eigen::Vector3i::Zero()), within.hi.cwiseMin(Eigen::Vector3i(nx, ny, nz))};
  if (w.Empty()) return mesh;
  // Occupied extent [first, last] of every voxel row (j, k) (first > last: empty) and the
  // bounding box of the occupied voxels.
  const std::size_t n_rows = static_cast<std::size_t>(ny) * nz;
  std::vector<std::int32_t> first(n_rows, nx), last(n_rows, -1);
  Eigen::Vector3i lo(nx, ny, nz), hi(-1, -1, -1);
  for (int k = w.lo.z(); k < w.hi.z(); ++k)
    for (int j = w.lo.y(); j < w.hi.y(); ++j) {
      const std::uint8_t* row = occupancy.data() + grid.Index(0, j, k);
      if (!AnyNonZero(row + w.lo.x(), w.hi.x() - w.lo.x())) continue;
      int a = w.lo.x(), b = w.hi.x() - 1;
      while (!row[a]) ++a;
      while (!row[b]) --b;
      first[static_cast<std::size_t>(k) * ny + j] = a;
      last[static_cast<std::size_t>(k) * ny + j] = b;
      lo = lo.cwiseMin(Eigen::Vector3i(a, j, k));
      hi = hi.cwiseMax(Eigen::Vector3i(b, j, k));
    }
  if (hi.x() < 0) return mesh;

  // Cubes join 2x2x2 voxel centres; cube (i, j, k) has corner voxel (i, j, k) lowest and
  // runs over lo-1 .. hi (voxels outside the grid are empty, so the mesh is closed).
  // A vertex sits on the edge from a corner voxel along an axis; ids are kept for two
  // layers of corners (k and k + 1). An id in a layer's slot is current iff it was made
  // since that layer was first reached (slot_first), so the slots are never cleared.
  const FlatCases& flat = Flat();
  const int i0 = lo.x() - 1, j0 = lo.y() - 1, k0 = lo.z() - 1;
  const int sx = hi.x() - lo.x() + 3, sy = hi.y() - lo.y() + 3;
  std::vector<std::int32_t> slots[2] = {std::vector<std::int32_t>(static_cast<std::size_t>(sx) * sy * 3, -1),
                                        std::vector<std::int32_t>(static_cast<std::size_t>(sx) * sy * 3, -1)};
  std::int32_t slot_first[2] = {0, 0};
  std::vector<std::uint8_t> column(static_cast<std::size_t>(nx) + 2);  // 4 voxel bits per i + 1
  const std::vector<std::uint8_t> zeros(nx, 0);
  const double half = 0.5 * grid.voxel_size;
  auto row_of = [&](int j, int k) -> const std::uint8_t* {
    if (j < 0 || j >= ny || k < 0 || k >= nz) return nullptr;
    const std::size_t r = static_cast<std::size_t>(k) * ny + j;
    return first[r] <= last[r] ? occupancy.data() + grid.Index(0, j, k) : nullptr;
  };
  // Each edge's slot entry relative to its cube's lower corner entry, and its layer.
  std::size_t edge_offset[12];
  int edge_layer[12];
  for (int e = 0; e < 12; ++e) {
    const int* c = flat.corner[e];
    edge_offset[e] = (static_cast<std::size_t>(c[1]) * sx + c[0]) * 3 + c[3];
    edge_layer[e] = c[2];
  }
  // Surface cubes are about half the rows' occupied extents: reserve that much.
  std::size_t extent = 0;
  for (std::size_t r = 0; r < n_rows; ++r) extent += first[r] <= last[r] ? last[r] - first[r] + 1 : 0;
  mesh.vertices.reserve(extent / 2);
  mesh.triangles.reserve(extent);
  const bool smooth = options.smoothing_iterations > 0;
  std::vector<std::int32_t> corners;  // triangle corners at each vertex (smoothing only)
  if (smooth) corners.reserve(extent / 2);
  for (int k = k0; k <= hi.z(); ++k) {
    slot_first[(k - k0 + 1) & 1] = static_cast<std::int32_t>(mesh.vertices.size());
    std::int32_t* layer[2] = {slots[(k - k0) & 1].data(), slots[(k - k0 + 1) & 1].data()};
    const std::int32_t layer_first[2] = {slot_first[(k - k0) & 1], slot_first[(k - k0 + 1) & 1]};
    for (int j = j0; j <= hi.y(); ++j) {
      const std::uint8_t* rows[4] = {row_of(j, k), row_of(j + 1, k), row_of(j, k + 1), row_of(j + 1, k + 1)};
      int a = nx, b = -1;
      for (int r = 0; r < 4; ++r) {
        if (!rows[r]) continue;
        const std::size_t index = static_cast<std::size_t>(k + (r >> 1)) * ny + j + (r & 1);
        a = std::min(a, first[index]);
        b = std::max(b, last[index]);
      }
      if (b < 0) continue;
      // column[i + 1]: the 4 voxels (i, j..j+1, k..k+1) as bits (dy + 2 dz), for i in a-1 .. b+1.
      for (int r = 0; r < 4; ++r)
        if (!rows[r]) rows[r] = zeros.data();
      column[a] = 0;      // voxel a - 1: before every row's first
      column[b + 2] = 0;  // voxel b + 1: after every row's last
      for (int i = a; i <= b; ++i)
        column[i + 1] = static_cast<std::uint8_t>((rows[0][i] != 0) | (rows[1][i] != 0) << 1 |
                                                  (rows[2][i] != 0) << 2 | (rows[3][i] != 0) << 3);
      for (int i = a - 1; i <= b; ++i) {
        const int config = kConfigs.config[column[i + 1] | column[i + 2] << 4];
        if (config == 0 || config == 255) continue;
        std::int32_t ids[3];
        const std::size_t cube = (static_cast<std::size_t>(j - j0) * sx + (i - i0)) * 3;
        for (int t = flat.offset[config], n = 0; t < flat.offset[config + 1]; ++t) {
          const int edge = flat.edges[t];
          const int up = edge_layer[edge];
          std::int32_t& id = layer[up][cube + edge_offset[edge]];
          if (id < layer_first[up]) {
            id = static_cast<std::int32_t>(mesh.vertices.size());
            const int* e = flat.corner[edge];
            Eigen::Vector3d p = grid.Centre(i + e[0], j + e[1], k + up);
            p[e[3]] += half;
            mesh.vertices.push_back(p);
            if (smooth) corners.push_back(0);
          }
          if (smooth) ++corners[id];
          ids[n++] = id;
          if (n == 3) {
            mesh.triangles.emplace_back(ids[0], ids[1], ids[2]);
            n = 0;
          }
        }
      }
    }
  }

  const std::size_t nv = mesh.vertices.size();
  if (options.smoothing_iterations > 0) {
    // Neighbours: in a closed, consistently oriented mesh every edge a-b is used once as
    // a->b, so each vertex's neighbours are the vertices following it in its triangles
    // (duplicates from ambiguous faces removed).
    std::vector<std::int32_t> start(nv + 1, 0);
    for (std::size_t v = 0; v < nv; ++v) start[v + 1] = start[v] + corners[v];
    std::vector<std::int32_t> neighbours(start[nv]), fill(start.begin(), start.end() - 1);
    for (const Eigen::Vector3i& t : mesh.triangles)
      for (int e = 0; e < 3; ++e) neighbours[fill[t[e]]++] = t[(e + 1) % 3];
    // Compacted in place: neighbours of v at [begin[v], begin[v + 1]).
    std::vector<std::int32_t> begin(nv + 1, 0);
    std::int32_t used = 0;
    for (std::size_t v = 0; v < nv; ++v) {
      const std::int32_t from = start[v], to = start[v + 1];
      begin[v] = used;
      for (std::int32_t m = from; m < to; ++m)
        if (std::find(neighbours.data() + begin[v], neighbours.data() + used, neighbours[m]) ==
            neighbours.data() + used)
          neighbours[used++] = neighbours[m];
    }
    begin[nv] = used;
    // Single precision, 4 lanes (x y z 0): 0.1 um at pool scale, and one SIMD add per
    // neighbour.
    std::vector<Eigen::Array4f> position(nv), moved(nv);
    std::vector<float> inverse_count(nv);
    for (std::size_t v = 0; v < nv; ++v) {
      position[v] << mesh.vertices[v].cast<float>().array(), 0.0f;
      inverse_count[v] = begin[v + 1] > begin[v] ? 1.0f / static_cast<float>(begin[v + 1] - begin[v]) : 0.0f;
    }
    auto step = [&](float factor) {
      for (std::size_t v = 0; v < nv; ++v) {
        Eigen::Array4f sum = Eigen::Array4f::Zero();
        for (std::int32_t n = begin[v]; n < begin[v + 1]; ++n) sum += position[neighbours[n]];
        moved[v] = begin[v + 1] > begin[v] ? Eigen::Array4f(position[v] + factor * (sum * inverse_count[v] - position[v]))
                                           : position[v];
      }
      position.swap(moved);
    };
    for (int it = 0; it < options.smoothing_iterations; ++it) {
      step(static_cast<float>(options.lambda));
      step(static_cast<float>(options.mu));
    }
    // Normals (area-weighted face normals) from the single-precision positions.
    std::vector<Eigen::Vector3f> normal(nv, Eigen::Vector3f::Zero());
    for (const Eigen::Vector3i& t : mesh.triangles) {
      const Eigen::Vector3f a = position[t[0]].head<3>().matrix();
      const Eigen::Vector3f n =
          (position[t[1]].head<3>().matrix() - a).cross(position[t[2]].head<3>().matrix() - a);
      for (int e = 0; e < 3; ++e) normal[t[e]] += n;
    }
    mesh.normals.resize(nv);
    for (std::size_t v = 0; v < nv; ++v) {
      mesh.vertices[v] = position[v].head<3>().cast<double>().matrix();
      const float len = normal[v].norm();
      mesh.normals[v] = len > 0 ? Eigen::Vector3d((normal[v] / len).cast<double>()) : Eigen::Vector3d::UnitZ();
    }
    return mesh;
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
