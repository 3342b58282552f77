// bench_hull: visual hull carving speed against the straightforward carver measured in
// the same run (every voxel centre projected into every camera with the full distortion
// model, single thread, stopping at the first camera that rejects it; NaiveCarve).
// Scenes: the sim's front-crawl swimmer in pool6 (6 PAL cameras) at 1 cm (centre and
// footprint rules) and 5 mm, and the walker in gaitlab8 (8 cameras) at 1 cm. Meshing
// (marching cubes, raw and with the default smoothing) is timed separately, on one thread
// (the baseline) and in z slabs on the carver's 2 threads, against the 5 ms goal. Each figure is
// the best of 3 batches (the straightforward carver: of 2 single runs); wall times are
// printed with the process CPU time they took: the machine is shared, and CPU time over
// wall time shows how much of the 2 cores the run actually had.
//   bench_hull [--quick] [--scene NAME]   NAME: pool6-1cm pool6-1cm-footprint pool6-5mm gaitlab8-1cm
//   bench_hull --ply DIR                  three swimmer meshes and a picture of them
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <string>
#include <vector>

#include "capture/sim/rigs.h"
#include "common/body/ply.h"
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <limits>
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

double CpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// Wall and CPU milliseconds per call of `body`: `batches` batches of `runs` calls, the
// batch with the least wall time (the one least disturbed by the machine's other load).
struct Timing {
  double wall_ms = 0, cpu_ms = 0;
};
template <typename F>
Timing Time(int runs, F&& body, int batches = 3) {
  Timing best{1e300, 0};
  for (int b = 0; b < batches; ++b) {
    const auto t0 = NowMonotonic();
    const double c0 = CpuMs();
    for (int i = 0; i < runs; ++i) body(i);
    const Timing t{ToMilliseconds(NowMonotonic() - t0) / runs, (CpuMs() - c0) / runs};
    if (t.wall_ms < best.wall_ms) best = t;
  }
  return best;
}

struct Scene {
  const char* name;
  swimcap::Rig rig;
  const char* motion;
  double voxel;
  hull::OccupancyRule rule;
  int frames, quick_frames;
};

