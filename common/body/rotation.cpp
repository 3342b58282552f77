#include "common/body/rotation.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

namespace swimcap::body {

namespace {

Eigen::Matrix3d Hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

}  // namespace

Eigen::Matrix3d ExpSO3(const Eigen::Vector3d& rotation_vector) {
  const double theta2 = rotation_vector.squaredNorm();
  const Eigen::Matrix3d k = Hat(rotation_vector);
  double a;  // sin(theta) / theta
  double b;  // (1 - cos(theta)) / theta^2
  if (theta2 < 1e-8) {
    // Taylor series: the closed forms lose all digits to cancellation here.
    a = 1.0 - theta2 / 6.0 + theta2 * theta2 / 120.0;
    b = 0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  return Eigen::Matrix3d::Identity() + a * k + b * k * k;
}

Eigen::Vector3d LogSO3(const Eigen::Matrix3d& rotation) {
  const double cos_theta = std::clamp((rotation.trace() - 1.0) * 0.5, -1.0, 1.0);
  // The skew part is 2 sin(theta) * axis; it vanishes at 0 and at pi.
  const Eigen::Vector3d skew(rotation(2, 1) - rotation(1, 2), rotation(0, 2) - rotation(2, 0),
                             rotation(1, 0) - rotation(0, 1));
  const double sin_theta = 0.5 * skew.norm();
  const double theta = std::atan2(sin_theta, cos_theta);
  if (cos_theta > -0.99) {
    // theta / sin(theta) is well conditioned here; series below ~1e-4.
    const double factor =
        sin_theta < 1e-6 ? 0.5 * (1.0 + theta * theta / 6.0) : 0.5 * theta / sin_theta;
    return factor * skew;
  }
  // Near pi: the symmetric part R + R^T = 2 cos I + 2 (1 - cos) a a^T gives the axis up to
  // sign; the skew part (small but nonzero) fixes the sign.
  const Eigen::Matrix3d aat =
      (rotation + rotation.transpose() - 2.0 * cos_theta * Eigen::Matrix3d::Identity()) /
      (2.0 * (1.0 - cos_theta));
  int k = 0;
  aat.diagonal().maxCoeff(&k);
  Eigen::Vector3d axis = aat.col(k) / std::sqrt(std::max(aat(k, k), 1e-300));
  axis.normalize();
  if (axis.dot(skew) < 0) axis = -axis;
  return theta * axis;
}

Eigen::Matrix3d RotationX(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d RotationY(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d RotationZ(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

Eigen::Matrix3d FromCardanZxy(const CardanZxy& angles) {
  return RotationZ(angles.z) * RotationX(angles.x) * RotationY(angles.y);
}

CardanZxy ToCardanZxy(const Eigen::Matrix3d& r) {
  // R = Rz(a) Rx(b) Ry(c):  R(2,1) = sin b, R(0,1) = -sin a cos b, R(1,1) = cos a cos b,
  // R(2,0) = -cos b sin c, R(2,2) = cos b cos c.
  CardanZxy out;
  const double sb = std::clamp(r(2, 1), -1.0, 1.0);
  out.x = std::asin(sb);
  const double cb = std::sqrt(std::max(0.0, 1.0 - sb * sb));
  if (cb > 1e-12) {
    out.z = std::atan2(-r(0, 1), r(1, 1));
    out.y = std::atan2(-r(2, 0), r(2, 2));
  } else {
    // Gimbal lock: only z + y (or z - y) is defined; put it all in z.
    out.y = 0;
    out.z = std::atan2(r(1, 0), r(0, 0));
  }
  return out;
}

double RotationAngle(const Eigen::Matrix3d& rotation) {
  const Eigen::Vector3d skew(rotation(2, 1) - rotation(1, 2), rotation(0, 2) - rotation(2, 0),
                             rotation(1, 0) - rotation(0, 1));
  return std::atan2(0.5 * skew.norm(), (rotation.trace() - 1.0) * 0.5);
}

}  // namespace swimcap::body
