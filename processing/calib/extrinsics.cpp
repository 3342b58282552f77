#include "processing/calib/extrinsics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>

#include "common/atomic_file.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::calib {

void ExtrinsicsOptions::Check() const {
  if (min_points_per_camera < 4)
    throw OptionsError("min-points", fmt::format("PnP needs at least 4 points, got {}", min_points_per_camera));
}

Rigid3 SolvePnPPose(const Intrinsics& in, const std::vector<Eigen::Vector3d>& points_in_world,
                    const std::vector<Eigen::Vector2d>& pixels, bool refine_lm) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (const auto& p : points_in_world) object.emplace_back(p.x(), p.y(), p.z());
  for (const auto& p : pixels) image.emplace_back(p.x(), p.y());
  const cv::Mat k = (cv::Mat_<double>(3, 3) << in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
  const cv::Mat d = (cv::Mat_<double>(1, 5) << in.k1, in.k2, in.p1, in.p2, in.k3);
  cv::Mat rvec, tvec;
  cv::solvePnP(object, image, k, d, rvec, tvec, false, cv::SOLVEPNP_EPNP);
  cv::solvePnP(object, image, k, d, rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  if (refine_lm)
    cv::solvePnPRefineLM(object, image, k, d, rvec, tvec,
                         cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-12));
  return Rigid3::FromRotationVector({rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2)},
                                    {tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)});
}

Correspondences CorrespondencesOf(const std::string& camera, const ControlPoints& points,
                                  const Observations& observations) {
  Correspondences c;
  for (const Observation& o : observations.rows) {
    if (o.camera != camera) continue;
    const auto it = points.point_in_world.find(o.point);
    if (it == points.point_in_world.end()) continue;
    c.names.push_back(o.point);
    c.points_in_world.push_back(it->second);
    c.pixels.push_back(o.pixel);
  }
  return c;
}

Rig SolveExtrinsics(const Rig& intrinsics_rig, const ControlPoints& points, const Observations& observations,
                    const ExtrinsicsOptions& options) {
  options.Check();
  CheckConsistent(observations, points, intrinsics_rig);
  Rig rig = intrinsics_rig;
  for (CameraModel& camera : rig.cameras) {
    const Correspondences c = CorrespondencesOf(camera.name, points, observations);
    if (static_cast<int>(c.pixels.size()) < options.min_points_per_camera)
      throw InputError(observations.source, "camera " + camera.name,
                       fmt::format("sees {} control point(s), at least {} are needed for its pose",
                                   c.pixels.size(), options.min_points_per_camera));
    try {
      camera.cam_from_world = SolvePnPPose(camera.intrinsics, c.points_in_world, c.pixels, options.refine_lm);
    } catch (const cv::Exception& e) {
      throw InputError(observations.source, "camera " + camera.name,
                       "PnP failed (degenerate control points? all on a line?): " + e.err);
    }
    for (std::size_t i = 0; i < c.points_in_world.size(); ++i) {
      if ((camera.cam_from_world * c.points_in_world[i]).z() <= 0)
        throw InputError(observations.source, "camera " + camera.name,
                         fmt::format("PnP put control point '{}' behind the camera: check the point names and "
                                     "the u,v columns", c.names[i]));
    }
  }
  return rig;
}

std::vector<CameraError> ComputeCameraErrors(const ModelsByCamera& models, const ControlPoints& points,
                                             const Observations& observations) {
  std::vector<CameraError> errors;
  for (const auto& [name, model] : models) {
    const Correspondences c = CorrespondencesOf(name, points, observations);
    CameraError e;
    e.camera = name;
    double sum = 0;
    for (std::size_t i = 0; i < c.pixels.size(); ++i) {
      const auto projected = model->Project(c.points_in_world[i]);
      const double d = projected ? (*projected - c.pixels[i]).norm() : std::numeric_limits<double>::infinity();
      sum += d * d;
      e.max_px = std::max(e.max_px, d);
      ++e.points;
    }
    e.rms_px = e.points > 0 ? std::sqrt(sum / e.points) : 0;
    errors.push_back(e);
  }
  return errors;
}

