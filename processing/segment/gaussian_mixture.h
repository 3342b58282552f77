// Per-pixel adaptive Gaussian mixtures (Z. Zivkovic, "Improved adaptive Gaussian mixture
// model for background subtraction", ICPR 2004; Z. Zivkovic and F. van der Heijden,
// "Efficient adaptive density estimation per image pixel for the task of background
// subtraction", Pattern Recognition Letters 27(7), 2006): the model OpenCV's
// cv::BackgroundSubtractorMOG2 implements, with its parameters and defaults, for 8-bit
// 3-channel frames.
//
// Why our own: the segmenter learns the model on an empty scene and then freezes it. OpenCV
// has no frozen mode; apply() with learning rate 0 still runs the whole update per pixel
// (and adds zero-weight modes for every unmatched pixel), which made the frozen
// segmentation as slow as learning. Freeze() here turns each pixel's model into the few
// tests that decide it (the modes that can be background, in order) and Classify() runs
// only those. Learning follows the same rules as OpenCV's, so the masks agree with
// cv::BackgroundSubtractorMOG2 applied with learning rate 0 (tested: >= 99.9 % of pixels).
//
// Per pixel, modes sorted by weight; for a frame x with learning rate a:
//   every mode: w <- (1 - a) w - a cT (cT = complexity reduction prior, 0.05)
//   the first mode with |x - mu|^2 < Tg var (in weight order) is updated:
//     w += a, k = a / w, mu += k (x - mu), var += k (|x - mu_old|^2 - var), var in [min, max]
//   x is background iff a mode tried before (or at) that one, whose preceding weights sum
//   to less than TB (background ratio), has |x - mu|^2 < Tb var (Tb = var_threshold);
//   modes with w < a cT are dropped, weights renormalized; no mode fitted: a new one
//   (weight a, or 1 if alone; mean x, var var_init) replaces the weakest when all are used.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace swimcap::processing::segment {

struct MixtureParams {
  int max_modes = 5;                 ///< OpenCV nmixtures
  float var_threshold = 16.f;        ///< Tb: squared Mahalanobis distance, background test
  float var_threshold_gen = 9.f;     ///< Tg: squared distance for "fits the mode"
  float background_ratio = 0.9f;     ///< TB
  float var_init = 15.f, var_min = 4.f, var_max = 75.f;
  float complexity_reduction = 0.05f;  ///< cT
};

class PixelMixtures {
 public:
  explicit PixelMixtures(const MixtureParams& params);

  /// One learning step on an 8-bit 3-channel frame with learning rate `alpha` in (0, 1]
  /// (>= 1 restarts the model from this frame, as OpenCV does). `mask` (optional) gets the
  /// 0/255 classification made on the way. Frames must all have the first frame's size.
  void Update(const cv::Mat& frame, float alpha, cv::Mat* mask = nullptr);
  /// Update(frames[i], alphas[i]) for every frame in order, pixel by pixel (the same
  /// model, several times faster than frame by frame).
  void UpdateMany(const std::vector<cv::Mat>& frames, const std::vector<float>& alphas);
  /// Builds the frozen tests; Update() afterwards is a logic error (std::logic_error).
  void Freeze();
  bool frozen() const { return frozen_; }
  /// 0 background / 255 foreground by the frozen model (CV_8UC1 of the frame's size).
  void Classify(const cv::Mat& frame, cv::Mat& mask) const;
  /// Weighted mean of the modes up to the background ratio (OpenCV getBackgroundImage).
  cv::Mat BackgroundImage() const;
  /// Mean number of frozen tests per pixel (the modes that can be background).
  double MeanTestsPerPixel() const;

 private:
  // Checks a learning frame; restarts the model (alpha clamped to 1) on the first frame
  // or a rate >= 1.
  void Prepare(const cv::Mat& frame, float& alpha);

  MixtureParams p_;
  cv::Size size_;
  bool frozen_ = false;
  // Learning state: per pixel max_modes x {weight, variance, mean b g r}, modes used.
  std::vector<float> model_;
  std::vector<std::uint8_t> used_;
  // Frozen tests, packed in pixel order (memory traffic is the cost): {mean b g r, var} per
  // test; pixel i has tests [offset_[i], offset_[i + 1]).
  std::vector<float> tests_;
  std::vector<std::uint32_t> offset_;
};

}  // namespace swimcap::processing::segment
