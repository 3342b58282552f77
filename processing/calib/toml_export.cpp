#include "processing/calib/toml_export.h"

#include <fmt/format.h>

#include "common/atomic_file.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::calib {
namespace {

// Shortest text that reads back to the same double; always with a decimal point so TOML
// sees a float, never an integer.
std::string Float(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

}  // namespace

std::string RigToPose2SimToml(const Rig& rig, double error_px) {
  std::string out;
  int index = 0;
  for (const CameraModel& camera : rig.cameras) {
    const Intrinsics& in = camera.intrinsics;
    const Eigen::Vector3d r = camera.cam_from_world.RotationVector();
    const Eigen::Vector3d& t = camera.cam_from_world.translation;
    out += fmt::format("[cam_{:02d}]\n", ++index);
    out += fmt::format("name = {}\n", Quote(camera.name));
    out += fmt::format("size = [ {}, {}]\n", Float(in.width), Float(in.height));
    out += fmt::format("matrix = [ [ {}, 0.0, {}], [ 0.0, {}, {}], [ 0.0, 0.0, 1.0]]\n", Float(in.fx), Float(in.cx),
                       Float(in.fy), Float(in.cy));
    if (in.k3 != 0) {
      out += fmt::format("distortions = [ {}, {}, {}, {}, {}]\n", Float(in.k1), Float(in.k2), Float(in.p1),
                         Float(in.p2), Float(in.k3));
    } else {
      out += fmt::format("distortions = [ {}, {}, {}, {}]\n", Float(in.k1), Float(in.k2), Float(in.p1), Float(in.p2));
    }
    out += fmt::format("rotation = [ {}, {}, {}]\n", Float(r.x()), Float(r.y()), Float(r.z()));
    out += fmt::format("translation = [ {}, {}, {}]\n", Float(t.x()), Float(t.y()), Float(t.z()));
    out += "fisheye = false\n\n";
  }
  out += fmt::format("[metadata]\nadjusted = false\nerror = {}\n", Float(error_px));
  return out;
}

void WritePose2SimToml(const Rig& rig, const std::string& path, double error_px) {
  const Status status = WriteFileAtomically(path, RigToPose2SimToml(rig, error_px));
  if (!status) throw InputError(path, "", "cannot write: " + status.error().message);
}

}  // namespace swimcap::processing::calib
