// Control points and their image positions: the inputs of `calib extrinsics` and
// `calib underwater`.
//
//   points.csv        name,x,y,z          3D position in the volume (world) frame, metres
//   observations.csv  camera,point,u,v    pixel of `point` in `camera` (x right, y down,
//                                         (0,0) = centre of the top-left pixel)
// Both may start with that header line; '#' lines are comments (processing/io/csv.h).
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera.h"

namespace swimcap::processing::calib {

struct ControlPoints {
  std::string source;
  std::map<std::string, Eigen::Vector3d> point_in_world;  ///< by name
};

struct Observation {
  std::string camera;
  std::string point;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  int line = 0;  ///< line in the observations file (for error messages)
};

struct Observations {
  std::string source;
  std::vector<Observation> rows;
};

/// Throw InputError naming the file and line: malformed lines, duplicate names, a point
/// observed twice by one camera.
ControlPoints ParseControlPoints(const std::string& text, const std::string& source);
ControlPoints ReadControlPoints(const std::string& path);
Observations ParseObservations(const std::string& text, const std::string& source);
Observations ReadObservations(const std::string& path);

/// Every observation names a camera of `rig` and a point of `points`, else InputError
/// naming the observations file, the line, and the known names.
void CheckConsistent(const Observations& observations, const ControlPoints& points, const Rig& rig);

/// Writes points/observations CSV (with header), e.g. for synthetic data.
std::string FormatControlPoints(const ControlPoints& points);
std::string FormatObservations(const Observations& observations);

}  // namespace swimcap::processing::calib
