// `calib extrinsics`: cam_from_world per camera from control points by PnP, and the two
// tables of the reference study: calibration error per camera (reprojection RMS and max,
// px) and 3D reconstruction error on the control points (mm per axis and 3D).
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera.h"
#include "processing/calib/control_points.h"
#include "processing/calib/projection.h"

namespace swimcap::processing::calib {

struct ExtrinsicsOptions {
  /// Control points a camera must see. PnP needs 4 (EPnP); 6 gives a unique, stable pose
  /// with the DLT-grade redundancy the reference study used.
  int min_points_per_camera = 6;
  /// Polish the pose with cv::solvePnPRefineLM after SOLVEPNP_ITERATIVE.
  bool refine_lm = true;

  void Check() const;
};

/// EPnP start, SOLVEPNP_ITERATIVE from it, then solvePnPRefineLM (pixels with distortion).
Rigid3 SolvePnPPose(const Intrinsics& intrinsics, const std::vector<Eigen::Vector3d>& points_in_world,
                    const std::vector<Eigen::Vector2d>& pixels, bool refine_lm = true);

/// The control points (3D, 2D) one camera sees, in observation order.
struct Correspondences {
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> points_in_world;
  std::vector<Eigen::Vector2d> pixels;
};
Correspondences CorrespondencesOf(const std::string& camera, const ControlPoints& points,
                                  const Observations& observations);

/// A pose for every camera of `intrinsics_rig` (its poses are ignored). Throws InputError
/// when a camera sees fewer than min_points_per_camera points or names do not match.
Rig SolveExtrinsics(const Rig& intrinsics_rig, const ControlPoints& points, const Observations& observations,
                    const ExtrinsicsOptions& options);

struct CameraError {
  std::string camera;
  int points = 0;
  double rms_px = 0;
  double max_px = 0;
};

struct PointError {
  std::string point;
  int cameras = 0;                                     ///< cameras that see it
  Eigen::Vector3d error_mm = Eigen::Vector3d::Zero();  ///< reconstructed - true, mm
  double error_3d_mm = 0;                              ///< |error_mm|
};

struct ReconstructionSummary {
  int points = 0;
  Eigen::Vector3d rms_mm = Eigen::Vector3d::Zero();  ///< per axis
  double rms_3d_mm = 0;
  double max_3d_mm = 0;
};

using ModelsByCamera = std::map<std::string, const ProjectionModel*>;

/// Reprojection of the known control points through each camera's model.
std::vector<CameraError> ComputeCameraErrors(const ModelsByCamera& models, const ControlPoints& points,
                                             const Observations& observations);
/// Every control point seen by >= 2 cameras, triangulated from all of them (projection.h
/// Triangulate) and compared with its known position.
std::vector<PointError> ComputeReconstructionErrors(const ModelsByCamera& models, const ControlPoints& points,
                                                    const Observations& observations);
ReconstructionSummary Summarize(const std::vector<PointError>& errors);

/// Aligned text tables for the terminal, and CSV:
///   camera,points,rms_px,max_px
///   point,cameras,dx_mm,dy_mm,dz_mm,error_mm   (last row "RMS": per-axis RMS, 3D RMS)
std::string FormatCameraErrors(const std::vector<CameraError>& errors);
std::string FormatReconstructionErrors(const std::vector<PointError>& errors);
std::string CameraErrorsCsv(const std::vector<CameraError>& errors);
std::string ReconstructionErrorsCsv(const std::vector<PointError>& errors);

/// WriteFileAtomically or InputError naming `path`.
void WriteTextFile(const std::string& path, const std::string& text);

}  // namespace swimcap::processing::calib
