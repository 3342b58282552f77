// One recorded camera as 8-bit BGR pictures in media order: the manifest's media files
// (split segments in order) read by OpenCV's FFmpeg backend, each picture paired with its
// frames.csv line (written/damaged lines, media index). A media file with fewer pictures
// than frames.csv claims is an error naming the file and the frame.
//
// (capture/recording's TakeReader is not used: its decoder drains a frame-threaded decoder
// on EAGAIN and then fails every later packet with "End of file" -- seen on PAL DV.)
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <opencv2/videoio.hpp>

#include "capture/camera.h"
#include "capture/recording/sidecar/frames_csv.h"

namespace swimcap::processing::pipeline {

/// Bobs 8-bit BGR frames as three single-channel processing/deinterlace Bobbers, one per
/// channel. (The Bobber's own CV_8UC3 path hands BGR24 to yadif/bwdif, which take planar
/// formats only: libavfilter converts to planar RGB and the sink's planar output was read
/// back as packed BGR -- three grey copies side by side. Grey planes go through untouched.)
class ColourBobber {
 public:
  ColourBobber(const std::string& filter, int width, int height, capture::FieldOrder order);
  ~ColourBobber();
  std::vector<cv::Mat> Push(const cv::Mat& bgr);
  std::vector<cv::Mat> Flush();

 private:
  std::vector<cv::Mat> Merge(std::vector<cv::Mat> planes[3]);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class FrameDecoder {
 public:
  /// Throws InputError naming the node folder / camera when it cannot be opened.
  FrameDecoder(const std::string& node_dir, const std::string& camera);
  /// Next frame; false at the end. `index` = the frames.csv media index. Throws InputError.
  bool Next(cv::Mat& bgr, std::int64_t& index);
  capture::FieldOrder field_order() const { return order_; }
  bool interlaced() const {
    return order_ == capture::FieldOrder::kBottomFirst || order_ == capture::FieldOrder::kTopFirst;
  }
  /// Frames with a picture (written or damaged lines of frames.csv).
  std::int64_t frames() const { return frames_; }

 private:
  bool OpenSegment(std::uint32_t segment);

  std::string where_;
  std::vector<std::string> files_;
  std::vector<capture::recording::FrameRecord> records_;  ///< lines with a picture
  std::size_t next_ = 0;
  std::uint32_t segment_ = 0;
  bool open_ = false;
  cv::VideoCapture capture_;
  capture::FieldOrder order_ = capture::FieldOrder::kProgressive;
  std::int64_t frames_ = 0;
};

}  // namespace swimcap::processing::pipeline
