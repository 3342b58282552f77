#include "common/camera.h"

#include <cmath>
#include <limits>

namespace swimcap {

Rigid3 Rigid3::FromRotationVector(const Eigen::Vector3d& rotation_vector,
                                  const Eigen::Vector3d& translation) {
  Rigid3 out;
  const double angle = rotation_vector.norm();
  if (angle < 1e-12) {
    // First-order expansion: the axis is undefined at zero angle, but I + [r]x is exact to
    // O(angle^2) < 1e-24 here.
    out.rotation << 1, -rotation_vector.z(), rotation_vector.y(),  //
        rotation_vector.z(), 1, -rotation_vector.x(),              //
        -rotation_vector.y(), rotation_vector.x(), 1;
  } else {
    out.rotation = Eigen::AngleAxisd(angle, rotation_vector / angle).toRotationMatrix();
  }
  out.translation = translation;
  return out;
}

Eigen::Vector3d Rigid3::RotationVector() const {
  // Eigen goes through a quaternion, which stays accurate near 0 and near pi.
  const Eigen::AngleAxisd angle_axis(rotation);
  return angle_axis.angle() * angle_axis.axis();
}

namespace {

// OpenCV's model (calib3d "Detailed Description"): r^2 = x^2 + y^2,
// x' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
// y' = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
// Returns the distorted point and, if jacobian != nullptr, d(x', y') / d(x, y).
Eigen::Vector2d DistortWithJacobian(const Intrinsics& in, const Eigen::Vector2d& p,
                                    Eigen::Matrix2d* jacobian) {
  const double x = p.x(), y = p.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (in.k1 + r2 * (in.k2 + r2 * in.k3));
  const Eigen::Vector2d out(x * radial + 2 * in.p1 * x * y + in.p2 * (r2 + 2 * x * x),
                            y * radial + in.p1 * (r2 + 2 * y * y) + 2 * in.p2 * x * y);
  if (jacobian != nullptr) {
    const double dradial_dr2 = in.k1 + r2 * (2 * in.k2 + 3 * in.k3 * r2);
    const double cross = 2 * x * y * dradial_dr2 + 2 * in.p1 * x + 2 * in.p2 * y;
    (*jacobian)(0, 0) = radial + 2 * x * x * dradial_dr2 + 2 * in.p1 * y + 6 * in.p2 * x;
    (*jacobian)(0, 1) = cross;
    (*jacobian)(1, 0) = cross;
    (*jacobian)(1, 1) = radial + 2 * y * y * dradial_dr2 + 6 * in.p1 * y + 2 * in.p2 * x;
  }
  return out;
}

constexpr int kUndistortMaxIterations = 50;
// Residual in normalized coordinates; 1e-12 is ~1e-9 px for a 1000 px focal length.
constexpr double kUndistortTolerance = 1e-12;

}  // namespace

Eigen::Vector2d Distort(const Intrinsics& intrinsics, const Eigen::Vector2d& undistorted) {
  return DistortWithJacobian(intrinsics, undistorted, nullptr);
}

std::optional<Eigen::Vector2d> UndistortChecked(const Intrinsics& intrinsics,
                                                const Eigen::Vector2d& distorted) {
  if (!distorted.allFinite()) return std::nullopt;
  if (!intrinsics.HasDistortion()) return distorted;
  // Newton's method on f(x) = Distort(x) - distorted (2 equations, 2 unknowns: Gauss-Newton
  // and Newton coincide), with step halving so a step never increases the residual.
  Eigen::Vector2d x = distorted;
  Eigen::Matrix2d jacobian;
  Eigen::Vector2d residual = DistortWithJacobian(intrinsics, x, &jacobian) - distorted;
  double residual_norm = residual.norm();
  for (int iteration = 0; iteration < kUndistortMaxIterations; ++iteration) {
    if (residual_norm <= kUndistortTolerance * (1 + distorted.norm())) return x;
    const double det = jacobian.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-12) return std::nullopt;  // fold of the map
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    double scale = 1;
    bool improved = false;
    for (int halving = 0; halving < 30; ++halving, scale *= 0.5) {
      const Eigen::Vector2d candidate = x - scale * step;
      Eigen::Matrix2d candidate_jacobian;
      const Eigen::Vector2d candidate_residual =
          DistortWithJacobian(intrinsics, candidate, &candidate_jacobian) - distorted;
      const double candidate_norm = candidate_residual.norm();
      if (candidate_norm < residual_norm) {
        x = candidate;
        jacobian = candidate_jacobian;
        residual = candidate_residual;
        residual_norm = candidate_norm;
        improved = true;
        break;
      }
    }
    if (!improved) break;
  }
  if (residual_norm <= kUndistortTolerance * (1 + distorted.norm())) return x;
  return std::nullopt;
}

Eigen::Vector2d Undistort(const Intrinsics& intrinsics, const Eigen::Vector2d& distorted) {
  if (auto x = UndistortChecked(intrinsics, distorted)) return *x;
  constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
  return {kNan, kNan};
}

std::optional<Eigen::Vector2d> CameraModel::Project(const Eigen::Vector3d& point_in_world) const {
  const Eigen::Vector3d point_in_cam = cam_from_world * point_in_world;
  if (!(point_in_cam.z() > 0)) return std::nullopt;
  const Eigen::Vector2d normalized = point_in_cam.head<2>() / point_in_cam.z();
  const Eigen::Vector2d distorted = Distort(intrinsics, normalized);
  return Eigen::Vector2d(intrinsics.fx * distorted.x() + intrinsics.cx,
                         intrinsics.fy * distorted.y() + intrinsics.cy);
}

Eigen::Vector3d CameraModel::BackProject(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d distorted((pixel.x() - intrinsics.cx) / intrinsics.fx,
                                  (pixel.y() - intrinsics.cy) / intrinsics.fy);
  const Eigen::Vector2d normalized = Undistort(intrinsics, distorted);
  const Eigen::Vector3d ray_in_cam = Eigen::Vector3d(normalized.x(), normalized.y(), 1).normalized();
  return cam_from_world.rotation.transpose() * ray_in_cam;
}

Eigen::Vector3d CameraModel::CentreInWorld() const {
  return -(cam_from_world.rotation.transpose() * cam_from_world.translation);
}

bool CameraModel::InImage(const Eigen::Vector2d& pixel) const {
  // Pixel (0,0) is the centre of the top-left pixel, so the image spans [-0.5, size - 0.5).
  return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < intrinsics.width - 0.5 &&
         pixel.y() < intrinsics.height - 0.5;
}

CameraModel CameraModel::ForField(Field field) const {
  if (field == Field::kFrame) return *this;
  // Frame row v = 2 r + offset for field row r, so r = (v - offset) / 2 =
  // (fy / 2) * y' + (cy - offset) / 2 for distorted normalized y'. Columns are unchanged.
  // The top field holds frame rows 0, 2, 4, ... (ceil(height / 2) rows), the bottom field
  // rows 1, 3, 5, ... (floor(height / 2)); both are height / 2 for even heights (PAL 288).
  const int offset = field == Field::kTop ? 0 : 1;
  CameraModel out = *this;
  out.intrinsics.fy = intrinsics.fy / 2;
  out.intrinsics.cy = (intrinsics.cy - offset) / 2;
  out.intrinsics.height = (intrinsics.height + 1 - offset) / 2;
  return out;
}

const CameraModel* Rig::Find(const std::string& name) const {
  for (const CameraModel& camera : cameras) {
    if (camera.name == name) return &camera;
  }
  return nullptr;
}

}  // namespace swimcap
