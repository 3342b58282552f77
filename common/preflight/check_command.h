// `swimcap-preflight` (and the `--check` of the daemons): gathers the machine's state with
// the readers of preflight.h, runs every check and prints the report with the fix per finding.
//   swimcap-preflight --data-root /var/lib/swimcap --server 10.77.0.1:7700 --firewire 2 --dv-cameras 2
// Exit status: 0 nothing failed (warnings allowed), 1 something failed, 2 bad flags.
#pragma once

#include <cstdint>
#include <ostream>
#include <string>

namespace swimcap::preflight {

struct CheckOptions {
  std::string data_root = "/var/lib/swimcap";  ///< where takes/logs are written (space, speed)
  std::string server;         ///< host[:port] of swimcap-server ("" = no reachability check)
  int connect_timeout_ms = 2000;
  int v4l2 = 0;               ///< V4L2 cameras expected (/dev/video* nodes)
  int firewire = 0;           ///< FireWire DV cameras expected (/dev/fw* nodes beyond the controller)
  int gige = 0;               ///< GigE Vision streams (socket buffer check)
  std::int64_t gige_buffer_bytes = 4 << 20;  ///< receive buffer each GigE stream asks for
  int dv_cameras = 0;         ///< PAL DV streams (3.6 MB/s each) for the space/speed checks
  std::int64_t extra_bytes_per_second = 0;   ///< other streams' write rate, bytes/s
  int take_minutes = 30;      ///< length of take that must fit on the disk
  std::int64_t reserve_mib = 512;            ///< free space that must remain (node.toml reserve_mib)
  std::int64_t write_test_mib = 32;          ///< size of the fdatasync write test (0 = skip)
  bool require_clock = false;  ///< an undisciplined clock fails instead of warning
  std::string rmem_max_path = "/proc/sys/net/core/rmem_max";
  std::string dev_dir = "/dev";
};

/// Runs every check against the real machine; prints the report to `out`; returns 0 or 1.
int RunChecks(const CheckOptions& options, std::ostream& out);

/// Parses the flags above (argv[0] is the program or subcommand name) and runs the checks.
int RunCheckCommand(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace swimcap::preflight