void Run(const Scene& scene, bool quick) {
  const swimcap::Rig& rig = scene.rig;
  auto motion = swimcap::sim::MakeMotion(scene.motion, *rig.volume);
  if (!motion) return;
  const int frames = quick ? scene.quick_frames : scene.frames / 3;
  std::vector<std::vector<cv::Mat>> sils;
  for (int f = 0; f < 4; ++f)
    sils.push_back(hull::testing::RenderSilhouettes(rig.cameras, (*motion)->Pose(Milliseconds(200 + 300 * f))));
  hull::HullOptions options;
  options.voxel_size = scene.voxel;
  options.threads = 2;
  options.rule = scene.rule;
  auto t0 = NowMonotonic();
  const hull::Carver carver(rig, options);
  const double build_ms = ToMilliseconds(NowMonotonic() - t0);
  const hull::VoxelGrid& grid = carver.grid();
  hull::Occupancy occ;
  hull::CarveStats carved;
  const hull::VoxelRange all = hull::VoxelRange::All(grid);
  carver.CarveInto(sils[0], all, occ);  // warm-up
  const Timing fast = Time(frames, [&](int i) { carver.CarveInto(sils[i % 4], all, occ, &carved); });
  // Tracked region of interest (previous hull's box + 10 cm), as the CLI does.
  const hull::HullReport report = hull::AnalyzeHull(occ, grid, carver.views(), 0, nullptr, carved.kept);
  Eigen::AlignedBox3d box = report.bounds;
  box.min().array() -= 0.10;
  box.max().array() += 0.10;
  const hull::VoxelRange roi = hull::VoxelRange::FromBox(grid, box);
  const Timing tracked = Time(frames, [&](int) { carver.CarveInto(sils[(frames - 1) % 4], roi, occ, &carved); });
  // Phantom report and meshing of the last hull within the kept range, as the stage does:
  // raw marching cubes, and with the default 4 Taubin iterations.
  const int mesh_runs = std::max(5, frames / 4);
  const Timing analyze =
      Time(mesh_runs, [&](int) { (void)hull::AnalyzeHull(occ, grid, carver.views(), 0, nullptr, carved.kept); });
  hull::SurfaceOptions raw;
  raw.smoothing_iterations = 0;
  std::size_t vertices = 0, triangles = 0;
  // Single thread (the baseline) and in z slabs on the carver's 2 threads, interleaved.
  hull::WorkerPool* threads = &carver.pool();
  Timing mesh_raw{1e300, 0}, mesh{1e300, 0}, mesh_raw_par{1e300, 0}, mesh_par{1e300, 0};
  bool same_mesh = true;
  for (int round = 0; round < 3; ++round) {
    auto best = [](Timing& keep, const Timing& t) {
      if (t.wall_ms < keep.wall_ms) keep = t;
    };
    best(mesh_raw, Time(mesh_runs, [&](int) {
           vertices = hull::SurfaceMesh(occ, grid, raw, carved.kept, nullptr).vertices.size();
         }, 1));
    best(mesh_raw_par, Time(mesh_runs, [&](int) {
           same_mesh &= hull::SurfaceMesh(occ, grid, raw, carved.kept, threads).vertices.size() == vertices;
         }, 1));
    best(mesh, Time(mesh_runs, [&](int) {
           triangles = hull::SurfaceMesh(occ, grid, {}, carved.kept, nullptr).triangles.size();
         }, 1));
    best(mesh_par, Time(mesh_runs, [&](int) {
           same_mesh &= hull::SurfaceMesh(occ, grid, {}, carved.kept, threads).triangles.size() == triangles;
         }, 1));
  }
  same_mesh &= hull::SurfaceMesh(occ, grid, {}, carved.kept, threads).vertices ==
               hull::SurfaceMesh(occ, grid, {}, carved.kept, nullptr).vertices;
  const Timing mesh_whole =
      Time(mesh_runs, [&](int) { triangles = hull::SurfaceMesh(occ, grid, {}, hull::VoxelRange::All(grid), threads)
                                                 .triangles.size(); });
  // Baseline: one frame, whole volume.
  hull::Occupancy naive;
  const Timing straight = Time(
      1,
      [&](int) {
        naive = hull::NaiveCarve(carver.cameras(), grid, sils[0], carver.allowed_rejections(), options.min_views, all,
                                 options.rule);
      },
      quick ? 1 : 2);
  hull::Occupancy check;
  hull::CarveStats stats;
  carver.CarveInto(sils[0], all, check, &stats);
  const bool identical = naive == check;

  std::printf("%s (%s rule): %zu cameras, %dx%dx%d voxels of %.0f mm (%.1f M), hull %zu voxels, mesh %zu vertices, "
              "%zu triangles\n",
              scene.name, hull::OccupancyRuleName(scene.rule), carver.cameras().size(), grid.nx, grid.ny, grid.nz,
              scene.voxel * 1e3, grid.size() / 1e6, report.voxels, vertices, triangles);
  std::printf("  lookup tables: %.1f MiB, built in %.0f ms (2 threads)\n", carver.table_bytes() / 1048576.0, build_ms);
  std::printf("  per hull: %llu blocks, %llu rectangle sums, %llu voxel look-ups, %llu footprint sums\n",
              static_cast<unsigned long long>(stats.blocks_visited), static_cast<unsigned long long>(stats.rect_tests),
              static_cast<unsigned long long>(stats.voxel_tests), static_cast<unsigned long long>(stats.footprint_sums));
  std::printf("  straightforward carver (1 thread, every voxel): %8.2f ms/hull (cpu %8.2f) = %7.2f hulls/s\n",
              straight.wall_ms, straight.cpu_ms, 1000.0 / straight.wall_ms);
  std::printf("  fast carver, whole volume, 2 threads:           %8.3f ms/hull (cpu %8.3f) = %7.0f hulls/s  ratio %.0fx\n",
              fast.wall_ms, fast.cpu_ms, 1000.0 / fast.wall_ms, straight.wall_ms / fast.wall_ms);
  std::printf("  fast carver, tracked ROI (+10 cm), 2 threads:   %8.3f ms/hull (cpu %8.3f) = %7.0f hulls/s  ratio %.0fx\n",
              tracked.wall_ms, tracked.cpu_ms, 1000.0 / tracked.wall_ms, straight.wall_ms / tracked.wall_ms);
  constexpr double kMeshGoalMs = 5.0;  // issue #8: meshing <= 5 ms per frame
  std::printf("  meshing, marching cubes only, 1 thread:         %8.3f ms/frame (cpu %8.3f)  %.0fx faster than carving "
              "naively\n",
              mesh_raw.wall_ms, mesh_raw.cpu_ms, straight.wall_ms / mesh_raw.wall_ms);
  std::printf("  meshing, marching cubes only, 2 threads:        %8.3f ms/frame (cpu %8.3f)  %.2fx the 1-thread time\n",
              mesh_raw_par.wall_ms, mesh_raw_par.cpu_ms, mesh_raw.wall_ms / mesh_raw_par.wall_ms);
  std::printf("  meshing + 4 Taubin iterations, 1 thread:        %8.3f ms/frame (cpu %8.3f)  %.2fx the 5 ms goal\n",
              mesh.wall_ms, mesh.cpu_ms, mesh.wall_ms / kMeshGoalMs);
  std::printf("  meshing + 4 Taubin iterations, 2 threads:       %8.3f ms/frame (cpu %8.3f)  %.2fx the 1-thread time, "
              "%.2fx the 5 ms goal (%s)\n",
              mesh_par.wall_ms, mesh_par.cpu_ms, mesh.wall_ms / mesh_par.wall_ms, mesh_par.wall_ms / kMeshGoalMs,
              mesh_par.wall_ms <= kMeshGoalMs ? "met" : "MISSED");
  std::printf("  the same, scanning the whole grid, 2 threads:   %8.3f ms/frame (cpu %8.3f)\n", mesh_whole.wall_ms,
              mesh_whole.cpu_ms);
  std::printf("  2-thread mesh == 1-thread mesh: %s\n", same_mesh ? "identical" : "DIFFERENT");
  std::printf("  phantom report (components, low-view voxels):   %8.3f ms/frame (cpu %8.3f)\n", analyze.wall_ms,
              analyze.cpu_ms);
  std::printf("  fast == straightforward occupancy: %s\n", identical ? "identical" : "DIFFERENT");
  std::fflush(stdout);
}

}  // namespace

