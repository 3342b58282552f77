// Per-camera counts of a take as they reach the disk, for StatusReport.cameras.
//
// The recorder (capture/recording) appends a line to <camera>.frames.csv only after the
// media data it describes was committed (media fdatasync first), so counting the committed
// lines by status gives exactly what is safely on disk: frames written (damaged included),
// device gaps, frames dropped because the writer queue was full. FramesCsvTail reads only
// the bytes appended since its last Poll() and only whole lines, so it is cheap at 1 Hz and
// never counts a line the writer is still appending.
#pragma once

#include <cstdint>
#include <string>

#include "common/result.h"

namespace swimcap::session {

struct CommittedCounts {
  std::uint64_t written = 0;      ///< frames in the media files, damaged included
  std::uint64_t damaged = 0;      ///< of those, flagged incomplete by the camera
  std::uint64_t device_gap = 0;   ///< frames missing in the device sequence
  std::uint64_t queue_full = 0;   ///< frames discarded because the writer queue was full
  std::uint64_t lines = 0;        ///< frame lines read (header excluded)

  /// Frame lines that stand for a frame the recorder received (written, damaged, queue-full).
  std::uint64_t received() const { return written + queue_full; }
  CommittedCounts& operator+=(const CommittedCounts& o);
};

class FramesCsvTail {
 public:
  explicit FramesCsvTail(std::string path) : path_(std::move(path)) {}

  /// Reads the whole lines appended since the last call. A file that does not exist yet
  /// counts nothing (OK); a line that does not parse is an error naming file and line.
  Status Poll();
  const CommittedCounts& counts() const { return counts_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::uint64_t offset_ = 0;   ///< bytes consumed (whole lines only)
  std::uint64_t line_no_ = 0;  ///< lines consumed, header included
  CommittedCounts counts_;
};

}  // namespace swimcap::session
