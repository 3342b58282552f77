// Export of a rig to the TOML calibration layout of Pose2Sim (Calib.toml) and anipose
// (calibration.toml), so their users can reuse a swimcap calibration:
//
//   [cam_01]
//   name = "left"
//   size = [ 720.0, 576.0]                          # width, height in pixels
//   matrix = [ [ fx, 0.0, cx], [ 0.0, fy, cy], [ 0.0, 0.0, 1.0]]
//   distortions = [ k1, k2, p1, p2]                 # OpenCV order; k3 appended when != 0
//   rotation = [ rx, ry, rz]                        # cam_from_world, Rodrigues vector
//   translation = [ tx, ty, tz]                     # cam_from_world, metres
//   fisheye = false
//
//   [metadata]
//   adjusted = false
//   error = 0.0
// Sections are numbered cam_01, cam_02, ... in rig order (Pose2Sim's convention; anipose
// reads any [cam_*] section and uses `name`).
#pragma once

#include <string>

#include "common/camera.h"

namespace swimcap::processing::calib {

/// `error`: the calibration's reprojection RMS in px written to [metadata] (0 if unknown).
std::string RigToPose2SimToml(const Rig& rig, double error_px = 0);
/// Writes it atomically; throws InputError naming `path`.
void WritePose2SimToml(const Rig& rig, const std::string& path, double error_px = 0);

}  // namespace swimcap::processing::calib
