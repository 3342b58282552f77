// Test fixtures shared by the calib tests: the simulator's pool rig (capture/sim/rigs.h
// Pool6Rig, the cameras of deploy/rigs/pool6.yaml: 4 lateral and 2 bottom PAL cameras
// around the reference study's 2.07 x 1.07 x 1.40 m volume) and its 12 control-point
// markers (capture/sim/scene.h Scene::ControlPoints), a PAL wide lens for the board tests,
// and noisy observations. World frame of capture/sim/scene.h: x along the lane, y across,
// z up, water surface z = 0.
#pragma once

#include <random>
#include <string>

#include <Eigen/Geometry>

#include "capture/sim/rigs.h"
#include "capture/sim/scene.h"
#include "common/camera.h"
#include "processing/calib/control_points.h"

namespace swimcap::processing::calib::testing {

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

/// The simulator's pool6 rig (with its volume).
inline Rig PoolRig() { return sim::Pool6Rig(); }

inline Eigen::AlignedBox3d PoolVolume() { return *sim::Pool6Rig().volume; }

/// pool6's cameras with the in-air lens that has pool6's underwater focal lengths behind a
/// flat port (fx, fy divided by the water index): the truth of the underwater tests.
inline Rig PoolRigInAir(double water_index = 1.333) {
  Rig rig = sim::Pool6Rig();
  for (CameraModel& c : rig.cameras) c.intrinsics.fx /= water_index, c.intrinsics.fy /= water_index;
  return rig;
}

/// The simulator's 12 markers in the pool volume (8 corners shrunk to 80 %, 4 between).
inline ControlPoints PoolControlPoints() {
  ControlPoints points;
  points.source = "pool-control-points";
  for (const sim::ControlPoint& p : sim::Scene::ControlPoints(PoolVolume())) points.point_in_world[p.name] = p.point_in_world;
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
