#include "processing/calib/board.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace swimcap::processing::calib {

std::vector<cv::Point3f> BoardGeometry::ObjectPoints() const {
  std::vector<cv::Point3f> points;
  points.reserve(static_cast<std::size_t>(cols * rows));
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      points.emplace_back(static_cast<float>(c * square_size_m), static_cast<float>(r * square_size_m), 0.f);
  return points;
}

double BoardSharpness(const cv::Mat& gray, const std::vector<cv::Point2f>& corners) {
  cv::Rect box = cv::boundingRect(corners) & cv::Rect(0, 0, gray.cols, gray.rows);
  if (box.width < 3 || box.height < 3) return 0;
  cv::Mat laplacian;
  cv::Laplacian(gray(box), laplacian, CV_64F);
  cv::Scalar mean, stddev;
  cv::meanStdDev(laplacian, mean, stddev);
  return stddev[0] * stddev[0];
}

bool DetectBoard(const cv::Mat& gray, const BoardGeometry& board, BoardView& view) {
  CV_Assert(gray.type() == CV_8UC1);
  std::vector<cv::Point2f> corners;
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
  const cv::Size pattern(board.cols, board.rows);
  if (!cv::findChessboardCorners(gray, pattern, corners, flags)) {
    if (!cv::findChessboardCornersSB(gray, pattern, corners, cv::CALIB_CB_NORMALIZE_IMAGE)) return false;
  }
  // Search window: OpenCV's sample uses 11x11 (half size 5) at 640x480; keep it inside
  // half a square so the refinement never jumps to a neighbouring corner.
  const double square_px = cv::norm(corners[0] - corners[1]);
  const int half = std::clamp(static_cast<int>(square_px / 2) - 1, 2, 11);
  cv::cornerSubPix(gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01));
  view.corners = std::move(corners);
  view.sharpness = BoardSharpness(gray, view.corners);
  return true;
}

std::vector<BoardView> SelectViewsForCoverage(std::vector<BoardView> views, cv::Size image_size,
                                              int grid, int max_views) {
  std::sort(views.begin(), views.end(),
            [](const BoardView& a, const BoardView& b) { return a.sharpness > b.sharpness; });
  const double diagonal = std::hypot(image_size.width, image_size.height);
  std::vector<BoardView> picked;
  std::vector<bool> used(views.size(), false);
  const auto near_duplicate = [&](const BoardView& view) {
    for (const BoardView& p : picked) {
      double sum = 0;
      for (std::size_t i = 0; i < view.corners.size(); ++i) sum += cv::norm(view.corners[i] - p.corners[i]);
      if (sum / static_cast<double>(view.corners.size()) < 0.02 * diagonal) return true;
    }
    return false;
  };
  // Sharpest view per coverage cell, visiting the cells round-robin.
  std::map<int, std::vector<std::size_t>> cells;
  for (std::size_t i = 0; i < views.size(); ++i) {
    cv::Point2f centroid(0, 0);
    for (const auto& c : views[i].corners) centroid += c;
    centroid *= 1.0f / static_cast<float>(views[i].corners.size());
    const int cx = std::clamp(static_cast<int>(centroid.x * grid / image_size.width), 0, grid - 1);
    const int cy = std::clamp(static_cast<int>(centroid.y * grid / image_size.height), 0, grid - 1);
    cells[cy * grid + cx].push_back(i);  // already sorted by sharpness
  }
  bool any = true;
  for (std::size_t round = 0; any && static_cast<int>(picked.size()) < max_views; ++round) {
    any = false;
    for (auto& [cell, members] : cells) {
      if (static_cast<int>(picked.size()) >= max_views) break;
      // The next sharpest member of this cell that is not a duplicate.
      for (const std::size_t i : members) {
        if (used[i]) continue;
        used[i] = true;
        if (near_duplicate(views[i])) continue;
        picked.push_back(views[i]);
        any = true;
        break;
      }
    }
  }
  return picked;
}

}  // namespace swimcap::processing::calib
