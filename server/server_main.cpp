// swimcap-server: the session daemon (see server/session_server.h).
//   swimcap-server --config /etc/swimcap/server.toml [--flag overrides]
#include <csignal>
#include <cstdio>
#include <memory>

#include <CLI/CLI.hpp>

#include "proto/datagram.h"
#include "server/session_server.h"
// Operator console (server/console/): HTTP + WebSocket on console.listen.
#include "server/console/console_config.h"
#include "server/console/console_server.h"
#include "server/console/control_backend.h"

int main(int argc, char** argv) {
  using namespace swimcap;
  // Block the stop signals before any thread starts, so SessionServer::Wait() gets them.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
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

  server::ServerOptions options;
  if (!config.empty()) {
    if (auto st = server::LoadServerConfig(config, options); !st) {
      std::fprintf(stderr, "swimcap-server: %s\n", st.error().ToString().c_str());
      return 2;
    }
  }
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
  if (!key_file.empty() && !read_file(key_file, key)) {
    std::fprintf(stderr, "swimcap-server: cannot read --key-file %s\n", key_file.c_str());
    return 2;
  }
  if (!key.empty()) {
    auto parsed = proto::ParseKey(key);
    if (!parsed) {
      std::fprintf(stderr, "swimcap-server: --key: %s\n", parsed.error().ToString().c_str());
      return 2;
    }
    options.key = *parsed;
  }
  if (!token_file.empty() && !read_file(token_file, token)) {
    std::fprintf(stderr, "swimcap-server: cannot read --token-file %s\n", token_file.c_str());
    return 2;
  }
  if (!token.empty()) options.control_token = token;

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
  srv.Wait();
  if (console_server) console_server->Stop();
  srv.Stop();
  return 0;
}
