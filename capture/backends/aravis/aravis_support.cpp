#include "capture/backends/aravis/aravis_support.h"

#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

namespace swimcap::capture::aravis {

namespace {

Result<long> ParseInteger(const std::string& key, const std::string& value, long min, long max) {
  long parsed = 0;
  const char* end = value.data() + value.size();
  auto [ptr, ec] = std::from_chars(value.data(), end, parsed);
  if (ec != std::errc() || ptr != end || value.empty()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "aravis option '{}': '{}' is not an integer", key, value);
  }
  if (parsed < min || parsed > max) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "aravis option '{}': {} is outside [{}, {}]", key, parsed, min, max);
  }
  return parsed;
}

Result<bool> ParseOnOff(const std::string& key, const std::string& value) {
  if (value == "on" || value == "true" || value == "1") return true;
  if (value == "off" || value == "false" || value == "0") return false;
  return MakeError(ErrorCode::kInvalidArgument,
                   "aravis option '{}': '{}' is not on/off", key, value);
}

int StatusIndex(ArvBufferStatus status) {
  const int index = static_cast<int>(status) + 1;  // ARV_BUFFER_STATUS_UNKNOWN is -1
  return index >= 0 && index < 10 ? index : 0;
}

}  // namespace

Status AravisOptions::Check() const {
  if (packet_size != 0 && (packet_size < 576 || packet_size > 16384)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "aravis option 'packet_size': {} is outside [576, 16384] (0 = auto)",
                     packet_size);
  }
  if (socket_buffer_bytes < 65536) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "aravis option 'socket_buffer_bytes': {} is below 65536", socket_buffer_bytes);
  }
  if (buffers < 2 || buffers > 1024) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "aravis option 'buffers': {} is outside [2, 1024]", buffers);
  }
  if (exposure_us && !(*exposure_us > 0)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "aravis option 'exposure_us': {} must be positive", *exposure_us);
  }
  if (stall_timeout_ms < 100) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "aravis option 'stall_timeout_ms': {} is below 100", stall_timeout_ms);
  }
  return OkStatus();
}

Result<AravisOptions> ParseAravisOptions(const DeviceOptions& options) {
  AravisOptions out;
  for (const auto& [key, value] : options) {
    if (key == "packet_size") {
      if (value == "auto") {
        out.packet_size = 0;
      } else {
        SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInteger(key, value, 0, 16384));
        out.packet_size = static_cast<int>(v);
      }
    } else if (key == "packet_socket") {
      if (value == "auto") {
        out.packet_socket = AravisOptions::PacketSocket::kAuto;
      } else if (value == "off") {
        out.packet_socket = AravisOptions::PacketSocket::kOff;
      } else {
        return MakeError(ErrorCode::kInvalidArgument,
                         "aravis option 'packet_socket': '{}' is not auto/off", value);
      }
    } else if (key == "socket_buffer_bytes") {
      SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInteger(key, value, 0, 1L << 30));
      out.socket_buffer_bytes = static_cast<int>(v);
    } else if (key == "packet_resend") {
      SWIMCAP_ASSIGN_OR_RETURN(out.packet_resend, ParseOnOff(key, value));
    } else if (key == "buffers") {
      SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInteger(key, value, 0, 1024));
      out.buffers = static_cast<int>(v);
    } else if (key == "exposure_us") {
      double v = 0;
      const char* end = value.data() + value.size();
      auto [ptr, ec] = std::from_chars(value.data(), end, v);
      if (ec != std::errc() || ptr != end || value.empty()) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "aravis option 'exposure_us': '{}' is not a number", value);
      }
      out.exposure_us = v;
    } else if (key == "packet_timeout_us") {
      SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInteger(key, value, 100, 10000000));
      out.packet_timeout_us = static_cast<int>(v);
    } else if (key == "frame_retention_us") {
      SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInteger(key, value, 1000, 100000000));
      out.frame_retention_us = static_cast<int>(v);
    } else if (key == "stall_timeout_ms") {
      SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInteger(key, value, 0, 3600000));
      out.stall_timeout_ms = static_cast<int>(v);
    } else {
      return MakeError(ErrorCode::kInvalidArgument,
                       "aravis: unknown option '{}' (known: packet_size, packet_socket, "
                       "socket_buffer_bytes, packet_resend, buffers, exposure_us, "
                       "packet_timeout_us, frame_retention_us, stall_timeout_ms)",
                       key);
    }
  }
  SWIMCAP_RETURN_IF_ERROR(out.Check());
  return out;
}

