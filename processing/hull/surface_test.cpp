// Marching cubes: closed, outward, edge-manifold meshes; accuracy against the exact
// visual hull (carved 4x finer) and against the true swimmer (volume, chamfer distance).
#include "processing/hull/surface.h"

#include <cstdio>
#include <algorithm>
#include <map>
#include <random>

#include <gtest/gtest.h>
#include <nanoflann.hpp>

#include "capture/sim/rigs.h"
#include "common/body/surface.h"
#include "processing/hull/hull_test_scenes.h"
#include "processing/hull/phantom.h"

namespace swimcap::processing::hull {
namespace {

struct PointCloud {
  std::vector<Eigen::Vector3d> pts;
  std::size_t kdtree_get_point_count() const { return pts.size(); }
  double kdtree_get_pt(std::size_t i, std::size_t d) const { return pts[i][static_cast<int>(d)]; }
  template <class B>
  bool kdtree_get_bbox(B&) const { return false; }
};
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>, PointCloud, 3>;

struct Distances {
  double mean = 0, max = 0;
};
Distances NearestDistances(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to) {
  PointCloud cloud{to};
  KdTree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  tree.buildIndex();
  Distances d;
  for (const Eigen::Vector3d& p : from) {
    unsigned index = 0;
    double sq = 0;
    tree.knnSearch(p.data(), 1, &index, &sq);
    d.mean += std::sqrt(sq);
    d.max = std::max(d.max, std::sqrt(sq));
  }
  d.mean /= static_cast<double>(from.size());
  return d;
}

// Closed and consistently oriented: every edge is used as often in each direction (an
// edge shared by two loops of one ambiguous cube face can be used twice each way).
void ExpectClosedManifold(const body::Mesh& mesh) {
  std::map<std::pair<int, int>, int> directed;
  for (const Eigen::Vector3i& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) ++directed[{t[e], t[(e + 1) % 3]}];
  for (const auto& [edge, count] : directed) {
    const auto twin = directed.find({edge.second, edge.first});
    ASSERT_TRUE(twin != directed.end()) << "edge without a twin: hole";
    ASSERT_EQ(twin->second, count) << "edge used more often one way: inconsistent orientation";
  }
}

TEST(HullSurface, EveryCubeCaseClosesAndFacesOutward) {
  VoxelGrid grid;
  grid.nx = grid.ny = grid.nz = 2;
  grid.voxel_size = 1;
  SurfaceOptions raw;
  raw.smoothing_iterations = 0;
  for (int config = 1; config < 256; ++config) {
    Occupancy occ(8);
    for (int c = 0; c < 8; ++c) occ[grid.Index(c & 1, (c >> 1) & 1, c >> 2)] = (config >> c) & 1;
    const body::Mesh mesh = SurfaceMesh(occ, grid, raw);
    ExpectClosedManifold(mesh);
    EXPECT_GT(mesh.SignedVolume(), 0) << "config " << config;
  }
  EXPECT_TRUE(CubeCase(0).empty());
  EXPECT_TRUE(CubeCase(255).empty());
  EXPECT_EQ(CubeCase(1).size(), 1u);
}

TEST(HullSurface, RandomOccupancyGivesClosedMeshWithSmoothing) {
  VoxelGrid grid;
  grid.nx = 14, grid.ny = 12, grid.nz = 10;
  grid.voxel_size = 0.01;
  std::mt19937 rng(7);
  Occupancy occ(grid.size());
  for (auto& v : occ) v = rng() % 2;
  const body::Mesh mesh = SurfaceMesh(occ, grid);
  ASSERT_TRUE(mesh.Check());
  ExpectClosedManifold(mesh);
  EXPECT_EQ(mesh.normals.size(), mesh.vertices.size());
  EXPECT_TRUE(SurfaceMesh(Occupancy(grid.size(), 0), grid).vertices.empty());
}

TEST(HullSurface, BoxVolumeAndPhantomReport) {
  VoxelGrid grid;
  grid.nx = 30, grid.ny = 20, grid.nz = 20;
  grid.voxel_size = 0.01;
  Occupancy occ(grid.size(), 0);
  for (int k = 5; k < 15; ++k)
    for (int j = 4; j < 16; ++j)
      for (int i = 3; i < 23; ++i) occ[grid.Index(i, j, k)] = 1;
  occ[grid.Index(27, 2, 2)] = 1;  // a lone phantom voxel
  std::vector<std::uint8_t> views(grid.size(), 6);
  views[grid.Index(3, 4, 5)] = 2;
  Occupancy largest;
  const HullReport report = AnalyzeHull(occ, grid, views, 6, &largest);
  EXPECT_EQ(report.voxels, 20u * 12 * 10 + 1);
  EXPECT_EQ(report.components, 2u);
  EXPECT_EQ(report.largest_component_voxels, 2400u);
  EXPECT_EQ(report.phantom_component_voxels, 1u);
  EXPECT_EQ(report.low_view_voxels, 1u);
  EXPECT_NEAR(report.volume_m3, 2401e-6, 1e-12);
  EXPECT_EQ(largest[grid.Index(27, 2, 2)], 0);
  // Restricted to a range holding every occupied voxel: the same report and mesh; a range
  // leaving the phantom voxel out drops it.
  const VoxelRange all_occupied{{3, 2, 2}, {28, 16, 15}};
  Occupancy largest_within;
  const HullReport within = AnalyzeHull(occ, grid, views, 6, &largest_within, all_occupied);
  EXPECT_EQ(within.voxels, report.voxels);
  EXPECT_EQ(within.components, report.components);
  EXPECT_EQ(within.low_view_voxels, report.low_view_voxels);
  EXPECT_TRUE(within.bounds.isApprox(report.bounds));
  EXPECT_TRUE(largest_within == largest);
  const HullReport cut = AnalyzeHull(occ, grid, views, 6, nullptr, VoxelRange{{0, 0, 0}, {24, 20, 20}});
  EXPECT_EQ(cut.components, 1u);
  EXPECT_EQ(cut.voxels, 2400u);
  for (int smoothing : {0, 4}) {
    SurfaceOptions o;
    o.smoothing_iterations = smoothing;
    const body::Mesh whole = SurfaceMesh(occ, grid, o), part = SurfaceMesh(occ, grid, o, all_occupied);
    EXPECT_EQ(whole.vertices, part.vertices);
    EXPECT_EQ(whole.triangles, part.triangles);
  }
  EXPECT_TRUE(SurfaceMesh(occ, grid, {}, VoxelRange{}).vertices.empty());
  SurfaceOptions raw;
  raw.smoothing_iterations = 0;
  const body::Mesh mesh = SurfaceMesh(largest, grid, raw);
  // Faces half a voxel outside the boundary centres, bevelled edges: 20x12x10 box minus
  // half-voxel bevels = 2400 - (edges 2*(19+11+9)*... ) within 10 %.
  EXPECT_NEAR(mesh.SignedVolume(), 2400e-6, 240e-6);
}

// The run-based labelling against a plain 6-connected flood fill on random grids
// (densities around the percolation threshold give many components of many shapes).
TEST(HullSurface, PhantomReportMatchesAFloodFill) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 12; ++trial) {
    VoxelGrid grid;
    grid.nx = 9 + trial, grid.ny = 7 + trial % 5, grid.nz = 6 + trial % 4;
    grid.voxel_size = 0.01;
    const double density = 0.2 + 0.03 * trial;
    Occupancy occ(grid.size());
    for (auto& v : occ) v = std::uniform_real_distribution<double>(0, 1)(rng) < density;
    std::vector<std::uint8_t> views(grid.size());
    for (auto& v : views) v = static_cast<std::uint8_t>(rng() % 7);
    // Reference: flood fill in raster order, labels 1, 2, ...
    std::vector<int> label(grid.size(), 0);
    std::vector<std::size_t> sizes{0};
    std::size_t voxels = 0, low = 0;
    for (int k = 0; k < grid.nz; ++k)
      for (int j = 0; j < grid.ny; ++j)
        for (int i = 0; i < grid.nx; ++i) {
          const std::size_t v = grid.Index(i, j, k);
          if (!occ[v]) continue;
          ++voxels;
          low += views[v] < 4;
          if (label[v]) continue;
          const int id = static_cast<int>(sizes.size());
          std::vector<Eigen::Vector3i> stack{{i, j, k}};
          label[v] = id;
          std::size_t size = 0;
          while (!stack.empty()) {
            const Eigen::Vector3i p = stack.back();
            stack.pop_back();
            ++size;
            for (int a = 0; a < 3; ++a)
              for (int s : {-1, 1}) {
                Eigen::Vector3i q = p;
                q[a] += s;
                if (q.minCoeff() < 0 || q.x() >= grid.nx || q.y() >= grid.ny || q.z() >= grid.nz) continue;
                const std::size_t n = grid.Index(q.x(), q.y(), q.z());
                if (occ[n] && !label[n]) {
                  label[n] = id;
                  stack.push_back(q);
                }
              }
          }
          sizes.push_back(size);
        }
    const auto largest = static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
    Occupancy only;
    const HullReport report = AnalyzeHull(occ, grid, views, 4, &only);
    EXPECT_EQ(report.voxels, voxels) << trial;
    EXPECT_EQ(report.low_view_voxels, low) << trial;
    EXPECT_EQ(report.components, sizes.size() - 1) << trial;
    EXPECT_EQ(report.largest_component_voxels, sizes[largest]) << trial;
    EXPECT_EQ(report.phantom_component_voxels, voxels - sizes[largest]) << trial;
    std::size_t differ = 0;
    for (std::size_t v = 0; v < occ.size(); ++v) differ += only[v] != (label[v] == largest && largest > 0);
    EXPECT_EQ(differ, 0u) << trial;
  }
}

