// Media file writers (internal to capture/recording): raw DV (DIF frames appended
// untouched) and Matroska via libavformat (FFV1 lossless, rawvideo or MJPEG passthrough).
//
// Durability contract: Write() may keep data in memory (the current Matroska cluster);
// Flush() hands everything written so far to the kernel (ends the cluster), Sync()
// makes it durable (fdatasync). The recorder appends a frame's frames.csv line only after
// Flush() covered it, so frames.csv never claims a frame the media file lacks.
// Any error is sticky: the writer refuses further calls and keeps what is on disk.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "capture/camera.h"
#include "common/result.h"

namespace swimcap::capture::recording {

enum class VideoCodec : std::uint8_t {
  kFfv1,      ///< lossless, intra-only, multithreaded slices (default)
  kRawvideo,  ///< uncompressed passthrough
  kMjpeg,     ///< the camera's JPEG frames passed through (PixelFormat::kMjpeg only)
  kDv,        ///< raw .dv file (PixelFormat::kDv only; always used for DV)
};
const char* VideoCodecName(VideoCodec codec);
Result<VideoCodec> ParseVideoCodec(const std::string& name);

struct MediaWriterOptions {
  VideoCodec codec = VideoCodec::kFfv1;
  int ffv1_threads = 2;  ///< encoder slice threads
  int ffv1_slices = 4;   ///< slices per frame (FFV1 level 3 allows 4, 6, 9, 12, 16, 24, ...)
  /// Matroska clusters end at every Flush(); these only bound a cluster between flushes.
  int cluster_time_limit_ms = 5000;
  int cluster_size_limit_bytes = 64 << 20;
};

/// The codec actually used for a camera format: DV is always kDv, MJPEG input may only be
/// passed through, other formats take `requested` (kMjpeg/kDv for them is an error).
Result<VideoCodec> CodecFor(const Format& format, VideoCodec requested);
/// File extension including the dot: ".dv" or ".mkv".
const char* MediaExtension(VideoCodec codec);

class MediaWriter {
 public:
  virtual ~MediaWriter() = default;
  /// `pts_us`: session time in microseconds, strictly increasing.
  virtual Status Write(const Frame& frame, std::int64_t pts_us) = 0;
  virtual Status Flush() = 0;
  virtual Status Sync() = 0;
  /// Finishes the file (Matroska trailer and cues), syncs and closes it.
  virtual Status Close() = 0;
  /// Closes the descriptor without writing anything more (after an error).
  virtual void Abandon() = 0;
  virtual std::uint64_t bytes_written() const = 0;
};

/// Creates `path` (must not exist) for frames of `format`.
Result<std::unique_ptr<MediaWriter>> OpenMediaWriter(const std::string& path, const Format& format,
                                                     const MediaWriterOptions& options);

}  // namespace swimcap::capture::recording