Result<ArvPixelFormat> ToArvPixelFormat(PixelFormat format) {
  switch (format) {
    case PixelFormat::kMono8: return ARV_PIXEL_FORMAT_MONO_8;
    case PixelFormat::kRgb24: return ARV_PIXEL_FORMAT_RGB_8_PACKED;
    case PixelFormat::kBgr24: return ARV_PIXEL_FORMAT_BGR_8_PACKED;
    case PixelFormat::kYuyv422: return ARV_PIXEL_FORMAT_YUV_422_YUYV_PACKED;
    case PixelFormat::kUyvy422: return ARV_PIXEL_FORMAT_YUV_422_PACKED;
    default: break;
  }
  return MakeError(ErrorCode::kUnsupported,
                   "aravis: pixel format {} has no GenICam equivalent here (use gray, rgb24, "
                   "bgr24, yuyv422 or uyvy422)",
                   PixelFormatName(format));
}

Result<PixelFormat> FromArvPixelFormat(ArvPixelFormat format) {
  switch (format) {
    case ARV_PIXEL_FORMAT_MONO_8: return PixelFormat::kMono8;
    case ARV_PIXEL_FORMAT_RGB_8_PACKED: return PixelFormat::kRgb24;
    case ARV_PIXEL_FORMAT_BGR_8_PACKED: return PixelFormat::kBgr24;
    case ARV_PIXEL_FORMAT_YUV_422_YUYV_PACKED: return PixelFormat::kYuyv422;
    case ARV_PIXEL_FORMAT_YUV_422_PACKED: return PixelFormat::kUyvy422;
    default: break;
  }
  return MakeError(ErrorCode::kUnsupported, "aravis: camera pixel format 0x{:08x} is not supported",
                   static_cast<std::uint32_t>(format));
}

const char* BufferStatusName(ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_UNKNOWN: return "unknown";
    case ARV_BUFFER_STATUS_SUCCESS: return "success";
    case ARV_BUFFER_STATUS_CLEARED: return "cleared";
    case ARV_BUFFER_STATUS_TIMEOUT: return "timeout";
    case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing-packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong-packet-id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "size-mismatch";
    case ARV_BUFFER_STATUS_FILLING: return "filling";
    case ARV_BUFFER_STATUS_ABORTED: return "aborted";
  }
  return "invalid";
}

BufferDisposition ClassifyBufferStatus(ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_SUCCESS: return BufferDisposition::kComplete;
    // Aborted: acquisition stopped while it was queued; filling: never finished. Neither
    // carries a frame the camera completed, and frame-id gaps count what they would be.
    case ARV_BUFFER_STATUS_ABORTED:
    case ARV_BUFFER_STATUS_FILLING: return BufferDisposition::kDiscard;
    default: return BufferDisposition::kDamaged;
  }
}

