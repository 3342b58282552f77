#include "processing/hull/surface.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <utility>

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
  return SurfaceMesh(occupancy, grid, options, VoxelRange::All(grid), nullptr);
}

body::Mesh SurfaceMesh(const Occupancy& occupancy, const VoxelGrid& grid, const SurfaceOptions& options,
                       const VoxelRange& within) {
  return SurfaceMesh(occupancy, grid, options, within, nullptr);
}

namespace {

// Cube layers [k_begin, k_end) meshed on their own. The x and y edges of the slab's first
// corner layer k_begin are the slab below's (it met them first, as the top of its last
// cube layer): the slab makes them too, lists them as `foreign`, and the stitch gives them
// the lower slab's ids, so the boundary vertices are shared and the mesh is the one a
// single pass over all layers makes (same vertex and triangle order).
struct Slab {
  int k_begin = 0, k_end = 0;
  std::vector<Eigen::Vector3d> vertices;   // local ids in creation order
  std::vector<Eigen::Vector3i> triangles;  // local ids
  std::vector<std::int32_t> slots[2];
  int top = 0;                  // slots[top]: ids of corner layer k_end's edges ...
  std::int32_t top_first = 0;   // ... the entries >= top_first are current
  std::vector<std::pair<std::int32_t, std::size_t>> foreign;  // (local id, slot entry in layer k_begin)
  std::vector<std::int32_t> global;  // local id -> mesh id
  std::int32_t vertex_offset = 0;    // mesh id of the first own vertex
  std::size_t triangle_offset = 0;
};

// [n * c / chunks, n * (c + 1) / chunks)
std::pair<std::size_t, std::size_t> Chunk(std::size_t n, int c, int chunks) {
  return {n * static_cast<std::size_t>(c) / chunks, n * static_cast<std::size_t>(c + 1) / chunks};
}

}  // namespace