std::vector<PointError> ComputeReconstructionErrors(const ModelsByCamera& models, const ControlPoints& points,
                                                    const Observations& observations) {
  std::vector<PointError> errors;
  for (const auto& [name, truth] : points.point_in_world) {
    std::vector<PointSighting> sightings;
    for (const Observation& o : observations.rows) {
      if (o.point != name) continue;
      const auto it = models.find(o.camera);
      if (it != models.end()) sightings.push_back({it->second, o.pixel});
    }
    if (sightings.size() < 2) continue;
    const auto estimate = Triangulate(sightings);
    PointError e;
    e.point = name;
    e.cameras = static_cast<int>(sightings.size());
    if (estimate) {
      e.error_mm = (*estimate - truth) * 1000.0;
      e.error_3d_mm = e.error_mm.norm();
    } else {
      e.error_mm.setConstant(std::numeric_limits<double>::quiet_NaN());
      e.error_3d_mm = std::numeric_limits<double>::quiet_NaN();
    }
    errors.push_back(e);
  }
  return errors;
}

ReconstructionSummary Summarize(const std::vector<PointError>& errors) {
  ReconstructionSummary s;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const PointError& e : errors) {
    ++s.points;
    sum += e.error_mm.cwiseAbs2();
    s.max_3d_mm = std::max(s.max_3d_mm, e.error_3d_mm);
    if (std::isnan(e.error_3d_mm)) s.max_3d_mm = e.error_3d_mm;
  }
  if (s.points > 0) {
    s.rms_mm = (sum / s.points).cwiseSqrt();
    s.rms_3d_mm = std::sqrt(sum.sum() / s.points);
  }
  return s;
}

std::string FormatCameraErrors(const std::vector<CameraError>& errors) {
  std::string out = fmt::format("{:<16} {:>6} {:>10} {:>10}\n", "camera", "points", "RMS px", "max px");
  for (const CameraError& e : errors)
    out += fmt::format("{:<16} {:>6} {:>10.3f} {:>10.3f}\n", e.camera, e.points, e.rms_px, e.max_px);
  return out;
}

std::string FormatReconstructionErrors(const std::vector<PointError>& errors) {
  std::string out = fmt::format("{:<16} {:>7} {:>9} {:>9} {:>9} {:>9}\n", "point", "cameras", "dx mm", "dy mm",
                                "dz mm", "3D mm");
  for (const PointError& e : errors)
    out += fmt::format("{:<16} {:>7} {:>9.2f} {:>9.2f} {:>9.2f} {:>9.2f}\n", e.point, e.cameras, e.error_mm.x(),
                       e.error_mm.y(), e.error_mm.z(), e.error_3d_mm);
  const ReconstructionSummary s = Summarize(errors);
  out += fmt::format("{:<16} {:>7} {:>9.2f} {:>9.2f} {:>9.2f} {:>9.2f}   (max 3D {:.2f} mm)\n", "RMS", s.points,
                     s.rms_mm.x(), s.rms_mm.y(), s.rms_mm.z(), s.rms_3d_mm, s.max_3d_mm);
  return out;
}

std::string CameraErrorsCsv(const std::vector<CameraError>& errors) {
  std::string out = "camera,points,rms_px,max_px\n";
  for (const CameraError& e : errors) out += fmt::format("{},{},{:.6f},{:.6f}\n", e.camera, e.points, e.rms_px, e.max_px);
  return out;
}

std::string ReconstructionErrorsCsv(const std::vector<PointError>& errors) {
  std::string out = "point,cameras,dx_mm,dy_mm,dz_mm,error_mm\n";
  for (const PointError& e : errors)
    out += fmt::format("{},{},{:.4f},{:.4f},{:.4f},{:.4f}\n", e.point, e.cameras, e.error_mm.x(), e.error_mm.y(),
                       e.error_mm.z(), e.error_3d_mm);
  const ReconstructionSummary s = Summarize(errors);
  out += fmt::format("RMS,{},{:.4f},{:.4f},{:.4f},{:.4f}\n", s.points, s.rms_mm.x(), s.rms_mm.y(), s.rms_mm.z(),
                     s.rms_3d_mm);
  return out;
}

void WriteTextFile(const std::string& path, const std::string& text) {
  const Status status = WriteFileAtomically(path, text);
  if (!status) throw InputError(path, "", "cannot write: " + status.error().message);
}

}  // namespace swimcap::processing::calib
