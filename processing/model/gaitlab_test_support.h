// Test support shared by the model-fit, gait and co-registration tests: the simulator's
// gaitlab8 rig (8 cameras, 640x480) seeing a posed humanoid through exact silhouettes
// (a ray per pixel centre, processing/hull/hull_test_scenes.h), carved by the hull
// stage's Carver and meshed by its marching cubes, written as the hull stage writes
// frame_NNNNNN.points.ply. Rays are cached per camera, so a sequence pays for them once.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "common/body/body_model.h"
#include "common/body/mesh.h"
#include "common/body/primitives.h"
#include "common/camera.h"
#include "processing/hull/carver.h"
#include "processing/hull/hull_test_scenes.h"

namespace swimcap::processing::model::testing {

class GaitLabHulls {
 public:
  /// Carves `volume` (world, m; a box around the subject keeps the tables small) at
  /// `voxel_size` with `threads` carver threads.
  GaitLabHulls(const Eigen::AlignedBox3d& volume, double voxel_size = 0.01, int threads = 1);
  /// The hull surface (vertices with normals) of `solid` seen by the 8 cameras.
  body::Mesh Surface(const body::PosedPrimitives& solid);
  /// The same written as `path` (PLY, vertices + normals: a .points.ply of the hull stage).
  void WritePoints(const body::PosedPrimitives& solid, const std::string& path);
  const Rig& rig() const { return rig_; }

 private:
  Rig rig_;
  std::unique_ptr<hull::Carver> carver_;
  std::vector<hull::testing::RayCache> rays_;
};

/// A first-frame pose file for `swimcap-process track --init` (segment,rx,ry,rz,tx,ty,tz).
void WritePoseCsv(const body::BodyModel& model, const body::BodyPose& pose, const std::string& path);

}  // namespace swimcap::processing::model::testing
