#include "common/preflight/check_command.h"

#include <filesystem>
#include <regex>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/preflight/preflight.h"

namespace swimcap::preflight {
namespace {

// Device nodes named like `pattern` in `dev_dir` (e.g. video0, fw1).
std::vector<std::string> DeviceNodes(const std::string& dev_dir, const std::regex& pattern) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dev_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (std::regex_match(name, pattern)) out.push_back(name);
  }
  return out;
}

Finding CameraFinding(const CheckOptions& o) {
  const int configured = o.v4l2 + o.firewire;
  const auto video = DeviceNodes(o.dev_dir, std::regex("video[0-9]+"));
  const auto fw = DeviceNodes(o.dev_dir, std::regex("fw[0-9]+"));
  // Each FireWire controller of the laptop has its own /dev/fw node too; one controller assumed.
  const int fw_devices = std::max<int>(static_cast<int>(fw.size()) - 1, 0);
  const int found_v4l2 = std::min<int>(o.v4l2, static_cast<int>(video.size()));
  const int found_fw = std::min(o.firewire, fw_devices);
  std::vector<std::string> missing;
  if (found_v4l2 < o.v4l2) missing.push_back(fmt::format("{} V4L2 (/dev/video*)", o.v4l2 - found_v4l2));
  if (found_fw < o.firewire) missing.push_back(fmt::format("{} FireWire (/dev/fw*)", o.firewire - found_fw));
  return CheckCameras(static_cast<std::size_t>(configured), static_cast<std::size_t>(found_v4l2 + found_fw), missing);
}

}  // namespace

int RunChecks(const CheckOptions& o, std::ostream& out) {
  Report report;
  if (o.v4l2 + o.firewire > 0) report.Add(CameraFinding(o));

  if (auto rmem = ReadRmemMax(o.rmem_max_path)) {
    report.Add(CheckSocketBuffer(*rmem, o.gige_buffer_bytes, o.gige));
  } else {
    report.Add(Finding{"socket-buffer", o.gige > 0 ? Severity::kError : Severity::kWarning, rmem.error().message,
                       "run on Linux with /proc mounted"});
  }

  const std::int64_t rate = o.dv_cameras * StreamBytesPerSecond(0, 720, 576, 25, 1, true) + o.extra_bytes_per_second;
  if (auto disk = ReadDiskFree(o.data_root)) {
    report.Add(CheckDiskSpace(o.data_root, disk->free_bytes, rate, Seconds(60) * o.take_minutes,
                              o.reserve_mib * (1 << 20)));
    if (o.write_test_mib > 0) {
      if (auto speed = MeasureSyncedWriteSpeed(o.data_root, o.write_test_mib * (1 << 20))) {
        report.Add(CheckDiskSpeed(o.data_root, *speed, rate));
      } else {
        report.Add(Finding{"disk-speed", Severity::kError, speed.error().message,
                           "the data root must be writable by the swimcap user and have room for the write test"});
      }
    }
  } else {
    report.Add(Finding{"disk-space", Severity::kError, disk.error().message,
                       "create the data root (the units use /var/lib/swimcap) or fix output_root in the config"});
  }

  if (auto clock = ReadClockState()) {
    report.Add(CheckClock(*clock, o.require_clock));
  } else {
    report.Add(Finding{"clock", Severity::kWarning, clock.error().message, "install chrony"});
  }

  if (!o.server.empty()) {
    auto hp = ParseHostPort(o.server, 7700);
    if (!hp) {
      report.Add(Finding{"server", Severity::kError, hp.error().message, "SWIMCAP_SERVER in /etc/swimcap/client.env"});
    } else {
      report.Add(CheckServerReachable(hp->first, hp->second,
                                      TcpConnect(hp->first, hp->second, Milliseconds(o.connect_timeout_ms))));
    }
  }
  out << report.ToText();
  return report.ExitCode();
}

int RunCheckCommand(int argc, char** argv, std::ostream& out, std::ostream& err) {
  CheckOptions o;
  CLI::App app{"swimcap preflight: what is wrong on this machine before a session, and the fix"};
  app.add_option("--data-root", o.data_root, "data root (takes, logs)");
  app.add_option("--server", o.server, "swimcap-server host[:port] to connect to");
  app.add_option("--connect-timeout-ms", o.connect_timeout_ms, "server connect timeout")->check(CLI::Range(1, 60000));
  app.add_option("--v4l2", o.v4l2, "V4L2 cameras expected")->check(CLI::NonNegativeNumber);
  app.add_option("--firewire", o.firewire, "FireWire DV cameras expected")->check(CLI::NonNegativeNumber);
  app.add_option("--gige", o.gige, "GigE Vision streams")->check(CLI::NonNegativeNumber);
  app.add_option("--gige-buffer-bytes", o.gige_buffer_bytes, "receive buffer per GigE stream")->check(CLI::PositiveNumber);
  app.add_option("--dv-cameras", o.dv_cameras, "PAL DV streams written (3.6 MB/s each)")->check(CLI::NonNegativeNumber);
  app.add_option("--extra-bytes-per-second", o.extra_bytes_per_second, "other streams' write rate")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--take-minutes", o.take_minutes, "take length that must fit")->check(CLI::Range(1, 24 * 60));
  app.add_option("--reserve-mib", o.reserve_mib, "free space that must remain")->check(CLI::NonNegativeNumber);
  app.add_option("--write-test-mib", o.write_test_mib, "fdatasync write test size (0 = skip)")
      ->check(CLI::Range(0, 4096));
  app.add_flag("--require-clock", o.require_clock, "an undisciplined clock is a failure");
  app.add_option("--rmem-max-path", o.rmem_max_path, "test: file read as net.core.rmem_max");
  app.add_option("--dev-dir", o.dev_dir, "test: folder scanned for camera device nodes");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    err << "swimcap preflight: " << e.what() << "\n";
    return 2;
  }
  return RunChecks(o, out);
}

}  // namespace swimcap::preflight
