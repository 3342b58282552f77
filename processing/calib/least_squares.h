// A small Levenberg-Marquardt solver for the few-parameter problems of calibration
// (3-DOF point triangulation, 6-DOF pose refinement under a non-central projection).
// Jacobians are central differences: the models here (Snell ray tracing) have no handy
// analytic derivatives, and with <= 6 parameters the extra evaluations are cheap.
#pragma once

#include <functional>

#include <Eigen/Core>

namespace swimcap::processing::calib {

struct LmOptions {
  int max_iterations = 100;        ///< outer iterations
  double relative_step = 1e-6;     ///< finite-difference step relative to |x_i| (min 1e-9 abs)
  double function_tolerance = 1e-12;  ///< stop when the cost decreases by less than this (relative)
};

struct LmSummary {
  Eigen::VectorXd x;
  double initial_cost = 0;  ///< 0.5 * |r(x0)|^2
  double final_cost = 0;    ///< 0.5 * |r(x)|^2
  int iterations = 0;
};

/// Minimizes 0.5 * |residuals(x)|^2 from x0. `residuals` must return a vector of the same
/// length for every x (no NaN at x0).
LmSummary MinimizeLm(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& residuals,
                     const Eigen::VectorXd& x0, const LmOptions& options = {});

}  // namespace swimcap::processing::calib
