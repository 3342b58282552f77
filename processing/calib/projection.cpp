#include "processing/calib/projection.h"

#include <cmath>

#include <Eigen/Dense>

#include "processing/calib/least_squares.h"

namespace swimcap::processing::calib {

std::optional<Ray> PinholeProjection::BackProject(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector3d direction = camera_.BackProject(pixel);
  if (!direction.allFinite()) return std::nullopt;
  return Ray{camera_.CentreInWorld(), direction.normalized()};
}

std::optional<Eigen::Vector3d> TriangulateRays(const std::vector<Ray>& rays) {
  if (rays.size() < 2) return std::nullopt;
  // sum_i |(I - d_i d_i^T)(p - o_i)|^2 -> normal equations A p = b.
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Ray& ray : rays) {
    const Eigen::Matrix3d projector =
        Eigen::Matrix3d::Identity() - ray.direction_in_world * ray.direction_in_world.transpose();
    a += projector;
    b += projector * ray.origin_in_world;
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(a, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d singular = svd.singularValues();
  if (!(singular[2] > 1e-9 * singular[0])) return std::nullopt;
  return Eigen::Vector3d(svd.solve(b));
}

std::optional<Eigen::Vector3d> Triangulate(const std::vector<PointSighting>& sightings) {
  std::vector<Ray> rays;
  std::vector<const PointSighting*> usable;
  for (const PointSighting& s : sightings) {
    if (auto ray = s.model->BackProject(s.pixel)) {
      rays.push_back(*ray);
      usable.push_back(&s);
    }
  }
  auto start = TriangulateRays(rays);
  if (!start) return std::nullopt;
  const auto residuals = [&](const Eigen::VectorXd& x) {
    Eigen::VectorXd r(2 * static_cast<Eigen::Index>(usable.size()));
    const Eigen::Vector3d point = x.head<3>();
    for (std::size_t i = 0; i < usable.size(); ++i) {
      const auto projected = usable[i]->model->Project(point);
      const Eigen::Vector2d e = projected ? Eigen::Vector2d(*projected - usable[i]->pixel)
                                          : Eigen::Vector2d(1e6, 1e6);
      r.segment<2>(2 * static_cast<Eigen::Index>(i)) = e;
    }
    return r;
  };
  const LmSummary summary = MinimizeLm(residuals, Eigen::VectorXd(*start));
  return Eigen::Vector3d(summary.x.head<3>());
}

Rigid3 RefinePose(const PoseProjection& project, const Rigid3& initial,
                  const std::vector<Eigen::Vector3d>& points_in_world,
                  const std::vector<Eigen::Vector2d>& pixels) {
  Eigen::VectorXd x0(6);
  x0.head<3>() = initial.RotationVector();
  x0.tail<3>() = initial.translation;
  const auto pose_of = [](const Eigen::VectorXd& x) {
    return Rigid3::FromRotationVector(x.head<3>(), x.tail<3>());
  };
  const auto residuals = [&](const Eigen::VectorXd& x) {
    const Rigid3 pose = pose_of(x);
    Eigen::VectorXd r(2 * static_cast<Eigen::Index>(pixels.size()));
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      const auto projected = project(pose, points_in_world[i]);
      r.segment<2>(2 * static_cast<Eigen::Index>(i)) =
          projected ? Eigen::Vector2d(*projected - pixels[i]) : Eigen::Vector2d(1e6, 1e6);
    }
    return r;
  };
  return pose_of(MinimizeLm(residuals, x0).x);
}

}  // namespace swimcap::processing::calib
