#include "client/session/take_stats.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <string_view>
#include <vector>

#include "capture/recording/sidecar/frames_csv.h"

namespace swimcap::session {

CommittedCounts& CommittedCounts::operator+=(const CommittedCounts& o) {
  written += o.written;
  damaged += o.damaged;
  device_gap += o.device_gap;
  queue_full += o.queue_full;
  lines += o.lines;
  return *this;
}

Status FramesCsvTail::Poll() {
  const int fd = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return OkStatus();
    return MakeError(ErrorCode::kIo, "{}: {}", path_, std::strerror(errno));
  }
  std::string data;
  std::vector<char> buf(1 << 16);
  for (;;) {
    const ssize_t n = ::pread(fd, buf.data(), buf.size(), static_cast<off_t>(offset_ + data.size()));
    if (n < 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd);
      return MakeError(ErrorCode::kIo, "{}: {}", path_, std::strerror(e));
    }
    if (n == 0) break;
    data.append(buf.data(), static_cast<std::size_t>(n));
  }
  ::close(fd);
  std::size_t pos = 0;
  for (;;) {
    const std::size_t end = data.find('\n', pos);
    if (end == std::string::npos) break;  // a partial last line: next time
    const std::string_view line(data.data() + pos, end - pos);
    pos = end + 1;
    ++line_no_;
    if (line_no_ == 1 || line.empty()) continue;  // header
    // index,status,count,...
    const std::size_t c1 = line.find(',');
    const std::size_t c2 = c1 == std::string_view::npos ? c1 : line.find(',', c1 + 1);
    const std::size_t c3 = c2 == std::string_view::npos ? c2 : line.find(',', c2 + 1);
    if (c3 == std::string_view::npos) {
      return MakeError(ErrorCode::kInvalidArgument, "{}:{}: expected index,status,count,... got '{}'", path_,
                       line_no_, line.substr(0, 80));
    }
    auto status = capture::recording::ParseFrameStatus(line.substr(c1 + 1, c2 - c1 - 1));
    if (!status) return status.error().Context(fmt::format("{}:{}", path_, line_no_));
    std::uint64_t count = 0;
    const std::string_view count_text = line.substr(c2 + 1, c3 - c2 - 1);
    const auto [ptr, ec] = std::from_chars(count_text.data(), count_text.data() + count_text.size(), count);
    if (ec != std::errc() || ptr != count_text.data() + count_text.size() || count == 0) {
      return MakeError(ErrorCode::kInvalidArgument, "{}:{}: count '{}' is not a positive integer", path_, line_no_,
                       count_text);
    }
    ++counts_.lines;
    switch (*status) {
      case capture::recording::FrameStatus::kWritten: counts_.written += count; break;
      case capture::recording::FrameStatus::kDamaged:
        counts_.written += count;
        counts_.damaged += count;
        break;
      case capture::recording::FrameStatus::kDroppedDevice: counts_.device_gap += count; break;
      case capture::recording::FrameStatus::kDroppedQueueFull: counts_.queue_full += count; break;
    }
  }
  offset_ += pos;
  return OkStatus();
}

}  // namespace swimcap::session
