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
  if (argc > 2 && std::string(argv[1]) == "--ply") {
    WriteMeshes(argv[2]);
    return 0;
  }
  const bool quick = argc > 1 && std::string(argv[1]) == "--quick";
  Run("pool6 1 cm", swimcap::sim::Pool6Rig(), "crawl", 0.01, quick ? 20 : 200);
  Run("pool6 5 mm", swimcap::sim::Pool6Rig(), "crawl", 0.005, quick ? 4 : 20);
  Run("gaitlab8 1 cm", swimcap::sim::GaitLab8Rig(), "gait", 0.01, quick ? 8 : 50);
  return 0;
}
