// `calib intrinsics`: camera matrix and distortion from checkerboard views (Zhang's method
// through cv::calibrateCamera), per-view reprojection errors and outlier rejection.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "common/camera.h"
#include "processing/calib/board.h"

namespace swimcap::processing::calib {

struct IntrinsicsOptions {
  /// Inner corners of the board along a row and a column (OpenCV's samples: 9x6; the
  /// reference study's 13x9-square board: 12x8), and the square size in metres.
  BoardGeometry board;
  /// Keep k3 = 0 (CALIB_FIX_K3): advisable for narrow lenses and few views.
  bool fix_k3 = false;
  /// Keep p1 = p2 = 0 (CALIB_ZERO_TANGENT_DIST).
  bool zero_tangential = false;
  /// At most this many views enter the calibration (videos: picked for coverage and
  /// sharpness; image sets: the sharpest, spread over the image).
  int max_images = 40;
  /// A view whose RMS reprojection error exceeds outlier_factor x the median is rejected
  /// and the calibration rerun without it (once). 0 disables rejection.
  double outlier_factor = 3.0;
  /// Views needed after rejection (Zhang needs >= 3 for a full camera matrix).
  int min_images = 4;
  /// Videos: at most this many evenly spaced frames are searched for the board.
  int video_candidates = 200;
  /// Videos: coverage raster (grid x grid cells) used when picking frames.
  int coverage_grid = 4;
  /// Name of the camera in the output rig.
  std::string camera_name = "camera";

  /// Throws OptionsError naming the option that is out of range.
  void Check() const;
};

struct ViewError {
  std::string source;
  double rms_px = 0;      ///< RMS reprojection error of this view's corners
  bool rejected = false;  ///< rejected as an outlier (not in the final calibration)
};

struct IntrinsicsResult {
  Intrinsics intrinsics;
  double rms_px = 0;                  ///< RMS over all corners of the views used
  std::vector<ViewError> views;       ///< every view that went into the first calibration
  std::vector<std::string> no_board;  ///< inputs in which the board was not found
  BoardGeometry board;
  int views_used() const;
};

/// The core: calibrates from detected views of `image_size` images. Throws InputError
/// (source = `source`) when there are too few views.
IntrinsicsResult CalibrateFromViews(const std::vector<BoardView>& views, cv::Size image_size,
                                    const IntrinsicsOptions& options, const std::string& source);

/// Files named by `input`: a folder (every .jpg/.jpeg/.png/.bmp/.tif/.tiff/.pgm/.ppm in
/// it, sorted) or a glob pattern. Throws InputError when it names nothing.
std::vector<std::string> ListImages(const std::string& input);
/// True when `input` names a video file (by extension: .avi .mkv .mp4 .mov .dv .mjpeg .webm).
bool IsVideoPath(const std::string& input);

/// The whole stage on a folder/glob of images or a video. Throws InputError on missing or
/// unreadable input, images of different sizes, or too few views with a board.
IntrinsicsResult CalibrateIntrinsics(const std::string& input, const IntrinsicsOptions& options);

/// OpenCV YAML (cv::FileStorage reads it): camera_matrix, distortion_coefficients (k1 k2
/// p1 p2 k3), image_width/height, avg_reprojection_error, per-view errors and the
/// rejected views, plus a one-camera rig (rig_format_version, cameras: [...] with an
/// identity pose) so the file is also a rig file for common/camera.h's ReadRigFile.
std::string IntrinsicsToYaml(const IntrinsicsResult& result, const std::string& camera_name);
/// Writes IntrinsicsToYaml atomically; throws InputError naming `path` on failure.
void WriteIntrinsicsFile(const IntrinsicsResult& result, const std::string& camera_name,
                         const std::string& path);

}  // namespace swimcap::processing::calib