// Orthographic z-buffer picture of a mesh seen from `view_from_world` (x right, y down,
// z toward the viewer is -z_view), Lambert shading with a head light.
void DrawMesh(const swimcap::body::Mesh& mesh, const Eigen::Matrix3d& view_from_world, const Eigen::Vector3d& centre,
              double px_per_m, cv::Mat& image, cv::Rect panel) {
  cv::Mat depth(panel.height, panel.width, CV_64F, cv::Scalar(std::numeric_limits<double>::infinity()));
  std::vector<Eigen::Vector3d> v;
  for (const auto& p : mesh.vertices) {
    Eigen::Vector3d q = view_from_world * (p - centre);
    v.emplace_back(panel.width / 2.0 + q.x() * px_per_m, panel.height / 2.0 + q.y() * px_per_m, q.z());
  }
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d &a = v[t[0]], &b = v[t[1]], &c = v[t[2]];
    const Eigen::Vector3d n =
        (view_from_world * (mesh.vertices[t[1]] - mesh.vertices[t[0]]))
            .cross(view_from_world * (mesh.vertices[t[2]] - mesh.vertices[t[0]])).normalized();
    const double shade = std::abs(n.z());
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(panel.width - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(panel.height - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
    const double area = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (std::abs(area) < 1e-12) continue;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double w0 = ((b.x() - x) * (c.y() - y) - (c.x() - x) * (b.y() - y)) / area;
        const double w1 = ((c.x() - x) * (a.y() - y) - (a.x() - x) * (c.y() - y)) / area;
        const double w2 = 1 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const double z = w0 * a.z() + w1 * b.z() + w2 * c.z();
        if (z >= depth.at<double>(y, x)) continue;
        depth.at<double>(y, x) = z;
        const auto g = static_cast<unsigned char>(40 + 200 * shade);
        image.at<cv::Vec3b>(panel.y + y, panel.x + x) = cv::Vec3b(g, static_cast<unsigned char>(g * 0.9), 
                                                                   static_cast<unsigned char>(g * 0.75));
      }
  }
}

