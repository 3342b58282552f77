// A nanoflann KD-tree over a std::vector of Eigen points: the adaptor nanoflann asks for
// (point count, coordinate, no precomputed bounding box) and the index type the tracker
// and the model fit query for closest points.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nanoflann.hpp>

namespace swimcap::processing::io {

struct PointCloudAdaptor {
  const std::vector<Eigen::Vector3d>* points = nullptr;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  double kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*points)[i][static_cast<int>(dim)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const { return false; }
};

using PointKdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloudAdaptor>,
                                                        PointCloudAdaptor, 3, std::uint32_t>;

/// A KD-tree over `points` (not copied: they must outlive the index) for bounded
/// nearest-point queries; an empty set has no nearest point.
class PointIndex {
 public:
  explicit PointIndex(const std::vector<Eigen::Vector3d>& points)
      : cloud_{&points}, tree_(3, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(12)) {
    tree_.buildIndex();
  }
  /// The nearest point closer than sqrt(bound_sq) (its index and squared distance);
  /// false when there is none. The bound prunes the search from the start.
  bool NearestWithin(const Eigen::Vector3d& query, double bound_sq, std::uint32_t& index, double& distance_sq) const {
    if (cloud_.points->empty()) return false;
    nanoflann::KNNResultSet<double, std::uint32_t> result(1);
    std::uint32_t found = 0;
    double d2 = 0;
    result.init(&found, &d2);
    d2 = bound_sq;  // the search prunes with worstDist() from the start
    tree_.findNeighbors(result, query.data(), nanoflann::SearchParams(32, 0.0f, false));
    if (result.size() == 0 || !(d2 < bound_sq)) return false;
    index = found;
    distance_sq = d2;
    return true;
  }
  /// The nearest and second-nearest points closer than sqrt(bound_sq): how many there
  /// are (0, 1 or 2), the nearest's index and squared distance, and `second_sq`, the
  /// second's squared distance or bound_sq when there is none (no other point is closer).
  int NearestTwoWithin(const Eigen::Vector3d& query, double bound_sq, std::uint32_t& index, double& distance_sq,
                       double& second_sq) const {
    second_sq = bound_sq;
    if (cloud_.points->empty()) return 0;
    nanoflann::KNNResultSet<double, std::uint32_t> result(2);
    std::uint32_t found[2] = {0, 0};
    double d2[2] = {0, 0};
    result.init(found, d2);
    d2[1] = bound_sq;  // worstDist() until two are found
    tree_.findNeighbors(result, query.data(), nanoflann::SearchParams(32, 0.0f, false));
    const int count = static_cast<int>(result.size());
    if (count == 0 || !(d2[0] < bound_sq)) return 0;
    index = found[0];
    distance_sq = d2[0];
    if (count == 2) second_sq = d2[1];
    return count;
  }

 private:
  PointCloudAdaptor cloud_;
  PointKdTree tree_;
};

/// A PointIndex over its own copy of a point list, so that whatever holds it can be
/// copied or moved: several fits of the same data share one tree (hold it by shared_ptr).
class OwnedPointIndex {
 public:
  explicit OwnedPointIndex(std::vector<Eigen::Vector3d> points) : points_(std::move(points)), index_(points_) {}
  OwnedPointIndex(const OwnedPointIndex&) = delete;
  OwnedPointIndex& operator=(const OwnedPointIndex&) = delete;
  const PointIndex& index() const { return index_; }
  /// Whether it indexes exactly `points` (same values, same order).
  bool Indexes(const std::vector<Eigen::Vector3d>& points) const { return points == points_; }

 private:
  std::vector<Eigen::Vector3d> points_;
  PointIndex index_;  // over points_
};

}  // namespace swimcap::processing::io
