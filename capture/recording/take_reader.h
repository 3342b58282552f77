// Reading a recorded take (the processor's entry point into recordings).
//
//   auto take = TakeReader::Open("/data/takes/t1/node1");        // manifest.json + checks
//   auto cam = take->OpenCamera("cam0", DecodeTo::kGray);         // frames.csv + media files
//   DecodedFrame f;
//   while (*cam->Next(f)) Use(f.record.session_ns, f.data);      // frames in media order
//
// frames.csv is the record of what was kept: every "written"/"damaged" line is one frame
// of the media files in order (segment by segment); dropped lines have no picture. After a
// crash the media may hold a few frames more than frames.csv (the last uncommitted
// interval); those are not returned. A media file with fewer frames than frames.csv
// claims is an error naming the file and the csv line.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/camera.h"
#include "capture/recording/sidecar/frames_csv.h"
#include "capture/recording/sidecar/manifest.h"
#include "common/result.h"

namespace swimcap::capture::recording {

enum class DecodeTo : std::uint8_t {
  kGray,     ///< one 8-bit luma plane (width x height)
  kYuv420p,  ///< Y, U, V planes, chroma (width+1)/2 x (height+1)/2
};

struct DecodedFrame {
  FrameRecord record;      ///< the frames.csv line of this frame (times in ns)
  std::int64_t pts_us = 0; ///< media PTS: session time in microseconds (ms resolution in Matroska, frame count in .dv)
  int width = 0;
  int height = 0;
  PixelFormat format = PixelFormat::kMono8;  ///< kMono8 or kYuv420p, as asked
  std::vector<std::uint8_t> data;            ///< tightly packed planes
};

class CameraReader {
 public:
  virtual ~CameraReader() = default;
  /// Every frames.csv line, drops included.
  virtual const FramesCsv& frames() const = 0;
  /// Next frame in media order; false at the end.
  virtual Result<bool> Next(DecodedFrame& frame) = 0;
};

class TakeReader {
 public:
  /// `folder` holds manifest.json (a take's node folder: <output_root>/<take>/<node>).
  static Result<TakeReader> Open(const std::string& folder);

  const Manifest& manifest() const { return manifest_; }
  const std::string& folder() const { return folder_; }
  std::vector<std::string> cameras() const;
  Result<FramesCsv> ReadFrames(const std::string& camera) const;
  Result<std::unique_ptr<CameraReader>> OpenCamera(const std::string& camera, DecodeTo to) const;

 private:
  std::string folder_;
  Manifest manifest_;
};

/// Counts the video frames of one media file with libavformat (demux only, no decode):
/// what an independent reader sees, e.g. after a crash. kIo if it cannot be opened.
Result<std::int64_t> CountMediaFrames(const std::string& path);

}  // namespace swimcap::capture::recording
