// Silhouettes of one camera: a background model learned from an empty-pool (or empty-lab)
// sequence, then frozen, applied to every frame of the take.
//
// Base model: the per-pixel Gaussian mixture of OpenCV's cv::BackgroundSubtractorMOG2
// (Zivkovic 2004/2006, same rules and defaults; gaussian_mixture.h), learned on the empty
// sequence and then frozen: applying it is a direct per-pixel test (OpenCV's apply() with
// learning rate 0 costs as much as learning), shadow detection off (a shadow is background
// for us). On top of it, per camera mode:
//   lateral  MOG2 foreground minus "foam": a pixel whose colour lies on the segment between
//            its learned background colour and the (sampled) foam colour, within
//            foam_tolerance levels, is translucent foam over background -> background.
//   bottom   lateral rules plus the brightness rule: cameras looking up see the swimmer
//            darker than the lit surface, so pixels with luma >= bottom_brightness are
//            background.
//   ir       grayscale plain difference: |luma - learned mean luma| > ir_threshold.
// Then morphological closing (elliptical, closing_radius), removal of connected blobs
// smaller than min_blob_area pixels (sensor noise and ripple sparkle), and (colour modes)
// rim refinement to the 50 % coverage edge (see RefineEdges).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "processing/segment/gaussian_mixture.h"

namespace swimcap::processing::segment {

enum class CameraMode : std::uint8_t { kLateral, kBottom, kIr };
const char* CameraModeName(CameraMode mode);
/// "lateral", "bottom", "ir"; throws OptionsError otherwise.
CameraMode ParseCameraMode(const std::string& name);
/// The mode a rig camera name implies: names containing "bottom" -> bottom, "ir" as a
/// word part ("ir", "ir-3", "lab-ir2") -> ir, everything else -> lateral.
CameraMode ModeFromCameraName(const std::string& camera_name);

struct SegmentOptions {
  CameraMode mode = CameraMode::kLateral;
  /// MOG2 history (frames) while learning; learning rate is 1/min(frames seen, history).
  int history = 500;
  /// MOG2 squared Mahalanobis distance threshold for "matches a background Gaussian".
  /// OpenCV's default is 16; 25 keeps ripple and caustic flicker out of the foreground.
  double var_threshold = 25.0;
  /// Gaussians per pixel (MOG2 nmixtures; OpenCV default 5).
  int mixtures = 5;
  /// Foam component (lateral and bottom): colour in 8-bit RGB and the largest distance in
  /// levels from the background-to-foam segment still counted as foam. Off when <= 0.
  cv::Vec3d foam_rgb{235.0, 242.0, 245.0};
  double foam_tolerance = 14.0;
  /// Bottom mode: luma (BT.601, 0..255) at or above which a pixel is background.
  double bottom_brightness = 150.0;
  /// IR mode: absolute luma difference (levels) from the learned mean that is foreground.
  double ir_threshold = 25.0;
  /// Closing radius in pixels (0 disables closing).
  int closing_radius = 2;
  /// Foreground blobs smaller than this many pixels are dropped (0 keeps all).
  int min_blob_area = 30;
  /// Rim refinement (lateral, bottom): keep a silhouette rim pixel only if its colour is
  /// at least half way from its background colour to the silhouette interior next to it.
  bool edge_refine = true;

  /// Throws OptionsError naming the option when a value is out of range.
  void Check() const;
};

/// One camera's segmenter: Learn() on every empty frame, Freeze(), then Apply() per frame.
/// Frames are 8-bit BGR (CV_8UC3, OpenCV order) or, for ir, CV_8UC1 or CV_8UC3. All
/// frames must have the size of the first learned frame. Not thread-safe (one per camera).
class Segmenter {
 public:
  explicit Segmenter(const SegmentOptions& options);
  ~Segmenter();
  Segmenter(const Segmenter&) = delete;
  Segmenter& operator=(const Segmenter&) = delete;

  /// Adds one empty-scene frame to the model. Throws std::invalid_argument after Freeze()
  /// or for a frame of the wrong type or size.
  void Learn(const cv::Mat& frame);
  /// Ends learning. Throws std::invalid_argument when nothing was learned.
  void Freeze();
  bool frozen() const { return frozen_; }
  int frames_learned() const { return frames_learned_; }

  /// 0/255 silhouette (CV_8UC1) of `frame` against the frozen model.
  cv::Mat Apply(const cv::Mat& frame);
  /// The learned background (BGR, or grayscale for ir) after Freeze().
  const cv::Mat& background() const { return background_; }

 private:
  void CheckFrame(const cv::Mat& frame) const;
  void FlushLearning();
  void RefineEdges(const cv::Mat& frame, cv::Mat& mask) const;

  static constexpr std::size_t kLearnBatch = 16;  // learned frames per UpdateMany

  SegmentOptions options_;
  std::unique_ptr<PixelMixtures> mixtures_;  // colour modes
  std::vector<cv::Mat> pending_;             // learned frames not yet in mixtures_
  std::vector<float> pending_rates_;
  cv::Mat mean_sum_;     // CV_64FC1 sum of learned luma (ir mode)
  cv::Mat background_;   // frozen background picture
  cv::Size size_;
  int frames_learned_ = 0;
  bool frozen_ = false;
  cv::Mat closing_kernel_;
};

/// Intersection over union of two 0/non-0 masks of the same size (1 when both are empty).
double MaskIoU(const cv::Mat& a, const cv::Mat& b);

}  // namespace swimcap::processing::segment
