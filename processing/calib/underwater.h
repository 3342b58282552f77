// `calib underwater`: from in-air intrinsics to underwater projection.
//
// A camera in a housing looks through a flat port (air gap, glass, water). Two models:
//
// (a) Lavest et al. 2000 ("Underwater camera calibration", ECCV 2000, LNCS 1843): for a
//     thin port at the centre of projection, paraxial refraction scales normalized image
//     radii by n_a / n_w, so the pinhole's focal lengths scale by n = n_w / n_a (1.333)
//     and the distortion, written in the new normalized radius r_w = r_a / n, becomes
//       f_w = n f_a,  k1_w = n^2 k1_a,  k2_w = n^4 k2_a,  k3_w = n^6 k3_a,  p_w = n p_a.
//     This keeps the lens distortion but ignores the distortion refraction itself adds.
// (b) Flat-port refraction model: the exact Snell mapping through the port (ray tracer
//     below) is approximated, over the whole image and a range of depths, by a pinhole at
//     the paraxial virtual centre with Brown radial (k1 k2 k3) and tangential terms, fitted
//     by linear least squares. It keeps the lens' own distortion and adds the radial terms
//     refraction induces (for d = t = 0: r_a = n r_w / sqrt(1 - (n^2 - 1) r_w^2), i.e.
//     k1 ~ (n^2 - 1) / 2 ~ 0.39 before the lens).
// The exact ray tracer (FlatPortCamera) is offered as a projection function for scoring.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>

#include "common/camera.h"
#include "processing/calib/projection.h"

namespace swimcap::processing::calib {

/// Flat port perpendicular to the optical axis (camera frame: z forward).
struct FlatPort {
  double port_distance_m = 0.02;    ///< centre of projection to the inner glass surface
  double glass_thickness_m = 0.01;  ///< port thickness
  double air_index = 1.0;           ///< inside the housing
  double glass_index = 1.49;        ///< PMMA/acrylic 1.49; crown glass ~1.52
  double water_index = 1.333;       ///< fresh water at 20 C (pool water: same to 1e-3)

  void Check() const;  ///< throws OptionsError
  /// Axial position (camera frame z, m) of the paraxial virtual centre of projection seen
  /// from the water: delta = d + t - d n_w / n_a - t n_w / n_g (negative: behind the camera).
  double VirtualCentreZ() const;
};

/// Model (a): Lavest's scaling of in-air intrinsics (see above). Image size and principal
/// point unchanged.
Intrinsics LavestUnderwater(const Intrinsics& air, double water_index = 1.333, double air_index = 1.0);

struct FlatPortFitOptions {
  int grid = 24;                ///< samples per image side
  double depth_min_m = 1.0;     ///< depths (camera frame z) the fit covers: the volume's
  double depth_max_m = 4.0;     ///<   near and far distances from the camera
  int depths = 5;               ///< depth samples in [min, max]
  bool fit_k3 = true;           ///< false: k3 = 0
  bool fit_tangential = true;   ///< false: p1 = p2 = the scaled in-air ones (Lavest)

  void Check() const;  ///< throws OptionsError
};

struct FlatPortFit {
  Intrinsics intrinsics;      ///< underwater pinhole + Brown at the virtual centre
  double virtual_centre_z = 0;  ///< FlatPort::VirtualCentreZ(): the model's centre in the camera frame
  double rms_px = 0;          ///< fit residual over the samples
  double max_px = 0;
};

/// Model (b). Throws OptionsError on bad options, InputError(source: the intrinsics file
/// and camera) when the in-air
/// distortion cannot be inverted over the image.
FlatPortFit FitFlatPort(const Intrinsics& air, const FlatPort& port, const FlatPortFitOptions& options,
                        const std::string& source = "");

/// The exact model: in-air pinhole + Brown lens behind a flat port, rays refracted by
/// Snell's law at both glass surfaces. Not a central camera.
class FlatPortCamera final : public ProjectionModel {
 public:
  FlatPortCamera(Intrinsics air, FlatPort port, Rigid3 cam_from_world)
      : air_(std::move(air)), port_(port), cam_from_world_(std::move(cam_from_world)) {}

  /// Solves for the in-air ray angle whose refracted path reaches the point (1-D, the
  /// path lies in the plane of the optical axis and the point). nullopt for points not
  /// beyond the port (z <= d + t in the camera frame).
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point_in_world) const override;
  /// Ray leaving the outer port surface into the water.
  std::optional<Ray> BackProject(const Eigen::Vector2d& pixel) const override;

  /// Both in the camera frame.
  std::optional<Eigen::Vector2d> ProjectInCamera(const Eigen::Vector3d& point_in_cam) const;
  std::optional<Ray> BackProjectInCamera(const Eigen::Vector2d& pixel) const;

  const Intrinsics& air() const { return air_; }
  const FlatPort& port() const { return port_; }
  const Rigid3& cam_from_world() const { return cam_from_world_; }

 private:
  Intrinsics air_;
  FlatPort port_;
  Rigid3 cam_from_world_;
};

}  // namespace swimcap::processing::calib
