// Projection models the calibration scores with, and what they share: triangulation of a
// point seen by several cameras and pose refinement.
//
// A model maps a world point to a pixel and a pixel back to a ray. Rays are general
// (origin + direction): a camera behind a flat port is not a central camera, its rays do
// not meet in one point (see underwater.h).
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "common/camera.h"

namespace swimcap::processing::calib {

struct Ray {
  Eigen::Vector3d origin_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction_in_world = Eigen::Vector3d::UnitZ();  ///< unit length
};

class ProjectionModel {
 public:
  virtual ~ProjectionModel() = default;
  /// World point -> pixel; nullopt where the point cannot be imaged (behind the camera).
  virtual std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point_in_world) const = 0;
  /// Pixel -> ray in the world; nullopt where the model cannot be inverted.
  virtual std::optional<Ray> BackProject(const Eigen::Vector2d& pixel) const = 0;
};

/// common/camera.h's pinhole + Brown-Conrady camera (a central camera).
class PinholeProjection final : public ProjectionModel {
 public:
  explicit PinholeProjection(CameraModel camera) : camera_(std::move(camera)) {}
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point_in_world) const override {
    return camera_.Project(point_in_world);
  }
  std::optional<Ray> BackProject(const Eigen::Vector2d& pixel) const override;
  const CameraModel& camera() const { return camera_; }

 private:
  CameraModel camera_;
};

/// One camera's view of a point: its model and the measured pixel.
struct PointSighting {
  const ProjectionModel* model = nullptr;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

/// Linear least squares: the point closest (sum of squared distances) to all rays; for
/// central cameras this is the algebraic DLT-style solution on the undistorted rays.
/// nullopt when fewer than 2 rays or the rays are (nearly) parallel.
std::optional<Eigen::Vector3d> TriangulateRays(const std::vector<Ray>& rays);

/// Linear start (TriangulateRays on the back-projected pixels), then Levenberg-Marquardt
/// on the pixel reprojection error through each model. nullopt when < 2 usable sightings.
std::optional<Eigen::Vector3d> Triangulate(const std::vector<PointSighting>& sightings);

/// A projection through a camera whose pose is being estimated.
using PoseProjection =
    std::function<std::optional<Eigen::Vector2d>(const Rigid3& cam_from_world, const Eigen::Vector3d& point_in_world)>;

/// Levenberg-Marquardt on the 6 pose parameters (rotation vector, translation) from
/// `initial`, minimizing pixel reprojection error. Points that do not project are
/// penalized with a large residual.
Rigid3 RefinePose(const PoseProjection& project, const Rigid3& initial,
                  const std::vector<Eigen::Vector3d>& points_in_world,
                  const std::vector<Eigen::Vector2d>& pixels);

}  // namespace swimcap::processing::calib