body::Mesh SurfaceMesh(const Occupancy& occupancy, const VoxelGrid& grid, const SurfaceOptions& options,
                       const VoxelRange& within, WorkerPool* pool) {
  options.Check();
  body::Mesh mesh;
  if (occupancy.size() != grid.size()) throw OptionsError("occupancy", "size does not match the grid");
  const int nx = grid.nx, ny = grid.ny, nz = grid.nz;
  const VoxelRange w{within.lo.cwiseMax(Eigen::Vector3i::Zero()), within.hi.cwiseMin(Eigen::Vector3i(nx, ny, nz))};
  if (w.Empty()) return mesh;
  // Tasks per job: a few per thread so that uneven slabs even out.
  const int n_tasks = pool ? 4 * pool->slots() : 1;

  // Occupied extent [first, last] of every voxel row (j, k) (first > last: empty) and the
  // bounding box of the occupied voxels, in chunks of z.
  const std::size_t n_rows = static_cast<std::size_t>(ny) * nz;
  std::vector<std::int32_t> first(n_rows, nx), last(n_rows, -1);
  const int scan_tasks = std::min(n_tasks, w.hi.z() - w.lo.z());
  std::vector<Eigen::Vector3i> chunk_lo(scan_tasks, Eigen::Vector3i(nx, ny, nz)),
      chunk_hi(scan_tasks, Eigen::Vector3i(-1, -1, -1));
  RunTasks(pool, scan_tasks, [&](int task, int) {
    const auto [kb, ke] = Chunk(static_cast<std::size_t>(w.hi.z() - w.lo.z()), task, scan_tasks);
    Eigen::Vector3i lo = chunk_lo[task], hi = chunk_hi[task];
    for (int k = w.lo.z() + static_cast<int>(kb); k < w.lo.z() + static_cast<int>(ke); ++k)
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
    chunk_lo[task] = lo, chunk_hi[task] = hi;
  });
  Eigen::Vector3i lo(nx, ny, nz), hi(-1, -1, -1);
  for (int t = 0; t < scan_tasks; ++t) lo = lo.cwiseMin(chunk_lo[t]), hi = hi.cwiseMax(chunk_hi[t]);
  if (hi.x() < 0) return mesh;

  // Cubes join 2x2x2 voxel centres; cube (i, j, k) has corner voxel (i, j, k) lowest and
  // runs over lo-1 .. hi (voxels outside the grid are empty, so the mesh is closed).
  // A vertex sits on the edge from a corner voxel along an axis; ids are kept for two
  // layers of corners (k and k + 1). An id in a layer's slot is current iff it was made
  // since that layer was first reached (slot_first), so the slots are never cleared.
  const FlatCases& flat = Flat();
  const int i0 = lo.x() - 1, j0 = lo.y() - 1, k0 = lo.z() - 1;
  const int sx = hi.x() - lo.x() + 3, sy = hi.y() - lo.y() + 3;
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
  const int n_layers = hi.z() - k0 + 1;
  const int n_slabs = std::min(n_tasks, n_layers);
  std::vector<Slab> slabs(n_slabs);
  RunTasks(pool, n_slabs, [&](int s, int) {
    Slab& slab = slabs[s];
    const auto [b, e] = Chunk(static_cast<std::size_t>(n_layers), s, n_slabs);
    slab.k_begin = k0 + static_cast<int>(b);
    slab.k_end = k0 + static_cast<int>(e);
    for (auto& layer : slab.slots) layer.assign(static_cast<std::size_t>(sx) * sy * 3, -1);
    std::int32_t slot_first[2] = {0, 0};
    std::vector<std::uint8_t> column(static_cast<std::size_t>(nx) + 2);  // 4 voxel bits per i + 1
    // Surface cubes are about half the rows' occupied extents: reserve that much.
    std::size_t extent = 0;
    for (int k = std::max(slab.k_begin, 0); k <= std::min(slab.k_end, nz - 1); ++k)
      for (int j = 0; j < ny; ++j) {
        const std::size_t r = static_cast<std::size_t>(k) * ny + j;
        extent += first[r] <= last[r] ? last[r] - first[r] + 1 : 0;
      }
    slab.vertices.reserve(extent / 2);
    slab.triangles.reserve(extent);
    std::vector<Eigen::Vector3d>& vertices = slab.vertices;
    for (int k = slab.k_begin; k < slab.k_end; ++k) {
      const int p = (k - slab.k_begin) & 1;
      slot_first[p ^ 1] = static_cast<std::int32_t>(vertices.size());
      std::int32_t* layer[2] = {slab.slots[p].data(), slab.slots[p ^ 1].data()};
      const std::int32_t layer_first[2] = {slot_first[p], slot_first[p ^ 1]};
      const bool below_owns = s > 0 && k == slab.k_begin;
      for (int j = j0; j <= hi.y(); ++j) {
        const std::uint8_t* rows[4] = {row_of(j, k), row_of(j + 1, k), row_of(j, k + 1), row_of(j + 1, k + 1)};
        int a = nx, z = -1;
        for (int r = 0; r < 4; ++r) {
          if (!rows[r]) continue;
          const std::size_t index = static_cast<std::size_t>(k + (r >> 1)) * ny + j + (r & 1);
          a = std::min(a, first[index]);
          z = std::max(z, last[index]);
        }
        if (z < 0) continue;
        // column[i + 1]: the 4 voxels (i, j..j+1, k..k+1) as bits (dy + 2 dz), for i in a-1 .. z+1.
        for (int r = 0; r < 4; ++r)
          if (!rows[r]) rows[r] = zeros.data();
        column[a] = 0;      // voxel a - 1: before every row's first
        column[z + 2] = 0;  // voxel z + 1: after every row's last
        for (int i = a; i <= z; ++i)
          column[i + 1] = static_cast<std::uint8_t>((rows[0][i] != 0) | (rows[1][i] != 0) << 1 |
                                                    (rows[2][i] != 0) << 2 | (rows[3][i] != 0) << 3);
        for (int i = a - 1; i <= z; ++i) {
          const int config = kConfigs.config[column[i + 1] | column[i + 2] << 4];
          if (config == 0 || config == 255) continue;
          std::int32_t ids[3];
          const std::size_t cube = (static_cast<std::size_t>(j - j0) * sx + (i - i0)) * 3;
          for (int t = flat.offset[config], n = 0; t < flat.offset[config + 1]; ++t) {
            const int edge = flat.edges[t];
            const int up = edge_layer[edge];
            const std::size_t entry = cube + edge_offset[edge];
            std::int32_t& id = layer[up][entry];
            if (id < layer_first[up]) {
              id = static_cast<std::int32_t>(vertices.size());
              const int* c = flat.corner[edge];
              Eigen::Vector3d q = grid.Centre(i + c[0], j + c[1], k + up);
              q[c[3]] += half;
              vertices.push_back(q);
              if (below_owns && up == 0 && c[3] < 2) slab.foreign.emplace_back(id, entry);
            }
            ids[n++] = id;
            if (n == 3) {
              slab.triangles.emplace_back(ids[0], ids[1], ids[2]);
              n = 0;
            }
          }
        }
      }
    }
    slab.top = (slab.k_end - slab.k_begin) & 1;
    slab.top_first = slot_first[slab.top];
  });

  // Stitch: own vertices numbered in slab order, foreign ones take the lower slab's ids.
  std::size_t nv = 0, nt = 0;
  for (Slab& slab : slabs) {
    slab.vertex_offset = static_cast<std::int32_t>(nv);
    slab.triangle_offset = nt;
    nv += slab.vertices.size() - slab.foreign.size();
    nt += slab.triangles.size();
  }
  RunTasks(pool, n_slabs, [&](int s, int) {
    Slab& slab = slabs[s];
    slab.global.assign(slab.vertices.size(), -1);
    std::int32_t next = slab.vertex_offset;
    std::size_t f = 0;  // foreign is in creation order
    for (std::size_t v = 0; v < slab.vertices.size(); ++v) {
      if (f < slab.foreign.size() && slab.foreign[f].first == static_cast<std::int32_t>(v)) {
        ++f;
        continue;
      }
      slab.global[v] = next++;
    }
  });
  mesh.vertices.resize(nv);
  mesh.triangles.resize(nt);
  RunTasks(pool, n_slabs, [&](int s, int) {
    Slab& slab = slabs[s];
    for (const auto& [local, entry] : slab.foreign) {
      const Slab& below = slabs[s - 1];
      const std::int32_t id = below.slots[below.top][entry];
      if (id < below.top_first)  // every cube at a sign change uses the edge: a bug
        throw std::logic_error(fmt::format("SurfaceMesh: slab boundary vertex at layer {} has no owner", slab.k_begin));
      slab.global[local] = below.global[id];
    }
    for (std::size_t v = 0; v < slab.vertices.size(); ++v)
      if (slab.global[v] >= slab.vertex_offset) mesh.vertices[slab.global[v]] = slab.vertices[v];
    for (std::size_t t = 0; t < slab.triangles.size(); ++t) {
      const Eigen::Vector3i& l = slab.triangles[t];
      mesh.triangles[slab.triangle_offset + t] = {slab.global[l[0]], slab.global[l[1]], slab.global[l[2]]};
    }
  });
  slabs.clear();

  // Triangle corners at each vertex, in triangle order (3 t + corner): neighbours for the
  // smoothing and faces for the normals are gathered per vertex, in chunks of vertices.
  std::vector<std::int32_t> start(nv + 1, 0);
  for (const Eigen::Vector3i& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) ++start[t[e] + 1];
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<std::int32_t> incident(start[nv]);
  {
    std::vector<std::int32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t t = 0; t < nt; ++t)
      for (int e = 0; e < 3; ++e) incident[fill[mesh.triangles[t][e]]++] = static_cast<std::int32_t>(3 * t + e);
  }
  const int n_chunks = static_cast<int>(std::min<std::size_t>(n_tasks, std::max<std::size_t>(nv, 1)));
  auto next_corner = [&](std::int32_t c) -> std::int32_t { return mesh.triangles[c / 3][(c % 3 + 1) % 3]; };
  mesh.normals.resize(nv);

  if (options.smoothing_iterations > 0) {
    // Neighbours: in a closed, consistently oriented mesh every edge a-b is used once as
    // a->b, so each vertex's neighbours are the vertices following it in its triangles
    // (duplicates from ambiguous faces removed): neighbours of v at [start[v], end[v]).
    std::vector<std::int32_t> neighbours(start[nv]), end(nv);
    // Single precision, 4 lanes (x y z 0): 0.1 um at pool scale, and one SIMD add per
    // neighbour.
    std::vector<Eigen::Array4f> position(nv), moved(nv);
    std::vector<float> inverse_count(nv);
    RunTasks(pool, n_chunks, [&](int c, int) {
      const auto [vb, ve] = Chunk(nv, c, n_chunks);
      for (std::size_t v = vb; v < ve; ++v) {
        std::int32_t used = start[v];
        for (std::int32_t m = start[v]; m < start[v + 1]; ++m) {
          const std::int32_t n = next_corner(incident[m]);
          if (std::find(neighbours.data() + start[v], neighbours.data() + used, n) == neighbours.data() + used)
            neighbours[used++] = n;
        }
        end[v] = used;
        position[v] << mesh.vertices[v].cast<float>().array(), 0.0f;
        inverse_count[v] = used > start[v] ? 1.0f / static_cast<float>(used - start[v]) : 0.0f;
      }
    });
    auto step = [&](float factor) {
      RunTasks(pool, n_chunks, [&](int c, int) {
        const auto [vb, ve] = Chunk(nv, c, n_chunks);
        for (std::size_t v = vb; v < ve; ++v) {
          Eigen::Array4f sum = Eigen::Array4f::Zero();
          for (std::int32_t n = start[v]; n < end[v]; ++n) sum += position[neighbours[n]];
          moved[v] = end[v] > start[v] ? Eigen::Array4f(position[v] + factor * (sum * inverse_count[v] - position[v]))
                                       : position[v];
        }
      });
      position.swap(moved);
    };
    for (int it = 0; it < options.smoothing_iterations; ++it) {
      step(static_cast<float>(options.lambda));
      step(static_cast<float>(options.mu));
    }
    // Normals (area-weighted face normals, summed in triangle order) from the
    // single-precision positions: face normals in chunks of triangles, then per vertex.
    std::vector<Eigen::Vector3f> face(nt);
    RunTasks(pool, n_chunks, [&](int c, int) {
      const auto [tb, te] = Chunk(nt, c, n_chunks);
      for (std::size_t f = tb; f < te; ++f) {
        const Eigen::Vector3i& t = mesh.triangles[f];
        const Eigen::Vector3f a = position[t[0]].head<3>().matrix();
        face[f] = (position[t[1]].head<3>().matrix() - a).cross(position[t[2]].head<3>().matrix() - a);
      }
    });
    RunTasks(pool, n_chunks, [&](int c, int) {
      const auto [vb, ve] = Chunk(nv, c, n_chunks);
      for (std::size_t v = vb; v < ve; ++v) {
        Eigen::Vector3f normal = Eigen::Vector3f::Zero();
        for (std::int32_t m = start[v]; m < start[v + 1]; ++m) normal += face[incident[m] / 3];
        mesh.vertices[v] = position[v].head<3>().cast<double>().matrix();
        const float len = normal.norm();
        mesh.normals[v] = len > 0 ? Eigen::Vector3d((normal / len).cast<double>()) : Eigen::Vector3d::UnitZ();
      }
    });
    return mesh;
  }
  std::vector<Eigen::Vector3d> face(nt);
  RunTasks(pool, n_chunks, [&](int c, int) {
    const auto [tb, te] = Chunk(nt, c, n_chunks);
    for (std::size_t f = tb; f < te; ++f) {
      const Eigen::Vector3i& t = mesh.triangles[f];
      face[f] = (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    }
  });
  RunTasks(pool, n_chunks, [&](int c, int) {
    const auto [vb, ve] = Chunk(nv, c, n_chunks);
    for (std::size_t v = vb; v < ve; ++v) {
      Eigen::Vector3d normal = Eigen::Vector3d::Zero();
      for (std::int32_t m = start[v]; m < start[v + 1]; ++m) normal += face[incident[m] / 3];
      const double len = normal.norm();
      mesh.normals[v] = len > 0 ? Eigen::Vector3d(normal / len) : Eigen::Vector3d::UnitZ();
    }
  });
  return mesh;
}

}  // namespace swimcap::processing::hull
