#include "processing/model/gaitlab_test_support.h"

#include <fstream>
#include <stdexcept>

#include <fmt/format.h>

#include "capture/sim/rigs.h"
#include "common/body/ply.h"
#include "processing/hull/surface.h"

namespace swimcap::processing::model::testing {

GaitLabHulls::GaitLabHulls(const Eigen::AlignedBox3d& volume, double voxel_size, int threads)
    : rig_(sim::GaitLab8Rig()) {
  hull::HullOptions options;
  options.voxel_size = voxel_size;
  options.volume = volume;
  options.threads = threads;
  carver_ = std::make_unique<hull::Carver>(rig_, options);
  for (const CameraModel& camera : rig_.cameras) rays_.emplace_back(camera);
}

body::Mesh GaitLabHulls::Surface(const body::PosedPrimitives& solid) {
  std::vector<cv::Mat> silhouettes;
  for (std::size_t c = 0; c < rig_.cameras.size(); ++c) {
    silhouettes.push_back(hull::testing::RenderSilhouette(rig_.cameras[c], solid, rays_[c]));
  }
  const body::Mesh mesh = hull::SurfaceMesh(carver_->Carve(silhouettes), carver_->grid());
  body::Mesh points;
  points.vertices = mesh.vertices;
  points.normals = mesh.normals;
  return points;
}

void GaitLabHulls::WritePoints(const body::PosedPrimitives& solid, const std::string& path) {
  const Status written = body::WritePlyFile(Surface(solid), path);
  if (!written.ok()) throw std::runtime_error(written.error().message);
}

void WritePoseCsv(const body::BodyModel& model, const body::BodyPose& pose, const std::string& path) {
  std::ofstream out(path);
  out << "segment,rx,ry,rz,tx,ty,tz\n";
  for (std::size_t s = 0; s < model.segments.size(); ++s) {
    const Rigid3& t = pose.world_from_segment.at(s);
    const Eigen::Vector3d r = t.RotationVector();
    out << fmt::format("{},{:.12f},{:.12f},{:.12f},{:.9f},{:.9f},{:.9f}\n", model.segments[s].name, r.x(), r.y(), r.z(),
                       t.translation.x(), t.translation.y(), t.translation.z());
  }
  if (!out) throw std::runtime_error("cannot write " + path);
}

}  // namespace swimcap::processing::model::testing
