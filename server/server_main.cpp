// swimcap-server: the session daemon (see server/session_server.h).
//   swimcap-server --config /etc/swimcap/server.toml [--flag overrides]
//   swimcap-server --check [--config ...]          preflight (server/server_check.h)
// systemd (Type=notify, deploy/systemd/swimcap-server.service): READY=1 once every socket
// listens, STATUS= with the take state, WATCHDOG=1 every half WatchdogSec while the io thread
// runs, RELOADING=1 on SIGHUP, STOPPING=1 on SIGINT/SIGTERM.
// SIGHUP re-reads the config file (then the command-line flags again on top): what can change
// live does, what needs a restart is logged by key; a bad file keeps the running config and
// the error names the file and line.
#include <csignal>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <memory>
#include <string_view>

#include <CLI/CLI.hpp>

#include "common/preflight/notify.h"
#include "proto/datagram.h"
#include "server/server_check.h"
#include "server/session_server.h"
// Operator console (server/console/): HTTP + WebSocket on console.listen.
#include "server/console/console_config.h"
#include "server/console/console_server.h"
#include "server/console/control_backend.h"

int main(int argc, char** argv) {
  using namespace swimcap;
  if (argc > 1 && std::string_view(argv[1]) == "--check") {
    return server::RunServerCheck(argc - 1, argv + 1, std::cout, std::cerr);
  }
  // Block the signals before any thread starts, so only the main loop below receives them.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);

  CLI::App app{"swimcap-server: node registry, take control, clock sync, triggers"};
  std::string config, key, key_file, token, token_file, session, output_root, log_dir, bind;
  std::vector<std::string> targets;
  int node_port = -1, clock_port = -1, control_port = -1;
  int lead_ms = -1, stop_timeout_ms = -1;
  app.add_option("--config", config, "server TOML file (deploy/config/server.example.toml)");
  app.add_option("--session", session, "session name (take folders <session>/<NNN>_<name>)");
  app.add_option("--node-output-root", output_root, "output root sent to nodes (absolute)");
  app.add_option("--log-dir", log_dir, "folder for session.jsonl and session manifests");
  app.add_option("--bind", bind, "address for node TCP and clock-sync UDP");
  app.add_option("--node-port", node_port, "TCP port for nodes");
  app.add_option("--clock-port", clock_port, "UDP port of the clock-sync responder");
  app.add_option("--control-port", control_port, "TCP port for swimcapctl (127.0.0.1)");
  app.add_option("--trigger-target", targets, "host:port for START/STOP datagrams (repeatable)");
  app.add_option("--key", key, "pre-shared key, hex:... or base64:...");
  app.add_option("--key-file", key_file, "file holding the pre-shared key");
  app.add_option("--token", token, "control token");
  app.add_option("--token-file", token_file, "file holding the control token");
  app.add_option("--lead-ms", lead_ms, "start/stop lead in ms (default 250)");
  app.add_option("--stop-ack-timeout-ms", stop_timeout_ms, "finish a take this long after T1");
  std::string console_listen, console_web_root;
  app.add_option("--console-listen", console_listen, "operator console host:port (also [console] listen)");
  app.add_option("--console-web-root", console_web_root, "folder with the console page (default: server/web)");
  CLI11_PARSE(app, argc, argv);

  auto read_file = [](const std::string& path, std::string& out) -> bool {
    std::FILE* f = std::fopen(path.c_str(), "r");
    if (!f) return false;
    char buf[4096];
    const std::size_t n = std::fread(buf, 1, sizeof buf, f);
    std::fclose(f);
    out.assign(buf, n);
    while (!out.empty() && (out.back() == '\n' || out.back() == '\r' || out.back() == ' ')) out.pop_back();
    return true;
  };

  // The config file, then the flags on top; the same again on every SIGHUP.
  auto build_options = [&](server::ServerOptions& options) -> Status {
    options = server::ServerOptions{};
    if (!config.empty()) SWIMCAP_RETURN_IF_ERROR(server::LoadServerConfig(config, options));
    if (!session.empty()) options.session_name = session;
    if (!output_root.empty()) options.node_output_root = output_root;
    if (!log_dir.empty()) options.log_dir = log_dir;
    if (!bind.empty()) options.bind_host = bind;
    if (node_port >= 0) options.node_port = static_cast<std::uint16_t>(node_port);
    if (clock_port >= 0) options.clock_port = static_cast<std::uint16_t>(clock_port);
    if (control_port >= 0) options.control_port = static_cast<std::uint16_t>(control_port);
    if (!targets.empty()) options.trigger_targets = targets;
    if (lead_ms >= 0) options.start_lead = options.stop_lead = Milliseconds(lead_ms);
    if (stop_timeout_ms >= 0) options.stop_ack_timeout = Milliseconds(stop_timeout_ms);
    std::string key_text = key, token_text = token;
    if (!key_file.empty() && !read_file(key_file, key_text)) {
      return MakeError(ErrorCode::kIo, "cannot read --key-file {}", key_file);
    }
    if (!key_text.empty()) {
      auto parsed = proto::ParseKey(key_text);
      if (!parsed) return parsed.error().Context("--key");
      options.key = *parsed;
    }
    if (!token_file.empty() && !read_file(token_file, token_text)) {
      return MakeError(ErrorCode::kIo, "cannot read --token-file {}", token_file);
    }
    if (!token_text.empty()) options.control_token = token_text;
    return OkStatus();
  };
  server::ServerOptions options;
  if (auto st = build_options(options); !st) {
    std::fprintf(stderr, "swimcap-server: %s\n", st.error().ToString().c_str());
    return 2;
  }

  server::SessionServer srv(options);
  if (auto st = srv.Start(); !st) {
    std::fprintf(stderr, "swimcap-server: %s\n", st.error().ToString().c_str());
    return 1;
  }
  std::fprintf(stderr, "swimcap-server: session '%s' nodes tcp:%u clock udp:%u control tcp:%u\n",
               options.session_name.c_str(), srv.node_port(), srv.clock_port(), srv.control_port());
  // ---- operator console: talks to the session only through the control channel --------------
  console::ConsoleOptions console_options;
  bool console_on = !console_listen.empty();
  if (!config.empty()) {
    auto configured = console::ConsoleConfigured(config);
    auto loaded = configured ? console::LoadConsoleConfig(config, console_options) : Status(configured.error());
    if (!loaded) {
      std::fprintf(stderr, "swimcap-server: %s\n", loaded.error().ToString().c_str());
      srv.Stop();
      return 2;
    }
    console_on = console_on || *configured;
  }
  std::unique_ptr<console::ControlChannelBackend> console_backend;
  std::unique_ptr<console::ConsoleServer> console_server;
  if (console_on) {
    if (!console_listen.empty()) console_options.listen = console_listen;
    if (!console_web_root.empty()) console_options.web_root = console_web_root;
    if (console_options.web_root.empty()) console_options.web_root = SWIMCAP_DEFAULT_WEB_ROOT;
    bool created = false;
    if (auto st = console::ResolveConsoleToken(console_options, options.log_dir, created); !st) {
      std::fprintf(stderr, "swimcap-server: console: %s\n", st.error().ToString().c_str());
      srv.Stop();
      return 2;
    }
    if (created) {
      std::fprintf(stderr, "swimcap-server: console login token (saved in %s/console.token): %s\n",
                   options.log_dir.c_str(), console_options.token.c_str());
    }
    console_backend = std::make_unique<console::ControlChannelBackend>(
        options.control_host == "0.0.0.0" ? "127.0.0.1" : options.control_host, srv.control_port(),
        options.control_token);
    console_server = std::make_unique<console::ConsoleServer>(console_options, *console_backend);
    if (auto st = console_server->Start(); !st) {
      std::fprintf(stderr, "swimcap-server: console: %s\n", st.error().ToString().c_str());
      srv.Stop();
      return 1;
    }
    std::fprintf(stderr, "swimcap-server: console http://%s/ (port %u)\n", console_options.listen.c_str(),
                 console_server->port());
  }
  // ---- systemd: ready, watchdog, status; SIGHUP reload; SIGINT/SIGTERM stop -----------------
  auto notify = [](const Status& st) {
    if (!st) std::fprintf(stderr, "swimcap-server: %s\n", st.error().ToString().c_str());
  };
  notify(preflight::NotifyReady(srv.StatusLine()));
  preflight::WatchdogPinger watchdog([&srv] { return srv.Healthy(); });
  std::string last_status = srv.StatusLine();
  for (;;) {
    const timespec wait = {1, 0};
    const int sig = sigtimedwait(&set, nullptr, &wait);
    if (sig == SIGINT || sig == SIGTERM) {
      std::fprintf(stderr, "swimcap-server: %s, stopping\n", sig == SIGINT ? "SIGINT" : "SIGTERM");
      break;
    }
    if (sig == SIGHUP) {
      notify(preflight::NotifyReloading());
      server::ServerOptions fresh;
      Status st = build_options(fresh);
      if (st) st = fresh.Check();
      if (!st) {
        std::fprintf(stderr, "swimcap-server: reload: %s; keeping the running configuration\n",
                     st.error().ToString().c_str());
        notify(preflight::NotifyReady("reload failed (see the journal); " + srv.StatusLine()));
        continue;
      }
      auto report = srv.Reload(fresh);
      if (!report) {
        std::fprintf(stderr, "swimcap-server: reload: %s\n", report.error().ToString().c_str());
      } else {
        std::fprintf(stderr, "swimcap-server: reloaded %s: %zu setting(s) applied, %zu need a restart\n",
                     config.empty() ? "(flags only)" : config.c_str(), report->applied.size(),
                     report->needs_restart.size());
        for (const auto& a : report->applied) std::fprintf(stderr, "swimcap-server:   applied %s\n", a.c_str());
        for (const auto& r : report->needs_restart) {
          std::fprintf(stderr, "swimcap-server:   needs a restart (ignored until then): %s\n", r.c_str());
        }
        if (console_on) std::fprintf(stderr, "swimcap-server:   [console] settings are read at start only\n");
      }
      notify(preflight::NotifyReady(srv.StatusLine()));
      continue;
    }
    if (const std::string line = srv.StatusLine(); line != last_status) {
      notify(preflight::NotifyStatus(line));
      last_status = line;
    }
  }
  notify(preflight::NotifyStopping());
  watchdog.Stop();
  if (console_server) console_server->Stop();
  srv.Stop();
  return 0;
}
