// Marching cubes in z slabs on worker threads: the stitched mesh is the single-thread
// mesh (same vertices, triangles and normals, in the same order; no vertex made twice at a
// slab boundary) and is closed, for random grids (every kind of boundary crossing) and a
// carved swimmer meshed on the carver's own threads.
#include <algorithm>
#include <array>
#include <map>
#include <random>
#include <set>
#include <string>
#include <tuple>

#include <gtest/gtest.h>

#include "capture/sim/rigs.h"
#include "processing/hull/hull_test_scenes.h"
#include "processing/hull/surface.h"

namespace swimcap::processing::hull {
namespace {

using Corner = std::tuple<double, double, double>;
using Face = std::array<Corner, 3>;

// Triangles as corner positions, rotated to start at the smallest corner (orientation
// kept): independent of vertex numbering and triangle order.
std::multiset<Face> FacesOf(const body::Mesh& mesh) {
  std::multiset<Face> faces;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    Face f;
    for (int e = 0; e < 3; ++e) f[e] = {mesh.vertices[t[e]].x(), mesh.vertices[t[e]].y(), mesh.vertices[t[e]].z()};
    std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
    faces.insert(f);
  }
  return faces;
}

// Every directed edge has a twin used as often the other way: no hole, one orientation.
void ExpectWatertight(const body::Mesh& mesh) {
  std::map<std::pair<int, int>, int> directed;
  for (const Eigen::Vector3i& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) ++directed[{t[e], t[(e + 1) % 3]}];
  for (const auto& [edge, count] : directed) {
    const auto twin = directed.find({edge.second, edge.first});
    ASSERT_TRUE(twin != directed.end()) << "hole at edge " << edge.first << "-" << edge.second;
    ASSERT_EQ(twin->second, count) << "inconsistent orientation at edge " << edge.first << "-" << edge.second;
  }
}

// Same vertex count, no vertex made twice (a slab boundary vertex made by both slabs would
// be a second vertex at the same place), same triangles up to order, watertight; then the
// same arrays exactly. `full`: also the order-free checks (the slow part under sanitizers;
// exact equality implies them).
void ExpectSameMesh(const body::Mesh& serial, const body::Mesh& parallel, const std::string& what, bool full) {
  SCOPED_TRACE(what);
  ASSERT_GT(serial.triangles.size(), 0u);
  ASSERT_EQ(parallel.vertices.size(), serial.vertices.size());
  ASSERT_EQ(parallel.triangles.size(), serial.triangles.size());
  if (full) {
    std::set<Corner> distinct;
    for (const Eigen::Vector3d& v : parallel.vertices) distinct.insert({v.x(), v.y(), v.z()});
    EXPECT_EQ(distinct.size(), parallel.vertices.size()) << "duplicate vertices";
    EXPECT_TRUE(FacesOf(parallel) == FacesOf(serial)) << "triangles differ";
    ExpectWatertight(parallel);
  }
  EXPECT_TRUE(parallel.vertices == serial.vertices) << "vertex order differs";
  EXPECT_TRUE(parallel.triangles == serial.triangles) << "triangle order differs";
  EXPECT_TRUE(parallel.normals == serial.normals) << "normals differ";
}

TEST(HullSurfaceParallel, RandomGridsEqualTheSingleThreadMesh) {
  VoxelGrid grid;
  grid.nx = 15, grid.ny = 11, grid.nz = 29;
  grid.voxel_size = 0.01;
  std::mt19937 rng(11);
  WorkerPool pools[] = {WorkerPool(2), WorkerPool(5)};  // 8 and 20 slabs
  for (int trial = 0; trial < 4; ++trial) {
    // Dense noise (every boundary case) and sparser voxels (empty slabs, thin layers).
    Occupancy occ(grid.size(), 0);
    const unsigned percent = trial % 2 ? 50 : 12;
    for (auto& v : occ) v = rng() % 100 < percent;
    const VoxelRange within = trial < 2 ? VoxelRange::All(grid) : VoxelRange{{2, 1, 4}, {13, 10, 24}};
    for (int smoothing : {0, 4}) {
      SurfaceOptions o;
      o.smoothing_iterations = smoothing;
      const body::Mesh serial = SurfaceMesh(occ, grid, o, within, nullptr);
      if (smoothing == 0) ExpectWatertight(serial);
      for (WorkerPool& pool : pools)
        ExpectSameMesh(serial, SurfaceMesh(occ, grid, o, within, &pool),
                       "trial " + std::to_string(trial) + ", smoothing " + std::to_string(smoothing) + ", " +
                           std::to_string(pool.slots()) + " threads",
                       smoothing == 0 && &pool == &pools[0]);
    }
  }
  // Fewer cube layers than slabs: one occupied layer.
  Occupancy flat(grid.size(), 0);
  for (int j = 3; j < 9; ++j)
    for (int i = 2; i < 12; ++i) flat[grid.Index(i, j, 20)] = 1;
  ExpectSameMesh(SurfaceMesh(flat, grid, {}, VoxelRange::All(grid), nullptr),
                 SurfaceMesh(flat, grid, {}, VoxelRange::All(grid), &pools[1]), "one layer", true);
  EXPECT_TRUE(SurfaceMesh(Occupancy(grid.size(), 0), grid, {}, VoxelRange::All(grid), &pools[0]).vertices.empty());
}

TEST(HullSurfaceParallel, SwimmerOnTheCarversThreads) {
  const Rig rig = sim::Pool6Rig();
  HullOptions options;
  options.voxel_size = 0.015;
  options.threads = 3;
  const Carver carver(rig, options);
  for (int f = 0; f < 2; ++f) {
    CarveStats stats;
    Occupancy occ;
    carver.CarveInto(testing::SplatSilhouettes(carver.cameras(), testing::SwimmerAt(Milliseconds(150 + 600 * f))),
                     VoxelRange::All(carver.grid()), occ, &stats);
    const body::Mesh serial = SurfaceMesh(occ, carver.grid(), {}, stats.kept, nullptr);
    EXPECT_GT(serial.vertices.size(), 1000u);
    ExpectSameMesh(serial, SurfaceMesh(occ, carver.grid(), {}, stats.kept, &carver.pool()), "swimmer", f == 0);
  }
}

}  // namespace
}  // namespace swimcap::processing::hull