BufferAccounting::Outcome BufferAccounting::Account(ArvBufferStatus status,
                                                    std::uint64_t frame_id,
                                                    std::uint64_t device_timestamp_ns,
                                                    std::uint64_t system_timestamp_ns,
                                                    const backends::ClockPair& now) {
  Outcome out;
  ++by_status_[StatusIndex(status)];
  out.disposition = ClassifyBufferStatus(status);
  if (out.disposition == BufferDisposition::kDiscard) {
    ++discarded_;
    return out;
  }
  if (gige_ && frame_id == 0) {
    // No leader arrived: which frame this is and when it was taken are unknown. Left to
    // the next frame's id gap (one dropped-device line), never filed under a neighbour.
    out.disposition = BufferDisposition::kDiscard;
    ++discarded_;
    ++no_leader_;
    return out;
  }
  const auto step = tracker_.Next(frame_id);
  FrameMetadata& m = out.metadata;
  m.sequence = step.sequence;
  m.dropped_before = step.dropped_before;
  if (step.dropped_before > 0) m.flags |= kFrameDroppedBefore;
  if (step.duplicate) m.flags |= kFrameDuplicate;
  out.discontinuity = step.discontinuity;
  // An id from the past or outside the id range: which frame this is cannot be trusted.
  if (step.discontinuity && step.sequence == tracker_last_sequence_ && tracker_.started() &&
      delivered_ > 0) {
    m.flags |= kFrameDuplicate;
    out.disposition = BufferDisposition::kDamaged;
  }
  tracker_last_sequence_ = step.sequence;
  if (device_timestamp_ns != 0) {
    m.device_time = DeviceTime::FromNs(static_cast<std::int64_t>(device_timestamp_ns));
  }
  m.host_time = system_timestamp_ns != 0
                    ? backends::RealtimeToMonotonic(static_cast<std::int64_t>(system_timestamp_ns), now)
                    : MonotonicTime::FromNs(now.monotonic_ns);
  if (out.disposition == BufferDisposition::kDamaged) {
    m.flags |= kFrameDamaged;
    ++damaged_;
  }
  ++delivered_;
  return out;
}

std::uint64_t BufferAccounting::count(ArvBufferStatus status) const {
  return by_status_[StatusIndex(status)];
}

std::string BufferAccounting::Summary() const {
  std::string s;
  for (int i = 0; i < 10; ++i) {
    if (by_status_[i] == 0) continue;
    if (!s.empty()) s += ' ';
    s += fmt::format("{}={}", BufferStatusName(static_cast<ArvBufferStatus>(i - 1)), by_status_[i]);
  }
  if (no_leader_ > 0) s += fmt::format("{}no-leader={}", s.empty() ? "" : " ", no_leader_);
  s += fmt::format("{}frame-id-gaps={}", s.empty() ? "" : " ", dropped());
  return s;
}

SocketBufferCheck JudgeSocketBuffer(int requested, int reported_by_getsockopt, long rmem_max) {
  SocketBufferCheck check;
  check.requested = requested;
  // Linux doubles the value set with SO_RCVBUF for bookkeeping overhead (socket(7)) and
  // reports the doubled value; the usable payload is half of it.
  check.granted = reported_by_getsockopt / 2;
  check.rmem_max = rmem_max;
  if (check.granted < requested) {
    check.warning = fmt::format(
        "receive socket buffer: asked for {} bytes, kernel granted {} (net.core.rmem_max = {}); "
        "frames will lose packets at high data rates. Raise it with: "
        "sysctl -w net.core.rmem_max={} (persist in /etc/sysctl.d/, see deploy/)",
        requested, check.granted, rmem_max < 0 ? std::string("unreadable") : std::to_string(rmem_max),
        requested);
  }
  return check;
}

Result<SocketBufferCheck> ProbeSocketBuffer(int requested) {
  long rmem_max = -1;
  {
    std::ifstream in("/proc/sys/net/core/rmem_max");
    if (in) in >> rmem_max;
    if (!in) rmem_max = -1;
  }
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo, "receive socket buffer probe: socket(): {}",
                     std::strerror(errno));
  }
  int reported = 0;
  socklen_t len = sizeof(reported);
  const bool ok = ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &requested, sizeof(requested)) == 0 &&
                  ::getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &reported, &len) == 0;
  const int saved_errno = errno;
  ::close(fd);
  if (!ok) {
    return MakeError(ErrorCode::kIo, "receive socket buffer probe: SO_RCVBUF: {}",
                     std::strerror(saved_errno));
  }
  return JudgeSocketBuffer(requested, reported, rmem_max);
}

}  // namespace swimcap::capture::aravis
