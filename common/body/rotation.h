// Rotations for the body model: exponential map (rotation vector <-> matrix) and the
// Cardan Z-X-Y sequence that the joint coordinate system (Grood & Suntay 1983) reduces to.
//
// A rotation vector is axis * angle (radians), angle in [0, pi]; it is the 3-DOF rotation
// parametrization of every segment in the kinematic tree and of the articulated ICP.
#pragma once

#include <Eigen/Core>

namespace swimcap::body {

/// exp: rotation vector -> rotation matrix (Rodrigues), accurate near angle 0.
Eigen::Matrix3d ExpSO3(const Eigen::Vector3d& rotation_vector);

/// log: rotation matrix -> rotation vector with angle in [0, pi]. Accurate near 0 and
/// near pi (at exactly pi either of the two equivalent vectors may be returned).
/// The input must be a rotation matrix (orthonormal, det +1) to ~1e-9.
Eigen::Vector3d LogSO3(const Eigen::Matrix3d& rotation);

/// Rotations about the coordinate axes (right-handed, radians).
Eigen::Matrix3d RotationX(double angle);
Eigen::Matrix3d RotationY(double angle);
Eigen::Matrix3d RotationZ(double angle);

/// Cardan angles of the intrinsic sequence Z, then X', then Y'':
/// R = RotationZ(z) * RotationX(x) * RotationY(y).
/// With z the flexion axis fixed in the proximal segment and y the long axis fixed in the
/// distal segment this is exactly the Grood & Suntay joint coordinate system: z is the
/// flexion angle, x the angle about the floating axis, y the axial rotation.
struct CardanZxy {
  double z = 0;  ///< about the proximal z axis, radians in (-pi, pi]
  double x = 0;  ///< about the floating axis, radians in [-pi/2, pi/2]
  double y = 0;  ///< about the distal y axis, radians in (-pi, pi]
};
Eigen::Matrix3d FromCardanZxy(const CardanZxy& angles);
/// Inverse of FromCardanZxy for |x| < pi/2; at gimbal lock (|x| = pi/2) y is set to 0.
CardanZxy ToCardanZxy(const Eigen::Matrix3d& rotation);

/// Angle of a rotation (radians, [0, pi]); the geodesic distance between two rotations
/// is RotationAngle(a.transpose() * b).
double RotationAngle(const Eigen::Matrix3d& rotation);

}  // namespace swimcap::body
