// Camera geometry: pinhole + OpenCV's Brown-Conrady distortion (k1 k2 k3 radial, p1 p2
// tangential), extrinsics as cam_from_world, and multi-camera rigs.
//
// Conventions (COLMAP/OpenCV): camera frame x right, y down, z forward (optical axis);
// pixel (0,0) is the centre of the top-left pixel; world units are metres.
// point_in_cam = cam_from_world * point_in_world.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/result.h"

namespace swimcap {

/// A rigid transform b_from_a: point_in_b = rotation * point_in_a + translation.
struct Rigid3 {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const {
    return rotation * point + translation;
  }
  /// (c_from_b * b_from_a) = c_from_a
  Rigid3 operator*(const Rigid3& b_from_a) const {
    return {rotation * b_from_a.rotation, rotation * b_from_a.translation + translation};
  }
  Rigid3 Inverse() const {
    return {rotation.transpose(), -(rotation.transpose() * translation)};
  }
  /// From a rotation vector (axis * angle, radians; OpenCV rvec) and a translation.
  static Rigid3 FromRotationVector(const Eigen::Vector3d& rotation_vector,
                                   const Eigen::Vector3d& translation);
  Eigen::Vector3d RotationVector() const;
};

struct Intrinsics {
  int width = 0;   ///< image width in pixels
  int height = 0;  ///< image height in pixels (full frame, both fields)
  double fx = 0, fy = 0;  ///< focal lengths in pixels
  double cx = 0, cy = 0;  ///< principal point in pixels
  double k1 = 0, k2 = 0, k3 = 0;  ///< radial distortion
  double p1 = 0, p2 = 0;          ///< tangential distortion

  /// Distortion vector in OpenCV's order (k1, k2, p1, p2, k3).
  std::vector<double> OpenCvDistortion() const { return {k1, k2, p1, p2, k3}; }
  bool HasDistortion() const { return k1 != 0 || k2 != 0 || k3 != 0 || p1 != 0 || p2 != 0; }
};

/// Normalized image coordinates (x/z, y/z) -> distorted normalized coordinates.
Eigen::Vector2d Distort(const Intrinsics& intrinsics, const Eigen::Vector2d& undistorted);
/// Inverse of Distort by Gauss-Newton iteration; exact to ~1e-12 within the valid field.
/// Returns NaN components where the iteration does not converge (outside the region where
/// the distortion is invertible, e.g. beyond the fold of a strong barrel distortion).
Eigen::Vector2d Undistort(const Intrinsics& intrinsics, const Eigen::Vector2d& distorted);
/// As Undistort, but nullopt when the iteration does not converge (residual > 1e-12).
std::optional<Eigen::Vector2d> UndistortChecked(const Intrinsics& intrinsics,
                                                const Eigen::Vector2d& distorted);

/// Which field of an interlaced frame. A field has height/2 rows; frame row of field row r
/// is 2r + offset, with offset 0 for the top field and 1 for the bottom field.
enum class Field { kFrame, kTop, kBottom };

struct CameraModel {
  std::string name;
  Intrinsics intrinsics;
  Rigid3 cam_from_world;

  /// World point -> pixel (with distortion). Returns nullopt behind the camera (z <= 0).
  /// Does not check the image bounds.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point_in_world) const;
  /// Pixel -> unit ray direction in world coordinates (undistorted). NaN where the
  /// distortion cannot be inverted (see Undistort).
  Eigen::Vector3d BackProject(const Eigen::Vector2d& pixel) const;
  /// Camera centre in world coordinates.
  Eigen::Vector3d CentreInWorld() const;
  /// True iff the pixel lies in [-0.5, width - 0.5) x [-0.5, height - 0.5).
  bool InImage(const Eigen::Vector2d& pixel) const;

  /// The same camera seen through one field of an interlaced frame: half height, fy/2 and
  /// cy shifted so that projections land on field rows (field-native processing):
  /// fy' = fy / 2, cy' = (cy - offset) / 2, height' = rows of that field (height / 2 for
  /// even heights; top gets the extra row of an odd height). Field row r of a pixel is
  /// then (frame_row - offset) / 2. kFrame returns the camera unchanged.
  CameraModel ForField(Field field) const;
};

/// A set of calibrated cameras sharing one world frame (the capture volume).
struct Rig {
  std::vector<CameraModel> cameras;
  /// Volume of interest in world coordinates (min and max corner, metres), if known.
  std::optional<Eigen::AlignedBox3d> volume;

  const CameraModel* Find(const std::string& name) const;
};

/// Rig files are OpenCV YAML (cv::FileStorage), so OpenCV tools can read them.
/// See docs/file-formats.md "Rig file".
/// Reading checks every field (types, sizes, positive focal lengths and image size,
/// orthonormal rotations, finite numbers, unique camera names); errors name the file, the
/// camera and the field.
Result<Rig> ReadRigFile(const std::string& path);
/// The same from the file's contents; `source_name` stands for the file in error messages.
Result<Rig> ReadRigFromString(const std::string& contents, const std::string& source_name);
/// Writes atomically (temporary file, fsync, rename): a crash never leaves half a rig file.
/// A rig the reader would reject (e.g. fx <= 0, duplicate names) is refused, not written.
Status WriteRigFile(const Rig& rig, const std::string& path);
/// The YAML text WriteRigFile writes.
Result<std::string> WriteRigToString(const Rig& rig);

}  // namespace swimcap
