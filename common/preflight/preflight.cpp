#include "common/preflight/preflight.h"

#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/statvfs.h>
#include <sys/timex.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <vector>

#include <fmt/format.h>

namespace swimcap::preflight {
namespace {

std::string Mib(std::int64_t bytes) { return fmt::format("{:.1f} MiB", static_cast<double>(bytes) / (1 << 20)); }
std::string Gib(std::int64_t bytes) { return fmt::format("{:.2f} GiB", static_cast<double>(bytes) / (1 << 30)); }
std::string MibPerS(std::int64_t bps) { return fmt::format("{:.1f} MiB/s", static_cast<double>(bps) / (1 << 20)); }

Finding Ok(std::string check, std::string message) {
  return Finding{std::move(check), Severity::kOk, std::move(message), {}};
}

// Closes a file descriptor on every path.
struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

const char* SeverityName(Severity severity) {
  switch (severity) {
    case Severity::kOk: return "ok";
    case Severity::kWarning: return "WARN";
    case Severity::kError: return "FAIL";
  }
  return "?";
}

bool Report::HasErrors() const {
  for (const auto& f : findings_) {
    if (f.severity == Severity::kError) return true;
  }
  return false;
}

std::string Report::ToText() const {
  std::string out;
  int errors = 0, warnings = 0;
  for (const auto& f : findings_) {
    out += fmt::format("{:<4} {}: {}\n", SeverityName(f.severity), f.check, f.message);
    if (!f.fix.empty()) out += fmt::format("     fix: {}\n", f.fix);
    errors += f.severity == Severity::kError;
    warnings += f.severity == Severity::kWarning;
  }
  out += fmt::format("preflight: {} check(s), {} failed, {} warning(s)\n", findings_.size(), errors, warnings);
  return out;
}

Finding CheckCameras(std::size_t configured, std::size_t found, const std::vector<std::string>& missing) {
  if (configured == 0) {
    return Finding{"cameras", Severity::kError, "no cameras configured",
                   "add a [[cameras]] table per camera to the node config (see node.example.toml)"};
  }
  if (found == 0) {
    return Finding{"cameras", Severity::kError,
                   fmt::format("none of the {} configured camera(s) found", configured),
                   "plug the cameras in and power them; `swimcap-client record --config <node.toml> --list` "
                   "shows what each backend sees; check /dev/video*, /dev/fw* belong to group video "
                   "(deploy/udev/70-swimcap-cameras.rules)"};
  }
  if (found < configured) {
    std::string names;
    for (const auto& m : missing) names += (names.empty() ? "" : ", ") + m;
    return Finding{"cameras", Severity::kError,
                   fmt::format("{} of {} configured camera(s) found; missing: {}", found, configured, names),
                   "check cable and power of the missing camera(s); the device id in the node config must "
                   "match one `--list` shows"};
  }
  return Ok("cameras", fmt::format("all {} configured camera(s) found", configured));
}

Finding CheckSocketBuffer(std::int64_t rmem_max_bytes, std::int64_t per_stream_bytes, int gige_streams) {
  if (gige_streams <= 0) {
    return Ok("socket-buffer", fmt::format("no GigE Vision streams configured (net.core.rmem_max = {})", rmem_max_bytes));
  }
  if (rmem_max_bytes < per_stream_bytes) {
    return Finding{"socket-buffer", Severity::kError,
                   fmt::format("net.core.rmem_max = {} bytes, below the {} bytes each of the {} GigE stream(s) "
                               "asks for: frames will arrive with missing packets",
                               rmem_max_bytes, per_stream_bytes, gige_streams),
                   fmt::format("sysctl -w net.core.rmem_max={} (now) and install deploy/sysctl.d/60-swimcap.conf "
                               "to /etc/sysctl.d/ (at boot; the .deb does this)",
                               std::max<std::int64_t>(per_stream_bytes * 2, 33554432))};
  }
  return Ok("socket-buffer", fmt::format("net.core.rmem_max = {} bytes, >= {} per GigE stream", rmem_max_bytes,
                                         per_stream_bytes));
}

Finding CheckDiskSpace(const std::string& data_root, std::int64_t free_bytes, std::int64_t write_bytes_per_second,
                       Duration take_length, std::int64_t reserve_bytes) {
  const double seconds = ToSeconds(take_length);
  const auto needed = static_cast<std::int64_t>(static_cast<double>(write_bytes_per_second) * seconds) + reserve_bytes;
  const std::int64_t usable = free_bytes - reserve_bytes;
  const double minutes_left =
      write_bytes_per_second > 0 && usable > 0 ? static_cast<double>(usable) / static_cast<double>(write_bytes_per_second) / 60.0 : 0.0;
  if (free_bytes < needed) {
    return Finding{"disk-space", Severity::kError,
                   fmt::format("{}: {} free, a {} take at {} plus the {} reserve needs {} (room for {:.1f} min)",
                               data_root, Gib(free_bytes), FormatDuration(take_length), MibPerS(write_bytes_per_second),
                               Mib(reserve_bytes), Gib(needed), minutes_left),
                   "copy finished takes off this laptop (rsync, docs/deployment.md) and delete them, or point "
                   "output_root at a bigger disk"};
  }
  if (write_bytes_per_second <= 0) {
    return Ok("disk-space", fmt::format("{}: {} free (no camera write rate given)", data_root, Gib(free_bytes)));
  }
  return Ok("disk-space", fmt::format("{}: {} free, room for {:.1f} min at {}", data_root, Gib(free_bytes),
                                      minutes_left, MibPerS(write_bytes_per_second)));
}

Finding CheckDiskSpeed(const std::string& data_root, std::int64_t measured_bytes_per_second,
                       std::int64_t write_bytes_per_second) {
  // 1.5x: writers fdatasync once a second; a disk that only just keeps up backs up the queue
  // on every hiccup (another process, a journal commit) and frames get dropped.
  const std::int64_t wanted = write_bytes_per_second + write_bytes_per_second / 2;
  if (measured_bytes_per_second < wanted) {
    return Finding{"disk-speed", Severity::kError,
                   fmt::format("{}: synced writes at {}, the cameras write {} (1.5x margin wanted: {})", data_root,
                               MibPerS(measured_bytes_per_second), MibPerS(write_bytes_per_second), MibPerS(wanted)),
                   "record to an internal SSD rather than a USB stick or SD card; use DV/MJPEG passthrough or a "
                   "smaller format; fewer cameras per laptop"};
  }
  return Ok("disk-speed", fmt::format("{}: synced writes at {}, cameras need {}", data_root,
                                      MibPerS(measured_bytes_per_second), MibPerS(write_bytes_per_second)));
}

Finding CheckClock(const ClockState& clock, bool required) {
  if (clock.unsynchronized) {
    return Finding{"clock", required ? Severity::kError : Severity::kWarning,
                   fmt::format("system clock is not disciplined (adjtimex: STA_UNSYNC; max error {} us)",
                               clock.max_error_us),
                   "install chrony and the example from /usr/share/swimcap/chrony/ (server: local stratum 8 + "
                   "allow; nodes: server <server> iburst minpoll 0 maxpoll 4); check with `chronyc tracking`"};
  }
  return Ok("clock", fmt::format("system clock disciplined (estimated error {} us, max {} us)", clock.est_error_us,
                                 clock.max_error_us));
}

Finding CheckServerReachable(const std::string& host, std::uint16_t port, const Status& connect) {
  if (!connect) {
    return Finding{"server", Severity::kError,
                   fmt::format("cannot reach swimcap-server at {}:{}: {}", host, port, connect.error().message),
                   "is the server laptop on and plugged into the same hub? `ip addr` here must show an address "
                   "in the server's subnet; `systemctl status swimcap-server` on the server; SWIMCAP_SERVER in "
                   "/etc/swimcap/client.env"};
  }
  return Ok("server", fmt::format("swimcap-server at {}:{} accepts connections", host, port));
}

std::int64_t StreamBytesPerSecond(std::int64_t frame_bytes, int width, int height, int rate_num, int rate_den,
                                  bool dv) {
  if (rate_num <= 0 || rate_den <= 0) return 0;
  if (dv) frame_bytes = height == 480 ? 120000 : 144000;  // IEC 61834: NTSC 10, PAL 12 DIF sequences
  if (frame_bytes <= 0) frame_bytes = static_cast<std::int64_t>(width) * height / 2;
  return frame_bytes * rate_num / rate_den;
}

Result<std::int64_t> ReadRmemMax(const std::string& path) {
  std::ifstream in(path);
  if (!in) return MakeError(ErrorCode::kNotFound, "{}: cannot open: {}", path, std::strerror(errno));
  std::int64_t value = -1;
  if (!(in >> value) || value < 0) return MakeError(ErrorCode::kInvalidArgument, "{}: not a non-negative integer", path);
  return value;
}

Result<DiskFree> ReadDiskFree(const std::string& path) {
  struct statvfs st {};
  if (::statvfs(path.c_str(), &st) != 0) {
    return MakeError(ErrorCode::kNotFound, "data root {}: {}", path, std::strerror(errno));
  }
  DiskFree out;
  out.free_bytes = static_cast<std::int64_t>(st.f_bavail) * static_cast<std::int64_t>(st.f_frsize);
  out.total_bytes = static_cast<std::int64_t>(st.f_blocks) * static_cast<std::int64_t>(st.f_frsize);
  return out;
}

Result<std::int64_t> MeasureSyncedWriteSpeed(const std::string& dir, std::int64_t bytes) {
  if (bytes <= 0) return MakeError(ErrorCode::kInvalidArgument, "write test size must be positive, got {}", bytes);
  std::string name = dir + "/.swimcap-preflight-XXXXXX";
  Fd fd{::mkstemp(name.data())};
  if (fd.fd < 0) return MakeError(ErrorCode::kIo, "data root {}: cannot create a test file: {}", dir, std::strerror(errno));
  ::unlink(name.c_str());  // gone from the folder at once; space is freed when fd closes
  std::vector<char> chunk(1 << 20);
  for (std::size_t i = 0; i < chunk.size(); ++i) chunk[i] = static_cast<char>(i * 2654435761u >> 24);
  const auto start = std::chrono::steady_clock::now();
  std::int64_t written = 0;
  while (written < bytes) {
    const auto n = static_cast<std::size_t>(std::min<std::int64_t>(bytes - written, static_cast<std::int64_t>(chunk.size())));
    std::size_t off = 0;
    while (off < n) {
      const ssize_t w = ::write(fd.fd, chunk.data() + off, n - off);
      if (w < 0 && errno == EINTR) continue;
      if (w < 0) {
        return MakeError(errno == ENOSPC ? ErrorCode::kNoSpace : ErrorCode::kIo, "data root {}: write test after {}: {}",
                         dir, Mib(written), std::strerror(errno));
      }
      off += static_cast<std::size_t>(w);
    }
    if (::fdatasync(fd.fd) != 0) {
      return MakeError(ErrorCode::kIo, "data root {}: fdatasync: {}", dir, std::strerror(errno));
    }
    written += static_cast<std::int64_t>(n);
  }
  const auto elapsed = std::chrono::duration_cast<Duration>(std::chrono::steady_clock::now() - start);
  const std::int64_t ns = std::max<std::int64_t>(elapsed.count(), 1);
  return static_cast<std::int64_t>(static_cast<double>(written) * 1e9 / static_cast<double>(ns));
}

Result<ClockState> ReadClockState() {
  struct timex tx {};
  tx.modes = 0;  // read only
  const int state = ::adjtimex(&tx);
  if (state < 0) return MakeError(ErrorCode::kUnavailable, "adjtimex: {}", std::strerror(errno));
  ClockState out;
  out.unsynchronized = state == TIME_ERROR || (tx.status & STA_UNSYNC) != 0;
  out.max_error_us = tx.maxerror;
  out.est_error_us = tx.esterror;
  return out;
}

Status TcpConnect(const std::string& host, std::uint16_t port, Duration timeout) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string service = std::to_string(port);
  if (int rc = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &res); rc != 0) {
    return MakeError(ErrorCode::kNotFound, "resolve {}: {}", host, ::gai_strerror(rc));
  }
  Fd fd{::socket(res->ai_family, res->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, 0)};
  if (fd.fd < 0) {
    ::freeaddrinfo(res);
    return MakeError(ErrorCode::kIo, "socket: {}", std::strerror(errno));
  }
  const int rc = ::connect(fd.fd, res->ai_addr, res->ai_addrlen);
  ::freeaddrinfo(res);
  if (rc != 0 && errno != EINPROGRESS) {
    return MakeError(ErrorCode::kUnavailable, "connect: {}", std::strerror(errno));
  }
  if (rc != 0) {
    pollfd p{fd.fd, POLLOUT, 0};
    const int ms = static_cast<int>(std::max<std::int64_t>(timeout.count() / 1000000, 1));
    int pr = 0;
    do {
      pr = ::poll(&p, 1, ms);
    } while (pr < 0 && errno == EINTR);
    if (pr == 0) return MakeError(ErrorCode::kTimeout, "connect: no answer within {}", FormatDuration(timeout));
    if (pr < 0) return MakeError(ErrorCode::kIo, "poll: {}", std::strerror(errno));
    int err = 0;
    socklen_t len = sizeof err;
    ::getsockopt(fd.fd, SOL_SOCKET, SO_ERROR, &err, &len);
    if (err != 0) return MakeError(ErrorCode::kUnavailable, "connect: {}", std::strerror(err));
  }
  return OkStatus();
}

Result<std::pair<std::string, std::uint16_t>> ParseHostPort(const std::string& text, std::uint16_t default_port) {
  if (text.empty()) return MakeError(ErrorCode::kInvalidArgument, "server address is empty");
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) return std::make_pair(text, default_port);
  const std::string host = text.substr(0, colon), port_text = text.substr(colon + 1);
  if (host.empty() || port_text.empty() || port_text.size() > 5 ||
      port_text.find_first_not_of("0123456789") != std::string::npos) {
    return MakeError(ErrorCode::kInvalidArgument, "server address '{}': expected host or host:port", text);
  }
  const long port = std::stol(port_text);
  if (port < 1 || port > 65535) {
    return MakeError(ErrorCode::kInvalidArgument, "server address '{}': port {} out of range 1-65535", text, port);
  }
  return std::make_pair(host, static_cast<std::uint16_t>(port));
}

}  // namespace swimcap::preflight