TEST(HullSurface, MeshWithinHalfAVoxelOfTheExactVisualHull) {
  // Sphere, box and capsule (as in carver_test.cpp), exact silhouettes rendered once per
  // shape (the cameras' pixel rays shared) and carved at 2 cm and at 5 mm (the exact
  // visual hull).
  const Rig rig = sim::Pool6Rig();
  std::vector<testing::RayCache> rays(rig.cameras.begin(), rig.cameras.end());
  std::vector<std::pair<const char*, body::PosedPrimitives>> shapes(3);
  shapes[0].first = "sphere r=0.18";
  shapes[0].second.capsules.push_back(
      {Eigen::Vector3d(0.02, -0.01, -0.7), Eigen::Vector3d(0.02, -0.01, -0.7), 0.18, -1});
  shapes[1].first = "box 0.4x0.24x0.16";
  body::Box b;
  b.centre_in_world = Eigen::Vector3d(0, 0.01, -0.72);
  b.world_from_box = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, 0.2, 1).normalized()).toRotationMatrix();
  b.half_extents = Eigen::Vector3d(0.2, 0.12, 0.08);
  shapes[1].second.boxes.push_back(b);
  shapes[2].first = "capsule r=0.11";
  shapes[2].second.capsules.push_back(
      {Eigen::Vector3d(-0.12, -0.05, -0.75), Eigen::Vector3d(0.14, 0.08, -0.62), 0.11, -1});
  const Eigen::AlignedBox3d volume(Eigen::Vector3d(-0.32, -0.28, -0.98), Eigen::Vector3d(0.32, 0.28, -0.40));
  const double coarse = 0.02;
  HullOptions options;
  options.volume = volume;
  options.voxel_size = coarse;
  const Carver coarse_carver(rig, options);
  options.voxel_size = coarse / 4;
  const Carver fine_carver(rig, options);
  SurfaceOptions raw;
  raw.smoothing_iterations = 0;
  for (const auto& [name, solid] : shapes) {
    SCOPED_TRACE(name);
    std::vector<cv::Mat> sils;
    for (std::size_t c = 0; c < rig.cameras.size(); ++c)
      sils.push_back(testing::RenderSilhouette(rig.cameras[c], solid, rays[c]));
    const Occupancy c = coarse_carver.Carve(sils), f = fine_carver.Carve(sils);
    const body::Mesh exact = SurfaceMesh(f, fine_carver.grid(), raw);
    for (int smoothing : {0, 4}) {
      SurfaceOptions o;
      o.smoothing_iterations = smoothing;
      const body::Mesh mesh = SurfaceMesh(c, coarse_carver.grid(), o);
      const Distances to_exact = NearestDistances(mesh.vertices, exact.vertices);
      const Distances from_exact = NearestDistances(exact.vertices, mesh.vertices);
      std::printf("%s: 2 cm mesh (%d smoothing iterations) vs exact visual hull (5 mm): mean %.2f mm, max %.2f mm; "
                  "back: mean %.2f mm; volume %.1f vs %.1f cm^3\n",
                  name, smoothing, to_exact.mean * 1e3, to_exact.max * 1e3, from_exact.mean * 1e3,
                  mesh.SignedVolume() * 1e6, exact.SignedVolume() * 1e6);
      EXPECT_LT(to_exact.mean, 0.5 * coarse);
      EXPECT_LT(from_exact.mean, 0.5 * coarse);
      EXPECT_LT(to_exact.max, 2.0 * coarse);
    }
  }
}