// --ply DIR: write the 1 cm swimmer meshes of three instants and a picture of them
// (side and bottom views) to DIR/hull_frames.png.
void WriteMeshes(const std::string& dir) {
  const swimcap::Rig rig = swimcap::sim::Pool6Rig();
  auto motion = swimcap::sim::MakeMotion("crawl", *rig.volume);
  if (!motion) return;
  hull::HullOptions options;
  const hull::Carver carver(rig, options);
  std::vector<swimcap::body::Mesh> meshes;
  for (int f = 0; f < 3; ++f) {
    const auto sils = hull::testing::RenderSilhouettes(rig.cameras, (*motion)->Pose(Milliseconds(100 + 450 * f)));
    const auto mesh = hull::SurfaceMesh(carver.Carve(sils), carver.grid());
    const std::string path = dir + "/hull_" + std::to_string(f) + ".ply";
    if (!swimcap::body::WritePlyFile(mesh, path)) std::fprintf(stderr, "cannot write %s\n", path.c_str());
    meshes.push_back(mesh);
  }
  const int pw = 560, ph = 300;
  cv::Mat image(2 * ph, 3 * pw, CV_8UC3, cv::Scalar(30, 30, 30));
  Eigen::Matrix3d side;  // looking along +y: x right, z up
  side << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  Eigen::Matrix3d below;  // looking up from the bottom: x right, y down
  below << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  for (int f = 0; f < 3; ++f) {
    Eigen::AlignedBox3d box;
    for (const auto& p : meshes[f].vertices) box.extend(p);
    const Eigen::Vector3d centre = box.isEmpty() ? rig.volume->center() : box.center();
    DrawMesh(meshes[f], side, centre, 230, image, cv::Rect(f * pw, 0, pw, ph));
    DrawMesh(meshes[f], below, centre, 230, image, cv::Rect(f * pw, ph, pw, ph));
    cv::putText(image, "t = " + std::to_string(100 + 450 * f) + " ms, side", cv::Point(f * pw + 10, 22),
                cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(220, 220, 220), 1);
    cv::putText(image, "from below", cv::Point(f * pw + 10, ph + 22), cv::FONT_HERSHEY_SIMPLEX, 0.6,
                cv::Scalar(220, 220, 220), 1);
  }
  cv::imwrite(dir + "/hull_frames.png", image);
}

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  bool quick = false;
  std::string only;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--ply" && a + 1 < argc) {
      WriteMeshes(argv[a + 1]);
      return 0;
    }
    if (arg == "--quick") quick = true;
    else if (arg == "--scene" && a + 1 < argc) only = argv[++a];
    else {
      std::fprintf(stderr, "usage: bench_hull [--quick] [--scene NAME] | --ply DIR\n");
      return 2;
    }
  }
  using hull::OccupancyRule;
  const Scene scenes[] = {
      {"pool6-1cm", swimcap::sim::Pool6Rig(), "crawl", 0.01, OccupancyRule::kCentre, 400, 40},
      {"pool6-1cm-footprint", swimcap::sim::Pool6Rig(), "crawl", 0.01, OccupancyRule::kFootprint, 200, 20},
      {"pool6-5mm", swimcap::sim::Pool6Rig(), "crawl", 0.005, OccupancyRule::kCentre, 40, 4},
      {"gaitlab8-1cm", swimcap::sim::GaitLab8Rig(), "gait", 0.01, OccupancyRule::kCentre, 100, 10},
  };
  bool ran = false;
  for (const Scene& scene : scenes)
    if (only.empty() || only == scene.name) {
      Run(scene, quick);
      ran = true;
    }
  if (!ran) {
    std::fprintf(stderr, "bench_hull: no scene '%s'\n", only.c_str());
    return 2;
  }
  return 0;
}
