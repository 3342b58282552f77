#include "capture/sim/rigs.h"

#include <cmath>

namespace swimcap::sim {

CameraModel LookAtCamera(const std::string& name, const Intrinsics& intrinsics,
                         const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                         const Eigen::Vector3d& up) {
  const Eigen::Vector3d forward = (target - eye).normalized();
  // Looking (nearly) along `up` leaves the roll undefined: fall back to the x axis.
  const Eigen::Vector3d hint = std::abs(forward.dot(up.normalized())) > 0.99 ? Eigen::Vector3d::UnitX() : up;
  const Eigen::Vector3d right = forward.cross(hint).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  CameraModel camera;
  camera.name = name;
  camera.intrinsics = intrinsics;
  Eigen::Matrix3d world_from_cam;
  world_from_cam << right, down, forward;
  camera.cam_from_world.rotation = world_from_cam.transpose();
  camera.cam_from_world.translation = -(camera.cam_from_world.rotation * eye);
  return camera;
}

Rig Pool6Rig() {
  // PAL 4:3 pixels are 12:11 wider than tall, hence fy = fx * 12/11. Housings behind a flat
  // port give visible barrel distortion.
  Intrinsics pal;
  pal.width = 720;
  pal.height = 576;
  pal.fx = 520;
  pal.fy = 520 * 12.0 / 11.0;
  pal.cx = 359.5 + 4.2;
  pal.cy = 287.5 - 3.1;
  pal.k1 = -0.16;
  pal.k2 = 0.045;
  pal.p1 = 0.0004;
  pal.p2 = -0.0003;
  Rig rig;
  // Volume below the surface (z = 0): 2.07 m along the lane, 1.07 m across, 1.40 m deep.
  rig.volume = Eigen::AlignedBox3d(Eigen::Vector3d(-1.035, -0.535, -1.40), Eigen::Vector3d(1.035, 0.535, 0.0));
  const Eigen::Vector3d centre(0, 0, -0.45);
  auto with_offset = [&](double dcx, double dcy, double dk1) {
    Intrinsics in = pal;
    in.cx += dcx;
    in.cy += dcy;
    in.k1 += dk1;
    return in;
  };
  rig.cameras.push_back(LookAtCamera("lat-1", with_offset(0, 0, 0), {-0.85, -2.3, -0.40}, centre + Eigen::Vector3d(-0.2, 0, 0)));
  rig.cameras.push_back(LookAtCamera("lat-2", with_offset(-3.5, 2.0, 0.01), {0.85, -2.3, -0.45}, centre + Eigen::Vector3d(0.2, 0, 0)));
  rig.cameras.push_back(LookAtCamera("lat-3", with_offset(2.5, -1.5, -0.01), {0.85, 2.3, -0.40}, centre + Eigen::Vector3d(0.2, 0, 0)));
  rig.cameras.push_back(LookAtCamera("lat-4", with_offset(-1.0, 3.0, 0.005), {-0.85, 2.3, -0.45}, centre + Eigen::Vector3d(-0.2, 0, 0)));
  rig.cameras.push_back(LookAtCamera("bottom-1", with_offset(1.5, 1.0, -0.005), {-0.55, 0.15, -2.25}, centre + Eigen::Vector3d(-0.25, 0, 0)));
  rig.cameras.push_back(LookAtCamera("bottom-2", with_offset(-2.0, -2.5, 0.0), {0.55, -0.15, -2.25}, centre + Eigen::Vector3d(0.25, 0, 0)));
  return rig;
}

Rig GaitLab8Rig() {
  Intrinsics vga;
  vga.width = 640;
  vga.height = 480;
  vga.fx = 560;
  vga.fy = 560;
  vga.cx = 319.5;
  vga.cy = 239.5;
  vga.k1 = -0.11;
  vga.k2 = 0.02;
  Rig rig;
  rig.volume = Eigen::AlignedBox3d(Eigen::Vector3d(-2.0, -0.75, 0.0), Eigen::Vector3d(2.0, 0.75, 2.0));
  const Eigen::Vector3d target(0, 0, 0.9);
  const double kPi = 3.14159265358979323846;
  for (int i = 0; i < 8; ++i) {
    // An ellipse around the walkway (longer along x), heights alternating 2.0 / 2.6 m.
    const double angle = 2 * kPi * (i + 0.5) / 8;
    const Eigen::Vector3d eye(4.4 * std::cos(angle), 3.3 * std::sin(angle), i % 2 == 0 ? 2.0 : 2.6);
    Intrinsics in = vga;
    in.cx += (i % 3) - 1.0;
    in.cy += ((i + 1) % 3) - 1.0;
    rig.cameras.push_back(LookAtCamera("gait-" + std::to_string(i + 1), in, eye, target));
  }
  return rig;
}

Result<Rig> BuiltinRig(const std::string& name) {
  if (name == "pool6") return Pool6Rig();
  if (name == "gaitlab8") return GaitLab8Rig();
  return MakeError(ErrorCode::kInvalidArgument, "unknown built-in rig '{}' (expected pool6 or gaitlab8)", name);
}

std::vector<std::string> BuiltinRigNames() { return {"pool6", "gaitlab8"}; }

}  // namespace swimcap::sim
