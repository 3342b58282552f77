// Test fixtures shared by the calib tests: the reference study's pool layout (6 cameras
// around a 2.07 x 1.07 x 1.40 m volume) and its 12 control points, in the world frame of
// capture/sim/scene.h (x along the lane, y across, z up, water surface z = 0).
#pragma once

#include <random>
#include <string>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "common/camera.h"
#include "processing/calib/control_points.h"

namespace swimcap::processing::calib::testing {

inline Rigid3 LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - centre).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  Rigid3 cam_from_world;
  cam_from_world.rotation = world_from_cam.transpose();
  cam_from_world.translation = -(cam_from_world.rotation * centre);
  return cam_from_world;
}

/// PAL camera with a wide lens and visible barrel distortion (in air).
inline Intrinsics PalWideLens() {
  Intrinsics in;
  in.width = 720;
  in.height = 576;
  in.fx = 560;
  in.fy = 565;
  in.cx = 363.5;
  in.cy = 284.0;
  in.k1 = -0.24;
  in.k2 = 0.07;
  in.p1 = 0.0008;
  in.p2 = -0.0005;
  return in;
}

inline Eigen::AlignedBox3d PoolVolume() {
  return Eigen::AlignedBox3d(Eigen::Vector3d(-1.035, -0.535, -1.45), Eigen::Vector3d(1.035, 0.535, -0.05));
}

/// Six cameras around the volume, ~2.5-3 m from its centre, all looking at it.
inline Rig PoolRig(const Intrinsics& intrinsics = PalWideLens()) {
  const Eigen::Vector3d target = PoolVolume().center();
  const Eigen::Vector3d centres[6] = {{-1.2, -2.6, -0.6}, {1.2, -2.6, -0.9}, {3.0, 0.1, -0.7},
                                      {1.1, 2.6, -0.6},   {-1.3, 2.6, -0.8}, {-3.0, -0.2, -0.75}};
  Rig rig;
  for (int i = 0; i < 6; ++i) {
    CameraModel camera;
    camera.name = fmt::format("uw{}", i + 1);
    camera.intrinsics = intrinsics;
    camera.cam_from_world = LookAt(centres[i], target);
    rig.cameras.push_back(camera);
  }
  rig.volume = PoolVolume();
  return rig;
}

/// 12 control points: the volume's 8 corners pulled in by 5 cm and 4 inner points at
/// different heights (non-coplanar, as PnP/DLT need).
inline ControlPoints PoolControlPoints() {
  ControlPoints points;
  points.source = "pool-control-points";
  const Eigen::AlignedBox3d box = PoolVolume();
  const Eigen::Vector3d lo = box.min() + Eigen::Vector3d::Constant(0.05);
  const Eigen::Vector3d hi = box.max() - Eigen::Vector3d::Constant(0.05);
  int n = 0;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d p((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
    points.point_in_world[fmt::format("P{:02d}", ++n)] = p;
  }
  points.point_in_world[fmt::format("P{:02d}", ++n)] = {-0.4, 0.2, -0.4};
  points.point_in_world[fmt::format("P{:02d}", ++n)] = {0.5, -0.25, -1.1};
  points.point_in_world[fmt::format("P{:02d}", ++n)] = {0.1, 0.3, -0.8};
  points.point_in_world[fmt::format("P{:02d}", ++n)] = {-0.7, -0.3, -1.2};
  return points;
}

/// Observations of every point in every camera through `project` (camera name, point),
/// with Gaussian pixel noise of `sigma_px` per axis.
template <typename ProjectFn>
Observations Observe(const Rig& rig, const ControlPoints& points, ProjectFn project, double sigma_px,
                     unsigned seed = 7) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma_px);
  Observations obs;
  obs.source = "pool-observations";
  for (const CameraModel& camera : rig.cameras) {
    for (const auto& [name, p] : points.point_in_world) {
      const std::optional<Eigen::Vector2d> pixel = project(camera, p);
      if (!pixel || !camera.InImage(*pixel)) continue;
      Observation o;
      o.camera = camera.name;
      o.point = name;
      o.pixel = *pixel + Eigen::Vector2d(noise(rng), noise(rng));
      o.line = static_cast<int>(obs.rows.size()) + 2;
      obs.rows.push_back(o);
    }
  }
  return obs;
}

}  // namespace swimcap::processing::calib::testing
