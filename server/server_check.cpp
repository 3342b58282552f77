#include "server/server_check.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/preflight/check_command.h"

namespace swimcap::server {
namespace {

// Binds (and closes) a socket on host:port; the error says who holds it when it is taken.
Status TryBind(const std::string& host, std::uint16_t port, int type) {
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  if (::inet_pton(AF_INET, host.c_str(), &addr.sin_addr) != 1) {
    return MakeError(ErrorCode::kInvalidArgument, "'{}' is not an IPv4 address", host);
  }
  const int fd = ::socket(AF_INET, type | SOCK_CLOEXEC, 0);
  if (fd < 0) return MakeError(ErrorCode::kIo, "socket: {}", std::strerror(errno));
  const int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  Status st;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    st = MakeError(errno == EADDRINUSE ? ErrorCode::kUnavailable : ErrorCode::kIo, "{}", std::strerror(errno));
  } else if (type == SOCK_STREAM && ::listen(fd, 1) != 0) {
    st = MakeError(ErrorCode::kUnavailable, "{}", std::strerror(errno));
  }
  ::close(fd);
  return st;
}

}  // namespace

void CheckServerSetup(const ServerOptions& o, const Status& config_status, preflight::Report& report) {
  using preflight::Finding;
  using preflight::Severity;
  if (!config_status) {
    report.Add(Finding{"config", Severity::kError, config_status.error().message,
                       "fix the key named above (deploy/config/server.example.toml documents every key)"});
  } else {
    report.Add(Finding{"config", Severity::kOk,
                       fmt::format("session '{}', nodes write below {}, logs in {}", o.session_name,
                                   o.node_output_root, o.log_dir),
                       ""});
  }
  struct Port {
    const char* what;
    const char* key;
    std::string host;
    std::uint16_t port;
    int type;
  };
  const Port ports[] = {{"node TCP", "network.node_port", o.bind_host, o.node_port, SOCK_STREAM},
                        {"clock-sync UDP", "network.clock_port", o.bind_host, o.clock_port, SOCK_DGRAM},
                        {"control TCP", "control.port", o.control_host, o.control_port, SOCK_STREAM}};
  std::vector<std::string> taken, fine;
  for (const auto& p : ports) {
    if (p.port == 0) continue;  // ephemeral: always bindable
    const Status st = TryBind(p.host, p.port, p.type);
    if (st) {
      fine.push_back(fmt::format("{} {}:{}", p.what, p.host, p.port));
    } else {
      taken.push_back(fmt::format("{} {}:{} ({}): {}", p.what, p.host, p.port, p.key, st.error().message));
    }
  }
  if (taken.empty()) {
    report.Add(Finding{"ports", Severity::kOk, fmt::format("free: {}", fmt::join(fine, ", ")), ""});
  } else {
    report.Add(Finding{"ports", Severity::kError, fmt::format("cannot bind {}", fmt::join(taken, "; ")),
                       "another swimcap-server is running (systemctl status swimcap-server) or another program "
                       "holds the port: stop it, or change the key named above in the server config"});
  }
}

int RunServerCheck(int argc, char** argv, std::ostream& out, std::ostream& err) {
  preflight::CheckOptions checks;
  std::string config;
  bool data_root_given = false;
  CLI::App app{"swimcap-server --check: what is wrong with this server machine before a session, and the fix"};
  app.add_option("--config", config, "server TOML file (as for swimcap-server)");
  app.add_option("--data-root", checks.data_root, "data root (default: the config's session.log_dir)")
      ->each([&](const std::string&) { data_root_given = true; });
  app.add_option("--write-test-mib", checks.write_test_mib, "fdatasync write test size (0 = skip)")
      ->check(CLI::Range(0, 4096));
  app.add_option("--take-minutes", checks.take_minutes, "take length whose logs must fit")->check(CLI::Range(1, 24 * 60));
  app.add_option("--reserve-mib", checks.reserve_mib, "free space that must remain")->check(CLI::NonNegativeNumber);
  app.add_flag("--require-clock", checks.require_clock, "an undisciplined clock is a failure");
  app.add_option("--rmem-max-path", checks.rmem_max_path, "test: file read as net.core.rmem_max");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    err << "swimcap-server --check: " << e.what() << "\n";
    return 2;
  }
  ServerOptions options;
  Status config_status;
  if (!config.empty()) config_status = LoadServerConfig(config, options);
  if (config_status) {
    config_status = options.Check();
    if (!config_status && !config.empty()) config_status = config_status.error().Context(config);
  }
  if (!data_root_given) checks.data_root = options.log_dir;
  // The log folder may not exist before the first start; check the nearest existing parent.
  std::filesystem::path root(checks.data_root);
  std::error_code ec;
  while (!root.empty() && root != root.root_path() && !std::filesystem::exists(root, ec)) root = root.parent_path();
  if (!root.empty()) checks.data_root = root.string();
  preflight::Report report;
  CheckServerSetup(options, config_status, report);
  out << report.ToText();
  const int machine = preflight::RunChecks(checks, out);
  return std::max(report.ExitCode(), machine);
}

}  // namespace swimcap::server
