// bench_hull: visual hull carving speed against the straightforward carver measured in
// the same run (every voxel centre projected into every camera with the full distortion
// model, single thread, stopping at the first camera that rejects it; NaiveCarve).
// Scenes: the sim's front-crawl swimmer in pool6 (6 PAL cameras) at 1 cm and 5 mm, and
// the walker in gaitlab8 (8 cameras) at 1 cm. Meshing is timed separately.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "capture/sim/rigs.h"
#include "capture/sim/world.h"
#include "common/time.h"
#include "processing/hull/carver.h"
#include "processing/hull/hull_test_scenes.h"
#include "processing/hull/phantom.h"
#include "processing/hull/surface.h"

namespace hull = swimcap::processing::hull;
using swimcap::Milliseconds;
using swimcap::NowMonotonic;
using swimcap::ToMilliseconds;

namespace {

void Run(const char* label, const swimcap::Rig& rig, const char* motion_name, double voxel, int frames) {
  auto motion = swimcap::sim::MakeMotion(motion_name, *rig.volume);
  if (!motion) return;
  std::vector<std::vector<cv::Mat>> sils;
  for (int f = 0; f < 4; ++f)
    sils.push_back(hull::testing::RenderSilhouettes(rig.cameras, (*motion)->Pose(Milliseconds(200 + 300 * f))));
  hull::HullOptions options;
  options.voxel_size = voxel;
  options.threads = 2;
  auto t0 = NowMonotonic();
  const hull::Carver carver(rig, options);
  const double build_ms = ToMilliseconds(NowMonotonic() - t0);
  const hull::VoxelGrid& grid = carver.grid();
  hull::Occupancy occ;
  const hull::VoxelRange all = hull::VoxelRange::All(grid);
  carver.CarveInto(sils[0], all, occ);  // warm-up
  t0 = NowMonotonic();
  for (int i = 0; i < frames; ++i) carver.CarveInto(sils[i % 4], all, occ);
  const double fast_ms = ToMilliseconds(NowMonotonic() - t0) / frames;
  // Tracked region of interest (previous hull's box + 10 cm), as the CLI does.
  const hull::HullReport report = hull::AnalyzeHull(occ, grid, carver.views(), 0);
  Eigen::AlignedBox3d box = report.bounds;
  box.min().array() -= 0.10;
  box.max().array() += 0.10;
  const hull::VoxelRange roi = hull::VoxelRange::FromBox(grid, box);
  t0 = NowMonotonic();
  for (int i = 0; i < frames; ++i) carver.CarveInto(sils[(frames - 1) % 4], roi, occ);
  const double roi_ms = ToMilliseconds(NowMonotonic() - t0) / frames;
  // Meshing (4 Taubin iterations, the default) of the last hull.
  const int mesh_runs = std::max(3, frames / 10);
  std::size_t vertices = 0;
  t0 = NowMonotonic();
  for (int i = 0; i < mesh_runs; ++i) vertices = hull::SurfaceMesh(occ, grid).vertices.size();
  const double mesh_ms = ToMilliseconds(NowMonotonic() - t0) / mesh_runs;
  // Baseline: one frame, whole volume.
  t0 = NowMonotonic();
  const hull::Occupancy naive =
      hull::NaiveCarve(carver.cameras(), grid, sils[0], carver.allowed_rejections(), options.min_views, all);
  const double naive_ms = ToMilliseconds(NowMonotonic() - t0);
  hull::Occupancy check;
  carver.CarveInto(sils[0], all, check);
  const bool identical = naive == check;

  std::printf("%s: %zu cameras, %dx%dx%d voxels of %.0f mm (%.1f M), hull %zu voxels, mesh %zu vertices\n", label,
              carver.cameras().size(), grid.nx, grid.ny, grid.nz, voxel * 1e3, grid.size() / 1e6, report.voxels,
              vertices);
  std::printf("  lookup tables: %.1f MiB, built in %.0f ms (2 threads)\n", carver.table_bytes() / 1048576.0, build_ms);
  std::printf("  straightforward carver (1 thread, every voxel): %.1f ms/hull = %.2f hulls/s\n", naive_ms,
              1000.0 / naive_ms);
  std::printf("  fast carver, whole volume, 2 threads:          %.2f ms/hull = %.0f hulls/s  ratio %.0fx\n", fast_ms,
              1000.0 / fast_ms, naive_ms / fast_ms);
  std::printf("  fast carver, tracked ROI (+10 cm), 2 threads:  %.2f ms/hull = %.0f hulls/s  ratio %.0fx\n", roi_ms,
              1000.0 / roi_ms, naive_ms / roi_ms);
  std::printf("  meshing (marching cubes + 4 Taubin iterations): %.2f ms/frame\n", mesh_ms);
  std::printf("  fast == straightforward occupancy: %s\n", identical ? "identical" : "DIFFERENT");
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::string(argv[1]) == "--quick";
  Run("pool6 1 cm", swimcap::sim::Pool6Rig(), "crawl", 0.01, quick ? 20 : 200);
  Run("pool6 5 mm", swimcap::sim::Pool6Rig(), "crawl", 0.005, quick ? 4 : 20);
  Run("gaitlab8 1 cm", swimcap::sim::GaitLab8Rig(), "gait", 0.01, quick ? 8 : 50);
  return 0;
}
