#include "processing/calib/underwater.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "processing/io/input_error.h"

namespace swimcap::processing::calib {
namespace {

/// tan of the angle whose sine is s.
double TanFromSin(double s) { return s / std::sqrt(1 - s * s); }

/// Snell refraction of unit direction v at a surface with normal +z, from index n1 to n2.
std::optional<Eigen::Vector3d> Refract(const Eigen::Vector3d& v, double n1, double n2) {
  const double eta = n1 / n2;
  const double cos_i = v.z();
  const double sin2_t = eta * eta * (1 - cos_i * cos_i);
  if (sin2_t >= 1) return std::nullopt;  // total internal reflection
  const double cos_t = std::sqrt(1 - sin2_t);
  return Eigen::Vector3d(eta * v + (cos_t - eta * cos_i) * Eigen::Vector3d::UnitZ());
}

Eigen::Vector2d ToPixel(const Intrinsics& in, const Eigen::Vector2d& normalized_undistorted) {
  const Eigen::Vector2d d = Distort(in, normalized_undistorted);
  return {in.fx * d.x() + in.cx, in.fy * d.y() + in.cy};
}

}  // namespace

void FlatPort::Check() const {
  const auto positive = [](const char* name, double v) {
    if (!(v > 0) || !std::isfinite(v)) throw OptionsError(name, fmt::format("must be > 0, got {}", v));
  };
  if (!(port_distance_m >= 0) || !std::isfinite(port_distance_m))
    throw OptionsError("port-distance", fmt::format("must be >= 0 metres, got {}", port_distance_m));
  if (!(glass_thickness_m >= 0) || !std::isfinite(glass_thickness_m))
    throw OptionsError("glass-thickness", fmt::format("must be >= 0 metres, got {}", glass_thickness_m));
  positive("air-index", air_index);
  positive("glass-index", glass_index);
  positive("water-index", water_index);
  if (glass_index < air_index || water_index < air_index)
    throw OptionsError("water-index", "glass and water must be optically denser than the housing's air");
}

double FlatPort::VirtualCentreZ() const {
  return port_distance_m + glass_thickness_m - port_distance_m * water_index / air_index -
         glass_thickness_m * water_index / glass_index;
}

void FlatPortFitOptions::Check() const {
  if (grid < 4 || grid > 200) throw OptionsError("fit-grid", fmt::format("must be in [4, 200], got {}", grid));
  if (!(depth_min_m > 0) || !(depth_max_m >= depth_min_m))
    throw OptionsError("fit-depth", fmt::format("need 0 < min <= max, got [{}, {}] m", depth_min_m, depth_max_m));
  if (depths < 1 || depths > 50) throw OptionsError("fit-depths", fmt::format("must be in [1, 50], got {}", depths));
}

Intrinsics LavestUnderwater(const Intrinsics& air, double water_index, double air_index) {
  const double n = water_index / air_index;
  Intrinsics w = air;
  w.fx = air.fx * n;
  w.fy = air.fy * n;
  w.k1 = air.k1 * n * n;
  w.k2 = air.k2 * std::pow(n, 4);
  w.k3 = air.k3 * std::pow(n, 6);
  w.p1 = air.p1 * n;
  w.p2 = air.p2 * n;
  return w;
}

std::optional<Eigen::Vector2d> FlatPortCamera::ProjectInCamera(const Eigen::Vector3d& p) const {
  const FlatPort& port = port_;
  const double d = port.port_distance_m, t = port.glass_thickness_m;
  if (!(p.z() > d + t)) return std::nullopt;
  const double rho = std::hypot(p.x(), p.y());
  if (rho == 0) return ToPixel(air_, Eigen::Vector2d::Zero());
  const double water_path = p.z() - d - t;
  const auto radial_offset = [&](double s) {  // s = sin of the in-air angle
    return d * TanFromSin(s) + t * TanFromSin(s * port.air_index / port.glass_index) +
           water_path * TanFromSin(s * port.air_index / port.water_index);
  };
  // radial_offset increases monotonically with s: bisection to machine precision.
  double lo = 0, hi = std::nextafter(1.0, 0.0);
  if (radial_offset(hi) < rho) return std::nullopt;  // beyond the widest ray through the port
  for (int i = 0; i < 64 && hi - lo > 1e-17; ++i) {
    const double mid = 0.5 * (lo + hi);
    (radial_offset(mid) < rho ? lo : hi) = mid;
  }
  const double r_air = TanFromSin(0.5 * (lo + hi));
  return ToPixel(air_, Eigen::Vector2d(p.x(), p.y()) * (r_air / rho));
}

std::optional<Ray> FlatPortCamera::BackProjectInCamera(const Eigen::Vector2d& pixel) const {
  const auto normalized =
      UndistortChecked(air_, {(pixel.x() - air_.cx) / air_.fx, (pixel.y() - air_.cy) / air_.fy});
  if (!normalized) return std::nullopt;
  const Eigen::Vector3d in_air = Eigen::Vector3d(normalized->x(), normalized->y(), 1).normalized();
  const Eigen::Vector3d inner = in_air * (port_.port_distance_m / in_air.z());
  const auto in_glass = Refract(in_air, port_.air_index, port_.glass_index);
  if (!in_glass) return std::nullopt;
  const Eigen::Vector3d outer = inner + *in_glass * (port_.glass_thickness_m / in_glass->z());
  const auto in_water = Refract(*in_glass, port_.glass_index, port_.water_index);
  if (!in_water) return std::nullopt;
  return Ray{outer, in_water->normalized()};
}

std::optional<Eigen::Vector2d> FlatPortCamera::Project(const Eigen::Vector3d& point_in_world) const {
  return ProjectInCamera(cam_from_world_ * point_in_world);
}

std::optional<Ray> FlatPortCamera::BackProject(const Eigen::Vector2d& pixel) const {
  auto ray = BackProjectInCamera(pixel);
  if (!ray) return std::nullopt;
  const Rigid3 world_from_cam = cam_from_world_.Inverse();
  return Ray{world_from_cam * ray->origin_in_world, world_from_cam.rotation * ray->direction_in_world};
}

FlatPortFit FitFlatPort(const Intrinsics& air, const FlatPort& port, const FlatPortFitOptions& options,
                        const std::string& source) {
  port.Check();
  options.Check();
  const FlatPortCamera exact(air, port, Rigid3{});
  const double delta = port.VirtualCentreZ();
  const Intrinsics lavest = LavestUnderwater(air, port.water_index, port.air_index);

  struct Sample {
    Eigen::Vector2d pixel, apparent;  // apparent: (x, y) / (z - delta) of a point on the ray
  };
  std::vector<Sample> samples;
  int failed = 0;
  for (int iy = 0; iy < options.grid; ++iy) {
    for (int ix = 0; ix < options.grid; ++ix) {
      const Eigen::Vector2d pixel((air.width - 1.0) * ix / (options.grid - 1), (air.height - 1.0) * iy / (options.grid - 1));
      const auto ray = exact.BackProjectInCamera(pixel);
      if (!ray) {
        ++failed;
        continue;
      }
      for (int k = 0; k < options.depths; ++k) {
        const double z = options.depths == 1 ? options.depth_min_m
                                             : options.depth_min_m + (options.depth_max_m - options.depth_min_m) * k /
                                                                         (options.depths - 1);
        if (z <= ray->origin_in_world.z()) continue;
        const Eigen::Vector3d p =
            ray->origin_in_world + ray->direction_in_world * ((z - ray->origin_in_world.z()) / ray->direction_in_world.z());
        samples.push_back({pixel, Eigen::Vector2d(p.x(), p.y()) / (z - delta)});
      }
    }
  }
  if (failed * 2 > options.grid * options.grid || samples.size() < 12)
    throw InputError(source, "distortion_coefficients",
                     fmt::format("the in-air distortion cannot be inverted over {} of {} image samples: the "
                                 "intrinsics do not describe this image size",
                                 failed, options.grid * options.grid));

  // Unknowns theta = s * [1, k1, k2, k3, p1, p2] (s: focal scale), linear in the Brown
  // model: (u - cx) / fx = s * (x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)).
  const int columns = 3 + (options.fit_k3 ? 1 : 0) + (options.fit_tangential ? 2 : 0);
  Eigen::MatrixXd a(2 * static_cast<Eigen::Index>(samples.size()), columns);
  Eigen::VectorXd b(a.rows());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const double x = samples[i].apparent.x(), y = samples[i].apparent.y();
    const double r2 = x * x + y * y;
    const auto row = static_cast<Eigen::Index>(2 * i);
    int c = 0;
    if (options.fit_tangential) {
      a(row, c) = x;
      a(row + 1, c) = y;
    } else {  // tangential terms fixed at Lavest's scaled in-air values
      a(row, c) = x + 2 * lavest.p1 * x * y + lavest.p2 * (r2 + 2 * x * x);
      a(row + 1, c) = y + lavest.p1 * (r2 + 2 * y * y) + 2 * lavest.p2 * x * y;
    }
    ++c;
    a(row, c) = x * r2;
    a(row + 1, c) = y * r2;
    ++c;
    a(row, c) = x * r2 * r2;
    a(row + 1, c) = y * r2 * r2;
    ++c;
    if (options.fit_k3) {
      a(row, c) = x * r2 * r2 * r2;
      a(row + 1, c) = y * r2 * r2 * r2;
      ++c;
    }
    if (options.fit_tangential) {
      a(row, c) = 2 * x * y;
      a(row + 1, c) = r2 + 2 * y * y;
      a(row, c + 1) = r2 + 2 * x * x;
      a(row + 1, c + 1) = 2 * x * y;
    }
    b(row) = (samples[i].pixel.x() - air.cx) / air.fx;
    b(row + 1) = (samples[i].pixel.y() - air.cy) / air.fy;
  }
  const Eigen::VectorXd theta = a.colPivHouseholderQr().solve(b);
  const double s = theta[0];
  FlatPortFit fit;
  fit.virtual_centre_z = delta;
  Intrinsics& w = fit.intrinsics;
  w = air;
  w.fx = s * air.fx;
  w.fy = s * air.fy;
  w.k1 = theta[1] / s;
  w.k2 = theta[2] / s;
  w.k3 = options.fit_k3 ? theta[3] / s : 0.0;
  if (options.fit_tangential) {
    const int c = options.fit_k3 ? 4 : 3;
    w.p1 = theta[c] / s;
    w.p2 = theta[c + 1] / s;
  } else {
    w.p1 = lavest.p1;
    w.p2 = lavest.p2;
  }
  double sum = 0;
  for (const Sample& sample : samples) {
    const double e = (ToPixel(w, sample.apparent) - sample.pixel).norm();
    sum += e * e;
    fit.max_px = std::max(fit.max_px, e);
  }
  fit.rms_px = std::sqrt(sum / static_cast<double>(samples.size()));
  return fit;
}

}  // namespace swimcap::processing::calib
