#include "processing/calib/least_squares.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>

namespace swimcap::processing::calib {
namespace {

double Cost(const Eigen::VectorXd& r) {
  return r.allFinite() ? 0.5 * r.squaredNorm() : std::numeric_limits<double>::infinity();
}

}  // namespace

LmSummary MinimizeLm(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& residuals,
                     const Eigen::VectorXd& x0, const LmOptions& options) {
  LmSummary summary;
  summary.x = x0;
  Eigen::VectorXd r = residuals(x0);
  summary.initial_cost = summary.final_cost = Cost(r);
  if (!std::isfinite(summary.final_cost)) return summary;
  const Eigen::Index n = x0.size();
  double lambda = 1e-3;
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    summary.iterations = iteration + 1;
    Eigen::MatrixXd jacobian(r.size(), n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const double h = std::max(1e-9, options.relative_step * std::abs(summary.x[i]));
      Eigen::VectorXd plus = summary.x, minus = summary.x;
      plus[i] += h;
      minus[i] -= h;
      jacobian.col(i) = (residuals(plus) - residuals(minus)) / (2 * h);
    }
    if (!jacobian.allFinite()) break;
    const Eigen::MatrixXd jtj = jacobian.transpose() * jacobian;
    const Eigen::VectorXd jtr = jacobian.transpose() * r;
    bool improved = false;
    double new_cost = summary.final_cost;
    for (int attempt = 0; attempt < 12 && !improved; ++attempt) {
      Eigen::MatrixXd damped = jtj;
      damped.diagonal() += lambda * (jtj.diagonal().array() + 1e-12).matrix();
      const Eigen::VectorXd delta = damped.ldlt().solve(-jtr);
      const Eigen::VectorXd candidate = summary.x + delta;
      const Eigen::VectorXd candidate_r = residuals(candidate);
      new_cost = Cost(candidate_r);
      if (new_cost < summary.final_cost) {
        improved = true;
        const double decrease = summary.final_cost - new_cost;
        summary.x = candidate;
        r = candidate_r;
        const double old_cost = summary.final_cost;
        summary.final_cost = new_cost;
        lambda = std::max(lambda / 10, 1e-12);
        if (decrease <= options.function_tolerance * std::max(old_cost, 1e-30)) return summary;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  return summary;
}

}  // namespace swimcap::processing::calib
