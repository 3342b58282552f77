// A nanoflann KD-tree over a std::vector of Eigen points: the adaptor nanoflann asks for
// (point count, coordinate, no precomputed bounding box) and the index type the tracker
// and the model fit query for closest points.
#pragma once

#include <cstddef>
#include <cstdint>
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

}  // namespace swimcap::processing::io