TEST(HullSurface, SwimmerVolumeAndChamferDistancePerFrame) {
  // A short stretch of the crawl (exact silhouettes, pixel rays shared over the frames).
  const Rig rig = sim::Pool6Rig();
  const double voxel = 0.015;
  HullOptions options;
  options.voxel_size = voxel;
  const Carver carver(rig, options);
  const VoxelGrid& grid = carver.grid();
  std::vector<testing::RayCache> rays(rig.cameras.begin(), rig.cameras.end());
  for (int t_ms : {300, 700, 1100}) {
    SCOPED_TRACE(t_ms);
    const body::PosedPrimitives solid = testing::SwimmerAt(Milliseconds(t_ms));
    std::vector<cv::Mat> sils;
    for (std::size_t c = 0; c < rig.cameras.size(); ++c)
      sils.push_back(testing::RenderSilhouette(rig.cameras[c], solid, rays[c]));
    const Occupancy occ = carver.Carve(sils);
    const HullReport report = AnalyzeHull(occ, grid, carver.views(), 6);
    const body::Mesh mesh = SurfaceMesh(occ, grid, {}, VoxelRange::All(grid), &carver.pool());
    // True volume: voxel centres of the same grid inside the body.
    std::size_t inside = 0;
    for (int k = 0; k < grid.nz; ++k)
      for (int j = 0; j < grid.ny; ++j)
        for (int i = 0; i < grid.nx; ++i) inside += solid.Contains(grid.Centre(i, j, k));
    const double true_volume = static_cast<double>(inside) * voxel * voxel * voxel;
    body::SurfaceSamplingOptions sampling;
    sampling.points_per_square_metre = 20000;
    std::vector<Eigen::Vector3d> truth;
    for (const auto& s : body::SampleSurface(solid, sampling))
      if (grid.Bounds().contains(s.point_in_world)) truth.push_back(s.point_in_world);
    const Distances to_truth = NearestDistances(mesh.vertices, truth);
    const Distances from_truth = NearestDistances(truth, mesh.vertices);
    std::printf("swimmer at %d ms, 1.5 cm: hull %.2f l (mesh %.2f l) vs true body %.2f l in the volume (+%.0f %%); "
                "chamfer hull->body %.1f mm (max %.1f), body->hull %.1f mm (max %.1f); %zu components, "
                "%zu phantom voxels, %zu voxels seen by < 6 cameras\n",
                t_ms, report.volume_m3 * 1e3, mesh.SignedVolume() * 1e3, true_volume * 1e3,
                100 * (report.volume_m3 / true_volume - 1), to_truth.mean * 1e3, to_truth.max * 1e3,
                from_truth.mean * 1e3, from_truth.max * 1e3, report.components, report.phantom_component_voxels,
                report.low_view_voxels);
    EXPECT_GT(report.volume_m3, 0.97 * true_volume);
    EXPECT_LT(report.volume_m3, 2.0 * true_volume);
    EXPECT_LT(from_truth.mean, voxel);
    EXPECT_LT(to_truth.mean, 3 * voxel);
  }
}

}  // namespace
}  // namespace swimcap::processing::hull
