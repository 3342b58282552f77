// One camera's pictures in media order, as 8-bit BGR, from whatever the stages are given:
//   - a recorded take: a node folder (manifest.json) and a camera name: the manifest's media
//     files in segment order, the n-th picture paired with the n-th frames.csv line that has
//     a picture (as capture/recording TakeReader pairs them); the index is the frames.csv
//     media index, the field order is the manifest's, each frame carries its frames.csv
//     line (session time etc.);
//   - a video file FFmpeg reads (through OpenCV's FFmpeg backend): index = position, field
//     order from the stream (ProbeFieldOrder);
//   - a folder of images (png/jpg/bmp/tif, sorted by name): index = position, progressive.
// Bad input throws InputError naming the folder/file and camera.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/camera.h"
#include "capture/recording/sidecar/frames_csv.h"

namespace cv {
class VideoCapture;
}

namespace swimcap::processing::deinterlace {

struct MediaFrame {
  std::int64_t index = 0;                    ///< media index (frames.csv) or position
  capture::recording::FrameRecord record;    ///< the frames.csv line (takes only)
  cv::Mat bgr;                               ///< CV_8UC3
};

class MediaSource {
 public:
  /// `path`: node folder, video file or image folder; `camera`: the camera of a node folder
  /// (ignored otherwise). `order`: kUnknown = from the manifest / stream.
  MediaSource(const std::string& path, const std::string& camera,
              capture::FieldOrder order = capture::FieldOrder::kUnknown);
  ~MediaSource();
  MediaSource(const MediaSource&) = delete;
  MediaSource& operator=(const MediaSource&) = delete;

  /// True if `path` is a recorded take's node folder (holds manifest.json).
  static bool IsNodeFolder(const std::string& path);

  /// Next picture; false at the end. Throws InputError on a decoding failure.
  bool Next(MediaFrame& frame);
  /// Pictures in the source (frames.csv lines with a picture, images, or the container's
  /// frame count; -1 if unknown).
  std::int64_t count() const { return count_; }
  capture::FieldOrder field_order() const { return order_; }
  bool interlaced() const {
    return order_ == capture::FieldOrder::kBottomFirst || order_ == capture::FieldOrder::kTopFirst;
  }
  bool from_take() const { return take_ != nullptr; }
  /// Frame period of the source (manifest rate; 40 ms for files and images).
  std::int64_t frame_period_ns() const { return frame_period_ns_; }
  /// "<path>: camera <name>" or "<path>", for messages.
  const std::string& where() const { return where_; }

 private:
  struct Take;
  std::string where_;
  std::unique_ptr<Take> take_;
  std::unique_ptr<cv::VideoCapture> video_;
  std::vector<std::string> images_;
  std::size_t next_image_ = 0;
  std::int64_t position_ = 0;
  std::int64_t count_ = -1;
  std::int64_t frame_period_ns_ = 40000000;
  capture::FieldOrder order_ = capture::FieldOrder::kProgressive;
};

}  // namespace swimcap::processing::deinterlace
