// Preflight: "what is wrong on this machine" before a pool session (swimcap-client --check,
// swimcap-server --check). Each check is a pure function over measured inputs, returning a
// Finding with the fix spelled out, so tests feed "rmem_max = 212992" directly; the readers
// below measure the real machine and are kept thin.
//
//   preflight::Report report;
//   report.Add(preflight::CheckSocketBuffer(*preflight::ReadRmemMax(), 4 << 20, 2));
//   std::cout << report.ToText();
//   return report.ExitCode();
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::preflight {

enum class Severity : std::uint8_t { kOk, kWarning, kError };
const char* SeverityName(Severity severity);  ///< "ok", "WARN", "FAIL"

struct Finding {
  std::string check;    ///< short id: "cameras", "socket-buffer", "disk-space", ...
  Severity severity = Severity::kOk;
  std::string message;  ///< what was measured, with numbers and units
  std::string fix;      ///< what to do about it (empty when ok)
};

/// An ordered list of findings; a FAIL makes the exit code 1, warnings keep it 0.
class Report {
 public:
  void Add(Finding finding) { findings_.push_back(std::move(finding)); }
  const std::vector<Finding>& findings() const { return findings_; }
  bool HasErrors() const;
  int ExitCode() const { return HasErrors() ? 1 : 0; }
  /// One line per finding ("FAIL disk-space: ..."), the fix indented below, a summary line.
  std::string ToText() const;

 private:
  std::vector<Finding> findings_;
};

// ---- pure checks ---------------------------------------------------------------------------

/// `configured` cameras in the node config, `found` of them present on this machine.
/// `missing` names the ones not found (for the message).
Finding CheckCameras(std::size_t configured, std::size_t found, const std::vector<std::string>& missing);

/// rmem_max (bytes, /proc/sys/net/core/rmem_max) against the receive buffer each GigE camera
/// stream asks for (`per_stream_bytes`, swimcap uses 4 MiB). Zero streams: nothing to check.
Finding CheckSocketBuffer(std::int64_t rmem_max_bytes, std::int64_t per_stream_bytes, int gige_streams);

/// Free space on the data root against `write_bytes_per_second` (all cameras together)
/// for `take_length` of recording, plus `reserve_bytes` that must stay free.
Finding CheckDiskSpace(const std::string& data_root, std::int64_t free_bytes,
                       std::int64_t write_bytes_per_second, Duration take_length,
                       std::int64_t reserve_bytes);

/// Sustained synced write speed (bytes/s measured with fdatasync) against what the cameras
/// write; a margin of 1.5x is required (a slow burst must not back up the writer queues).
Finding CheckDiskSpeed(const std::string& data_root, std::int64_t measured_bytes_per_second,
                       std::int64_t write_bytes_per_second);

/// The kernel's view of clock discipline (adjtimex(2) with modes = 0).
struct ClockState {
  bool unsynchronized = true;   ///< STA_UNSYNC set, or adjtimex returned TIME_ERROR
  std::int64_t max_error_us = 0;  ///< timex.maxerror (microseconds)
  std::int64_t est_error_us = 0;  ///< timex.esterror (microseconds)
};
/// A node clock that nobody disciplines drifts 10-50 ppm; swimcap measures the offset per
/// take anyway, so this is a warning, not a failure, unless `required` (server as time source).
Finding CheckClock(const ClockState& clock, bool required);

/// Result of a TCP connect to the server's node port.
Finding CheckServerReachable(const std::string& host, std::uint16_t port, const Status& connect);

/// Bytes per second one camera stream writes at most: the uncompressed size for raw and
/// FFV1 (lossless never exceeds raw meaningfully), 144000 B/frame for PAL DV (120000 NTSC).
/// `frame_bytes` = 0 means compressed of unknown size (MJPEG): width * height / 2 is assumed.
std::int64_t StreamBytesPerSecond(std::int64_t frame_bytes, int width, int height, int rate_num,
                                  int rate_den, bool dv);

// ---- thin readers of the real machine ------------------------------------------------------

/// Reads an integer from a /proc/sys file (default net.core.rmem_max).
Result<std::int64_t> ReadRmemMax(const std::string& path = "/proc/sys/net/core/rmem_max");

struct DiskFree {
  std::int64_t free_bytes = 0;   ///< available to an unprivileged writer (f_bavail)
  std::int64_t total_bytes = 0;
};
/// statvfs(2) of `path`; a missing path names itself in the error.
Result<DiskFree> ReadDiskFree(const std::string& path);

/// Writes `bytes` (in 1 MiB chunks) to a temporary file in `dir` with one fdatasync per
/// chunk, deletes it and returns bytes/s. The file is removed on every path.
Result<std::int64_t> MeasureSyncedWriteSpeed(const std::string& dir, std::int64_t bytes);

/// adjtimex(2), read only.
Result<ClockState> ReadClockState();

/// TCP connect to host:port (IPv4 address or name) within `timeout`.
Status TcpConnect(const std::string& host, std::uint16_t port, Duration timeout);

/// "host:port" or "host" (default port) -> parts; error names the text.
Result<std::pair<std::string, std::uint16_t>> ParseHostPort(const std::string& text,
                                                             std::uint16_t default_port);

}  // namespace swimcap::preflight
