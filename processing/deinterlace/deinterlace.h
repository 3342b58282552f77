// Interlaced video to fields (DESIGN.md, Processor step 2).
//
// Bob: every field becomes a full-height picture at 50 fields/s through libavfilter's
// yadif or bwdif with mode=send_field (graph buffer -> yadif|bwdif -> buffersink). The
// field order comes from the stream (DV PAL: bottom field first) and is set on every frame
// pushed, so the filter's parity=auto follows it.
//
// Field-native: each field kept at half height (frame rows 2r + offset, offset 1 for the
// bottom field) and processed with its own projection, CameraModel::ForField, so later
// stages use the true geometry of each field instead of an interpolated picture.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/camera.h"
#include "common/camera.h"

namespace swimcap::processing::deinterlace {

enum class Filter : std::uint8_t { kYadif, kBwdif };
const char* FilterName(Filter filter);
/// "yadif" or "bwdif"; throws OptionsError.
Filter ParseFilter(const std::string& name);

/// Bobs 8-bit grayscale or BGR frames (CV_8UC1 / CV_8UC3) of one size and field order.
/// Push() a frame, collect the fields it releases (the filters look one frame ahead), then
/// Flush() at the end: every frame in gives exactly two fields out, in time order.
class Bobber {
 public:
  /// Throws std::invalid_argument for a progressive/unknown order or an unsupported type,
  /// std::runtime_error when libavfilter refuses the graph.
  Bobber(Filter filter, int width, int height, int type, capture::FieldOrder order);
  ~Bobber();
  Bobber(const Bobber&) = delete;
  Bobber& operator=(const Bobber&) = delete;

  std::vector<cv::Mat> Push(const cv::Mat& frame);
  std::vector<cv::Mat> Flush();

 private:
  struct Graph;
  std::vector<cv::Mat> Drain();
  std::unique_ptr<Graph> graph_;
  int width_, height_, type_;
  capture::FieldOrder order_;
  std::int64_t pts_ = 0;
};

/// The field's rows (2r + offset) of a frame, half height (odd heights: top gets the extra
/// row, as CameraModel::ForField says).
cv::Mat ExtractField(const cv::Mat& frame, Field field);
/// The two fields of a frame in time order for `order` (bottom first for PAL DV).
std::pair<Field, Field> FieldsInTimeOrder(capture::FieldOrder order);

/// Field order of the first video stream of a media file as libavformat/libavcodec see it
/// (decodes the first frame: DV carries it per frame). kUnknown if the stream says nothing;
/// throws std::runtime_error naming the file when it cannot be read.
capture::FieldOrder ProbeFieldOrder(const std::string& path);

/// Peak signal-to-noise ratio of two 8-bit pictures of one size and type (dB; 99 if equal).
double Psnr(const cv::Mat& a, const cv::Mat& b);

}  // namespace swimcap::processing::deinterlace
