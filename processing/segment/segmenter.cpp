#include "processing/segment/segmenter.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "processing/io/input_error.h"

namespace swimcap::processing::segment {

const char* CameraModeName(CameraMode mode) {
  switch (mode) {
    case CameraMode::kLateral: return "lateral";
    case CameraMode::kBottom: return "bottom";
    case CameraMode::kIr: return "ir";
  }
  return "?";
}

CameraMode ParseCameraMode(const std::string& name) {
  if (name == "lateral") return CameraMode::kLateral;
  if (name == "bottom") return CameraMode::kBottom;
  if (name == "ir") return CameraMode::kIr;
  throw OptionsError("mode", fmt::format("expected lateral, bottom or ir, got '{}'", name));
}

CameraMode ModeFromCameraName(const std::string& camera_name) {
  std::string lower(camera_name);
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  if (lower.find("bottom") != std::string::npos) return CameraMode::kBottom;
  // "ir" as a name part: delimited by the start/end or a non-letter ("ir-2", "lab_ir3").
  for (std::size_t pos = lower.find("ir"); pos != std::string::npos; pos = lower.find("ir", pos + 1)) {
    const bool left = pos == 0 || !std::isalpha(static_cast<unsigned char>(lower[pos - 1]));
    const bool right = pos + 2 >= lower.size() || !std::isalpha(static_cast<unsigned char>(lower[pos + 2]));
    if (left && right) return CameraMode::kIr;
  }
  return CameraMode::kLateral;
}

void SegmentOptions::Check() const {
  if (history < 1) throw OptionsError("history", fmt::format("must be >= 1, got {}", history));
  if (!(var_threshold > 0) || !std::isfinite(var_threshold))
    throw OptionsError("var-threshold", fmt::format("must be > 0, got {}", var_threshold));
  if (mixtures < 1 || mixtures > 16) throw OptionsError("mixtures", fmt::format("must be in [1, 16], got {}", mixtures));
  for (int i = 0; i < 3; ++i)
    if (!(foam_rgb[i] >= 0 && foam_rgb[i] <= 255))
      throw OptionsError("foam-rgb", fmt::format("each channel must be in [0, 255], got {}", foam_rgb[i]));
  if (!std::isfinite(foam_tolerance)) throw OptionsError("foam-tolerance", "must be finite");
  if (!(bottom_brightness >= 0 && bottom_brightness <= 256))
    throw OptionsError("bottom-brightness", fmt::format("must be in [0, 256], got {}", bottom_brightness));
  if (!(ir_threshold > 0 && ir_threshold < 256))
    throw OptionsError("ir-threshold", fmt::format("must be in (0, 256), got {}", ir_threshold));
  if (closing_radius < 0 || closing_radius > 50)
    throw OptionsError("closing-radius", fmt::format("must be in [0, 50], got {}", closing_radius));
  if (min_blob_area < 0) throw OptionsError("min-blob-area", fmt::format("must be >= 0, got {}", min_blob_area));
}

Segmenter::Segmenter(const SegmentOptions& options) : options_(options) {
  options_.Check();
  if (options_.mode != CameraMode::kIr) {
    MixtureParams p;
    p.max_modes = options_.mixtures;
    p.var_threshold = static_cast<float>(options_.var_threshold);
    mixtures_ = std::make_unique<PixelMixtures>(p);
  }
  if (options_.closing_radius > 0) {
    const int d = 2 * options_.closing_radius + 1;
    closing_kernel_ = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(d, d));
  }
}

Segmenter::~Segmenter() = default;

void Segmenter::CheckFrame(const cv::Mat& frame) const {
  if (frame.empty()) throw std::invalid_argument("segment: empty frame");
  if (frame.depth() != CV_8U) throw std::invalid_argument("segment: frames must be 8-bit");
  if (options_.mode == CameraMode::kIr) {
    if (frame.channels() != 1 && frame.channels() != 3)
      throw std::invalid_argument("segment: ir frames must be grayscale or BGR");
  } else if (frame.channels() != 3) {
    throw std::invalid_argument(fmt::format("segment: {} frames must be 3-channel BGR, got {} channels",
                                            CameraModeName(options_.mode), frame.channels()));
  }
  if (frames_learned_ > 0 && frame.size() != size_)
    throw std::invalid_argument(fmt::format("segment: frame is {}x{}, the model was learned at {}x{}", frame.cols,
                                            frame.rows, size_.width, size_.height));
}

