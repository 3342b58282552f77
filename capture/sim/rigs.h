// The simulator's reference camera layouts (deploy/rigs/*.yaml are written from these).
//
//   pool6     6 underwater PAL cameras (720x576, non-square pixels, barrel distortion)
//             around the reference study's 2.07 x 1.07 x 1.40 m volume below the surface:
//             4 lateral (2 each side of the lane) and 2 on the bottom looking up.
//   gaitlab8  8 cameras, 640x480, on a ring around a 4 x 1.5 x 2 m walkway volume.
#pragma once

#include <string>
#include <vector>

#include "common/camera.h"
#include "common/result.h"

namespace swimcap::sim {

/// A camera at `eye` looking at `target`; `up` picks the roll (image y points away from it).
CameraModel LookAtCamera(const std::string& name, const Intrinsics& intrinsics,
                         const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                         const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());

Rig Pool6Rig();
Rig GaitLab8Rig();
/// "pool6" or "gaitlab8".
Result<Rig> BuiltinRig(const std::string& name);
std::vector<std::string> BuiltinRigNames();

}  // namespace swimcap::sim
