// Checkerboard views for intrinsic calibration: finding the board in images and picking
// good frames from a video.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace swimcap::processing::calib {

struct BoardGeometry {
  int cols = 9;                ///< inner corners per row (OpenCV patternSize.width)
  int rows = 6;                ///< inner corners per column (patternSize.height)
  double square_size_m = 0.025;  ///< side of one square, metres

  /// Corner positions in the board frame (z = 0), row-major as OpenCV detects them.
  std::vector<cv::Point3f> ObjectPoints() const;
};

/// One image (or video frame) in which the whole board was found.
struct BoardView {
  std::string source;               ///< file name, or "<video>#<frame index>"
  std::vector<cv::Point2f> corners;  ///< sub-pixel corners, same order as ObjectPoints()
  double sharpness = 0;             ///< variance of the Laplacian inside the board's bounding box
};

/// cv::findChessboardCorners + cv::cornerSubPix on an 8-bit grey image. Returns false when
/// the full board is not found.
bool DetectBoard(const cv::Mat& gray, const BoardGeometry& board, BoardView& view);

/// Variance of the Laplacian of `gray` inside the bounding box of `corners` (sharpness:
/// motion blur and defocus lower it).
double BoardSharpness(const cv::Mat& gray, const std::vector<cv::Point2f>& corners);

/// Picks up to `max_views` views that cover the image: the board centroid is binned into a
/// grid x grid raster; the sharpest view of each cell comes first (cells in turn), then the
/// remaining views by sharpness, skipping near-duplicates (mean corner motion < 2 % of the
/// image diagonal from a view already picked).
std::vector<BoardView> SelectViewsForCoverage(std::vector<BoardView> views, cv::Size image_size,
                                              int grid, int max_views);

}  // namespace swimcap::processing::calib