namespace {
cv::Mat Luma(const cv::Mat& frame) {
  if (frame.channels() == 1) return frame;
  cv::Mat gray;
  cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
  return gray;
}
}  // namespace

void Segmenter::Learn(const cv::Mat& frame) {
  if (frozen_) throw std::invalid_argument("segment: Learn() after Freeze()");
  CheckFrame(frame);
  if (frames_learned_ == 0) size_ = frame.size();
  ++frames_learned_;
  if (mixtures_) {
    // 1/n for the first `history` frames: every learned frame weighs the same.
    const double rate = 1.0 / std::min(frames_learned_, options_.history);
    // Learned kLearnBatch frames at a time (PixelMixtures::UpdateMany: the same model).
    pending_.push_back(frame.clone());
    pending_rates_.push_back(static_cast<float>(rate));
    if (pending_.size() >= kLearnBatch) FlushLearning();
  } else {
    if (mean_sum_.empty()) mean_sum_ = cv::Mat::zeros(size_, CV_64FC1);
    cv::accumulate(Luma(frame), mean_sum_);
  }
}

void Segmenter::FlushLearning() {
  if (pending_.empty()) return;
  mixtures_->UpdateMany(pending_, pending_rates_);
  pending_.clear();
  pending_rates_.clear();
}

void Segmenter::Freeze() {
  if (frames_learned_ == 0) throw std::invalid_argument("segment: Freeze() with no learned frame");
  if (mixtures_) {
    FlushLearning();
    mixtures_->Freeze();
    background_ = mixtures_->BackgroundImage();
  } else {
    mean_sum_.convertTo(background_, CV_8UC1, 1.0 / frames_learned_);
  }
  frozen_ = true;
}

cv::Mat Segmenter::Apply(const cv::Mat& frame) {
  if (!frozen_) throw std::invalid_argument("segment: Apply() before Freeze()");
  CheckFrame(frame);
  cv::Mat mask;
  if (options_.mode == CameraMode::kIr) {
    cv::Mat diff;
    cv::absdiff(Luma(frame), background_, diff);
    cv::threshold(diff, mask, options_.ir_threshold, 255, cv::THRESH_BINARY);
  } else {
    mixtures_->Classify(frame, mask);
    const bool foam = options_.foam_tolerance > 0;
    const bool bright = options_.mode == CameraMode::kBottom;
    if (foam || bright) {
      const float foam_b = static_cast<float>(options_.foam_rgb[2]), foam_g = static_cast<float>(options_.foam_rgb[1]),
                  foam_r = static_cast<float>(options_.foam_rgb[0]);
      const float tol2 = static_cast<float>(options_.foam_tolerance * options_.foam_tolerance);
      const float luma_limit = static_cast<float>(options_.bottom_brightness);
      for (int r = 0; r < frame.rows; ++r) {
        std::uint8_t* m = mask.ptr<std::uint8_t>(r);
        const std::uint8_t* px = frame.ptr<std::uint8_t>(r);
        const std::uint8_t* bg = background_.ptr<std::uint8_t>(r);
        for (int c = 0; c < frame.cols; ++c) {
          if (m[c] == 0) continue;
          const float p0 = px[3 * c], p1 = px[3 * c + 1], p2 = px[3 * c + 2];
          if (bright && 0.114f * p0 + 0.587f * p1 + 0.299f * p2 >= luma_limit) {
            m[c] = 0;
            continue;
          }
          if (!foam) continue;
          // Translucent foam: p = (1 - a) * bg + a * foam. Project onto that segment.
          const float b0 = bg[3 * c], b1 = bg[3 * c + 1], b2 = bg[3 * c + 2];
          const float a0 = foam_b - b0, a1 = foam_g - b1, a2 = foam_r - b2;
          const float len2 = a0 * a0 + a1 * a1 + a2 * a2;
          if (len2 < 1) continue;
          const float a = std::clamp(((p0 - b0) * a0 + (p1 - b1) * a1 + (p2 - b2) * a2) / len2, 0.f, 1.f);
          const float o0 = p0 - b0 - a * a0, o1 = p1 - b1 - a * a1, o2 = p2 - b2 - a * a2;
          if (o0 * o0 + o1 * o1 + o2 * o2 <= tol2) m[c] = 0;
        }
      }
    }
  }
  if (!closing_kernel_.empty()) cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, closing_kernel_);
  if (options_.min_blob_area > 0) {
    // Labels only (no per-blob statistics, no centroids), areas counted over the
    // foreground, then small blobs cleared: cheaper than connectedComponentsWithStats.
    cv::Mat labels;
    const int n = cv::connectedComponents(mask, labels, 8, CV_32S);
    if (n > 1) {
      std::vector<int> area(static_cast<std::size_t>(n), 0);
      for (int r = 0; r < mask.rows; ++r) {
        const std::uint8_t* m = mask.ptr<std::uint8_t>(r);
        const int* l = labels.ptr<int>(r);
        for (int c = 0; c < mask.cols; ++c)
          if (m[c]) ++area[static_cast<std::size_t>(l[c])];
      }
      bool any_small = false;
      for (int i = 1; i < n; ++i) any_small |= area[static_cast<std::size_t>(i)] < options_.min_blob_area;
      if (any_small)
        for (int r = 0; r < mask.rows; ++r) {
          std::uint8_t* m = mask.ptr<std::uint8_t>(r);
          const int* l = labels.ptr<int>(r);
          for (int c = 0; c < mask.cols; ++c)
            if (m[c] && area[static_cast<std::size_t>(l[c])] < options_.min_blob_area) m[c] = 0;
        }
    }
  }
  if (options_.edge_refine && options_.mode != CameraMode::kIr) RefineEdges(frame, mask);
  return mask;
}

