// <camera>.frames.csv: the per-frame sidecar of a recording (docs/file-formats.md).
//
// One line per frame the camera delivered or lost during the take, in delivery order:
//   index,status,count,segment,sequence,device_ns,host_ns,session_ns,uncertainty_ns,flags
// Times are int64 nanoseconds on the clock the column names (device / host CLOCK_MONOTONIC /
// session); an empty field means "unknown" (kInvalidTimeNs). `index` is the frame's position
// in the media files (continuous across split segments), -1 for frames not in the media.
// A line is appended only after the media data it describes has been handed to the kernel,
// so after a crash every "written" line has its frame in the media file.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace swimcap::capture::recording {

enum class FrameStatus : std::uint8_t {
  kWritten,         ///< in the media file at `index`
  kDamaged,         ///< in the media file at `index`, but the camera flagged it incomplete
  kDroppedDevice,   ///< never reached us: a gap in the device sequence (`count` frames)
  kDroppedQueueFull,///< arrived, discarded because the writer queue was full
};
const char* FrameStatusName(FrameStatus status);
Result<FrameStatus> ParseFrameStatus(std::string_view name);
/// True for statuses whose frame is in the media file.
inline bool InMedia(FrameStatus s) { return s == FrameStatus::kWritten || s == FrameStatus::kDamaged; }

struct FrameRecord {
  std::int64_t index = -1;      ///< media frame index, -1 if not in the media
  FrameStatus status = FrameStatus::kWritten;
  std::uint32_t count = 1;      ///< frames this line stands for (>1 only for device gaps)
  std::uint32_t segment = 0;    ///< split file number (0 without splitting)
  std::uint64_t sequence = 0;   ///< device sequence (first of the run for device gaps)
  std::int64_t device_ns = 0;   ///< camera clock; kInvalidTimeNs if unknown
  std::int64_t host_ns = 0;     ///< host CLOCK_MONOTONIC; kInvalidTimeNs if unknown
  std::int64_t session_ns = 0;  ///< session timebase; kInvalidTimeNs if unknown
  std::int64_t uncertainty_ns = 0;  ///< +- bound of session_ns; kInvalidTimeNs if unknown
  std::uint32_t flags = 0;      ///< capture::FrameFlag bits as delivered by the backend
  bool operator==(const FrameRecord&) const = default;
};

/// The header line (without newline).
const char* FramesCsvHeader();
/// One line with its trailing '\n'.
std::string FormatFrameRecord(const FrameRecord& record);

struct FramesCsv {
  std::vector<FrameRecord> records;
  /// The file ended inside a line (crash or disk full while appending): that partial
  /// line is not in `records`.
  bool truncated_tail = false;
};

/// Parses a whole frames.csv. `source` names the file in errors, which read
/// "<source>:<line>:<column>: <what>".
Result<FramesCsv> ParseFramesCsv(std::string_view text, const std::string& source);
Result<FramesCsv> ReadFramesCsv(const std::string& path);

}  // namespace swimcap::capture::recording
