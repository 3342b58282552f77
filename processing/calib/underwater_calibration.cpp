#include "processing/calib/underwater_calibration.h"

#include <cmath>
#include <memory>

#include <fmt/format.h>

namespace swimcap::processing::calib {
namespace {

ModelReport Report(const std::string& name, const std::vector<std::unique_ptr<ProjectionModel>>& models,
                   const Rig& rig, const ControlPoints& points, const Observations& observations) {
  ModelsByCamera by_camera;
  for (std::size_t i = 0; i < rig.cameras.size(); ++i) by_camera[rig.cameras[i].name] = models[i].get();
  return {name, ComputeCameraErrors(by_camera, points, observations),
          ComputeReconstructionErrors(by_camera, points, observations)};
}

}  // namespace

UnderwaterResult CalibrateUnderwater(const Rig& air_rig, const std::string& source, const UnderwaterOptions& options,
                                     const ControlPoints* points, const Observations* observations) {
  options.Check();
  UnderwaterResult result;
  result.lavest = air_rig;
  result.flatport = air_rig;
  for (std::size_t i = 0; i < air_rig.cameras.size(); ++i) {
    const CameraModel& air = air_rig.cameras[i];
    result.lavest.cameras[i].intrinsics =
        LavestUnderwater(air.intrinsics, options.port.water_index, options.port.air_index);
    result.fits.push_back(FitFlatPort(air.intrinsics, options.port, options.fit, source + ": camera " + air.name));
    result.flatport.cameras[i].intrinsics = result.fits.back().intrinsics;
  }
  if (points == nullptr || observations == nullptr) return result;

  result.lavest = SolveExtrinsics(result.lavest, *points, *observations, options.extrinsics);
  result.flatport = SolveExtrinsics(result.flatport, *points, *observations, options.extrinsics);

  std::vector<std::unique_ptr<ProjectionModel>> lavest, flatport, raytrace;
  for (std::size_t i = 0; i < air_rig.cameras.size(); ++i) {
    lavest.push_back(std::make_unique<PinholeProjection>(result.lavest.cameras[i]));
    flatport.push_back(std::make_unique<PinholeProjection>(result.flatport.cameras[i]));
    // Exact model: start at model (b)'s pose moved from the virtual to the real centre
    // (point_in_cam = point_in_virtual + delta * z), then refine through the ray tracer.
    const CameraModel& b = result.flatport.cameras[i];
    Rigid3 start = b.cam_from_world;
    start.translation.z() += result.fits[i].virtual_centre_z;
    const Intrinsics air = air_rig.cameras[i].intrinsics;
    const FlatPort port = options.port;
    const Correspondences c = CorrespondencesOf(b.name, *points, *observations);
    const Rigid3 pose = RefinePose(
        [&](const Rigid3& cam_from_world, const Eigen::Vector3d& p) {
          return FlatPortCamera(air, port, cam_from_world).Project(p);
        },
        start, c.points_in_world, c.pixels);
    result.raytrace_poses.push_back(pose);
    raytrace.push_back(std::make_unique<FlatPortCamera>(air, port, pose));
  }
  result.reports.push_back(Report("lavest", lavest, air_rig, *points, *observations));
  result.reports.push_back(Report("flatport", flatport, air_rig, *points, *observations));
  result.reports.push_back(Report("raytrace", raytrace, air_rig, *points, *observations));
  return result;
}

std::string FormatModelComparison(const std::vector<ModelReport>& reports) {
  std::string out = fmt::format("{:<10} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>11}\n", "model", "points", "RMS x mm",
                                "RMS y mm", "RMS z mm", "RMS 3D mm", "max 3D mm", "reproj px");
  for (const ModelReport& r : reports) {
    const ReconstructionSummary s = Summarize(r.reconstruction);
    double sum = 0;
    int n = 0;
    for (const CameraError& e : r.camera_errors) {
      sum += e.rms_px * e.rms_px * e.points;
      n += e.points;
    }
    out += fmt::format("{:<10} {:>6} {:>9.2f} {:>9.2f} {:>9.2f} {:>9.2f} {:>9.2f} {:>11.3f}\n", r.model, s.points,
                       s.rms_mm.x(), s.rms_mm.y(), s.rms_mm.z(), s.rms_3d_mm, s.max_3d_mm,
                       n > 0 ? std::sqrt(sum / n) : 0.0);
  }
  return out;
}

}  // namespace swimcap::processing::calib
