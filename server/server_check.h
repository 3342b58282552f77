// `swimcap-server --check`: preflight of the server machine before a session, the same
// report format as `swimcap-client --check` (common/preflight/check_command.h), plus what is
// particular to the server: the config file loads and passes ServerOptions::Check(), the node
// TCP, clock-sync UDP and control TCP ports are free to bind, and the log folder (the data
// root) has room and speed.
//   swimcap-server --check [--config /etc/swimcap/server.toml] [--data-root DIR] [--write-test-mib N]
// Exit status: 0 nothing failed (warnings allowed), 1 something failed, 2 bad flags.
#pragma once

#include <ostream>

#include "common/preflight/preflight.h"
#include "server/session_server.h"

namespace swimcap::server {

/// Findings about the server's own setup: "config" (from the load/check status of the
/// config) and "ports" (each port bindable now).
void CheckServerSetup(const ServerOptions& options, const Status& config_status,
                      preflight::Report& report);

/// Parses the flags above (argv[0] is "--check") and prints the report.
int RunServerCheck(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace swimcap::server
