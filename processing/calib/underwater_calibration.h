// The `calib underwater` stage: in-air intrinsics -> underwater rigs for model (a)
// (Lavest scaling) and model (b) (flat-port fit), and, given control points seen
// underwater, their extrinsics by PnP and the error tables of (a), (b) and the exact
// Snell ray tracer side by side (underwater.h explains the models).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/camera.h"
#include "processing/calib/control_points.h"
#include "processing/calib/extrinsics.h"
#include "processing/calib/underwater.h"

namespace swimcap::processing::calib {

struct UnderwaterOptions {
  FlatPort port;                  ///< housing geometry, the same for every camera
  FlatPortFitOptions fit;         ///< model (b) fit
  ExtrinsicsOptions extrinsics;   ///< PnP on the control points

  void Check() const { port.Check(); fit.Check(); extrinsics.Check(); }
};

/// Error tables of one projection model on the control points.
struct ModelReport {
  std::string model;  ///< "lavest", "flatport" or "raytrace"
  std::vector<CameraError> camera_errors;
  std::vector<PointError> reconstruction;
};

struct UnderwaterResult {
  Rig lavest;                      ///< model (a); poses from PnP when points were given
  Rig flatport;                    ///< model (b); poses are the virtual centre's
  std::vector<FlatPortFit> fits;   ///< per camera, rig order
  /// cam_from_world of the real camera centres, from the exact model (points given).
  std::vector<Rigid3> raytrace_poses;
  std::vector<ModelReport> reports;  ///< empty without control points
};

/// `source` names the in-air rig in errors. Without points/observations (nullptr) only
/// the intrinsics are converted and the poses are copied from `air_rig`.
UnderwaterResult CalibrateUnderwater(const Rig& air_rig, const std::string& source, const UnderwaterOptions& options,
                                     const ControlPoints* points, const Observations* observations);

/// "model  points  RMS x  RMS y  RMS z  RMS 3D  max 3D" (mm), one line per report.
std::string FormatModelComparison(const std::vector<ModelReport>& reports);

}  // namespace swimcap::processing::calib
