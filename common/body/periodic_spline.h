// Internal to common/body: a periodic C1 cubic Hermite spline through keyframes (knots
// in [0, 1), Catmull-Rom tangents on non-uniform knots). The motions use it for joint
// angle curves and hand paths: it passes exactly through every keyframe, so a keyframe
// value is a stated ground truth, and it is continuous with its first derivative
// everywhere including the wrap from 1 back to 0.
#pragma once

#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

namespace swimcap::body::internal {

template <typename T>
class PeriodicSpline {
 public:
  /// keys: (knot, value) with strictly increasing knots in [0, 1); at least 2.
  explicit PeriodicSpline(std::vector<std::pair<double, T>> keys) : keys_(std::move(keys)) {
    if (keys_.size() < 2) throw std::invalid_argument("PeriodicSpline: need two keyframes");
    for (std::size_t i = 0; i < keys_.size(); ++i) {
      if (keys_[i].first < 0 || keys_[i].first >= 1 ||
          (i > 0 && keys_[i].first <= keys_[i - 1].first)) {
        throw std::invalid_argument("PeriodicSpline: knots must increase within [0, 1)");
      }
    }
    const std::size_t n = keys_.size();
    tangents_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t prev = (i + n - 1) % n;
      const std::size_t next = (i + 1) % n;
      double t_prev = keys_[prev].first;
      double t_next = keys_[next].first;
      if (prev >= i) t_prev -= 1.0;
      if (next <= i) t_next += 1.0;
      tangents_[i] = (keys_[next].second - keys_[prev].second) * (1.0 / (t_next - t_prev));
    }
  }

  /// Value at cycle fraction u (any real; taken modulo 1).
  T operator()(double u) const {
    u -= std::floor(u);
    const std::size_t n = keys_.size();
    // Interval [k_i, k_{i+1}) containing u; the last interval wraps to the first knot.
    std::size_t i = n - 1;
    for (std::size_t j = 0; j + 1 < n; ++j) {
      if (u >= keys_[j].first && u < keys_[j + 1].first) {
        i = j;
        break;
      }
    }
    const std::size_t k = (i + 1) % n;
    double t0 = keys_[i].first;
    double t1 = keys_[k].first;
    if (k == 0) t1 += 1.0;
    if (u < t0) u += 1.0;  // u before the first knot lies in the wrapped interval
    const double h = t1 - t0;
    const double s = (u - t0) / h;
    const double s2 = s * s;
    const double s3 = s2 * s;
    return keys_[i].second * (2 * s3 - 3 * s2 + 1) + tangents_[i] * (h * (s3 - 2 * s2 + s)) +
           keys_[k].second * (-2 * s3 + 3 * s2) + tangents_[k] * (h * (s3 - s2));
  }

 private:
  std::vector<std::pair<double, T>> keys_;
  std::vector<T> tangents_;
};

}  // namespace swimcap::body::internal