void Segmenter::RefineEdges(const cv::Mat& frame, cv::Mat& mask) const {
  // Pixels on the silhouette's rim are mixtures of body and background. Keep a rim pixel
  // only if it is at least half body: its colour projected on the line from its learned
  // background colour to the mean colour of the silhouette interior next to it
  // (eroded mask, 5x5 window) lies past the middle. This is the 50 % coverage rule the
  // hull's centre test assumes.
  cv::Mat interior;
  cv::erode(mask, interior, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  cv::Mat out = mask.clone();
  const int rows = frame.rows, cols = frame.cols;
  for (int r = 0; r < rows; ++r) {
    const std::uint8_t* m = mask.ptr<std::uint8_t>(r);
    const std::uint8_t* in = interior.ptr<std::uint8_t>(r);
    std::uint8_t* o = out.ptr<std::uint8_t>(r);
    for (int c = 0; c < cols; ++c) {
      if (m[c] == 0 || in[c] != 0) continue;
      cv::Vec3d q(0, 0, 0);
      int n = 0;
      for (int dr = -2; dr <= 2; ++dr) {
        const int rr = r + dr;
        if (rr < 0 || rr >= rows) continue;
        const std::uint8_t* inr = interior.ptr<std::uint8_t>(rr);
        const cv::Vec3b* fr = frame.ptr<cv::Vec3b>(rr);
        for (int dc = -2; dc <= 2; ++dc) {
          const int cc = c + dc;
          if (cc < 0 || cc >= cols || inr[cc] == 0) continue;
          q += cv::Vec3d(fr[cc][0], fr[cc][1], fr[cc][2]);
          ++n;
        }
      }
      if (n == 0) continue;  // a thin part: nothing to compare with, keep it
      q *= 1.0 / n;
      const cv::Vec3b& pb = frame.at<cv::Vec3b>(r, c);
      const cv::Vec3b& bb = background_.at<cv::Vec3b>(r, c);
      const cv::Vec3d p(pb[0], pb[1], pb[2]), b(bb[0], bb[1], bb[2]);
      const cv::Vec3d axis = q - b;
      const double len2 = axis.dot(axis);
      if (len2 < 100) continue;  // interior looks like the background: no evidence either way
      if ((p - b).dot(axis) / len2 < 0.5) o[c] = 0;
    }
  }
  mask = out;
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != CV_8UC1 || b.type() != CV_8UC1)
    throw std::invalid_argument("MaskIoU: masks must be CV_8UC1 of the same size");
  cv::Mat ia, ib;
  cv::compare(a, 0, ia, cv::CMP_NE);
  cv::compare(b, 0, ib, cv::CMP_NE);
  cv::Mat inter, uni;
  cv::bitwise_and(ia, ib, inter);
  cv::bitwise_or(ia, ib, uni);
  const double u = cv::countNonZero(uni);
  return u == 0 ? 1.0 : cv::countNonZero(inter) / u;
}

}  // namespace swimcap::processing::segment
