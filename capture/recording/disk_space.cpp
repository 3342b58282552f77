#include "capture/recording/disk_space.h"

#include <sys/statvfs.h>

#include <cerrno>
#include <cmath>
#include <cstring>

namespace swimcap::capture::recording {

std::uint64_t EstimateBytesPerSecond(const Format& format, VideoCodec codec) {
  const double fps = format.rate_den > 0 ? static_cast<double>(format.rate_num) / format.rate_den : 0;
  double frame = 0;
  switch (codec) {
    case VideoCodec::kDv: frame = format.height >= 576 ? 144000 : 120000; break;
    case VideoCodec::kRawvideo: frame = static_cast<double>(FrameBytes(format)); break;
    case VideoCodec::kFfv1: frame = 0.8 * static_cast<double>(FrameBytes(format)); break;
    case VideoCodec::kMjpeg: frame = 2.0 * format.width * format.height / 5.0; break;
  }
  constexpr double kCsvLine = 100;  // bytes per frames.csv line, generously
  return static_cast<std::uint64_t>(std::ceil((frame + kCsvLine) * fps));
}

Result<std::uint64_t> FreeBytes(const std::string& path) {
  struct statvfs vfs {};
  if (::statvfs(path.c_str(), &vfs) != 0) {
    return MakeError(ErrorCode::kIo, "{}: statvfs failed: {}", path, std::strerror(errno));
  }
  return static_cast<std::uint64_t>(vfs.f_bavail) * vfs.f_frsize;
}

Status CheckDiskSpace(const std::string& path, std::uint64_t bytes_per_second, double seconds,
                      std::uint64_t reserve_bytes) {
  SWIMCAP_ASSIGN_OR_RETURN(std::uint64_t free_bytes, FreeBytes(path));
  const double need = static_cast<double>(bytes_per_second) * seconds + static_cast<double>(reserve_bytes);
  if (static_cast<double>(free_bytes) < need) {
    return MakeError(ErrorCode::kNoSpace,
                     "{}: {:.1f} MiB free, the take needs about {:.1f} MiB ({:.1f} MiB/s for {:.0f} s "
                     "plus {} MiB reserve)",
                     path, static_cast<double>(free_bytes) / (1 << 20), need / (1 << 20),
                     static_cast<double>(bytes_per_second) / (1 << 20), seconds, reserve_bytes >> 20);
  }
  return OkStatus();
}

}  // namespace swimcap::capture::recording
