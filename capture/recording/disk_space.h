// Disk space: the expected data rate of a camera and the check made before a take.
#pragma once

#include <cstdint>
#include <string>

#include "capture/camera.h"
#include "capture/recording/media_writer.h"
#include "common/result.h"

namespace swimcap::capture::recording {

/// A deliberately pessimistic estimate of media bytes per second (FFV1 at 80% of raw,
/// MJPEG at 1/5 of 4:2:2, DV at its fixed 144000/120000-byte frames) plus frames.csv.
std::uint64_t EstimateBytesPerSecond(const Format& format, VideoCodec codec);

/// Free bytes for unprivileged writers on the file system holding `path`.
Result<std::uint64_t> FreeBytes(const std::string& path);

/// kNoSpace unless `path` has room for `bytes_per_second` x `seconds` plus `reserve_bytes`.
Status CheckDiskSpace(const std::string& path, std::uint64_t bytes_per_second, double seconds,
                      std::uint64_t reserve_bytes);

}  // namespace swimcap::capture::recording
