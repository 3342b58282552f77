// `swimcap-client session` / swimcap-client-session: a capture node joined to a swimcap-server session (the
// networked half of swimcap-client; h4a's `swimcap-client record` is the standalone half).
//   swimcap-client-session --node-id n1 --server 10.77.0.1 --key-file k --output-root /data
//       --camera cam0:0 --camera cam1:13.5 [--clock-offset-ms -37 --clock-drift-ppm 40]
#include <csignal>
#include <cstdio>
#include <fstream>

#include <CLI/CLI.hpp>

#include "client/session/node_session.h"
#include "client/session/session_command.h"
#include "proto/datagram.h"

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }
}  // namespace

int swimcap::session::RunSessionCommand(int argc, char** argv) {
  using namespace swimcap;
  CLI::App app{"swimcap-client session: capture node in a networked session"};
  session::NodeOptions o;
  std::string key, key_file, trigger_key, server_host = "127.0.0.1";
  std::vector<std::string> cams;
  double offset_ms = 0, drift_ppm = 0;
  int fps = 25, width = 160, height = 120;
  int server_port = 7700, clock_port = 7701, trigger_port = 7702, orphan_ms = 60000;
  app.add_option("--node-id", o.node_id, "node id ([A-Za-z0-9._-])")->required();
  app.add_option("--server", server_host, "server IPv4 address");
  app.add_option("--server-port", server_port, "server TCP port");
  app.add_option("--clock-port", clock_port, "server clock-sync UDP port");
  app.add_option("--trigger-port", trigger_port, "UDP port to receive START/STOP on");
  app.add_flag("--no-trigger", o.trigger_disabled, "test: do not listen for trigger datagrams");
  app.add_option("--key", key, "pre-shared key (hex:/base64:)");
  app.add_option("--key-file", key_file, "file holding the pre-shared key");
  app.add_option("--trigger-key", trigger_key, "test: verify triggers with this key instead");
  app.add_option("--output-root", o.output_root, "take folders go below this (default: server's)");
  app.add_option("--camera", cams, "sim camera id[:phase_ms] (repeatable)");
  app.add_option("--fps", fps, "sim camera frame rate");
  app.add_option("--width", width, "sim camera width");
  app.add_option("--height", height, "sim camera height");
  app.add_option("--clock-offset-ms", offset_ms, "test: inject a local clock offset");
  app.add_option("--clock-drift-ppm", drift_ppm, "test: inject a local clock drift");
  app.add_option("--truth-dir", o.truth_dir, "test: write ground-truth files here");
  app.add_option("--orphan-timeout-ms", orphan_ms, "stop a take this long after losing the server");
  CLI11_PARSE(app, argc, argv);

  if (!key_file.empty()) {
    std::ifstream in(key_file);
    if (!in || !std::getline(in, key)) {
      std::fprintf(stderr, "swimcap-client-session: cannot read --key-file %s\n", key_file.c_str());
      return 2;
    }
  }
  auto parsed = proto::ParseKey(key);
  if (!parsed) {
    std::fprintf(stderr, "swimcap-client-session: --key: %s\n", parsed.error().ToString().c_str());
    return 2;
  }
  o.key = *parsed;
  if (!trigger_key.empty()) {
    auto tk = proto::ParseKey(trigger_key);
    if (!tk) {
      std::fprintf(stderr, "swimcap-client-session: --trigger-key: %s\n", tk.error().ToString().c_str());
      return 2;
    }
    o.trigger_key = *tk;
  }
  o.server_host = server_host;
  o.server_port = static_cast<std::uint16_t>(server_port);
  o.clock_port = static_cast<std::uint16_t>(clock_port);
  o.trigger_port = static_cast<std::uint16_t>(trigger_port);
  o.orphan_timeout = Milliseconds(orphan_ms);
  o.clock.offset = Nanoseconds(static_cast<std::int64_t>(offset_ms * 1e6));
  o.clock.drift_ppm = drift_ppm;
  if (cams.empty()) cams = {"cam0"};
  for (const auto& c : cams) {
    session::SimClockCameraOptions cam;
    const auto colon = c.find(':');
    cam.id = c.substr(0, colon);
    if (colon != std::string::npos) {
      try {
        cam.phase = Nanoseconds(static_cast<std::int64_t>(std::stod(c.substr(colon + 1)) * 1e6));
      } catch (...) {
        std::fprintf(stderr, "swimcap-client-session: --camera %s: bad phase\n", c.c_str());
        return 2;
      }
    }
    cam.rate_num = fps;
    cam.width = width;
    cam.height = height;
    o.cameras.push_back(cam);
  }
  if (o.output_root.empty()) o.output_root = "";
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGPIPE, SIG_IGN);
  session::NodeSession node(o);
  if (auto st = node.Start(); !st) {
    std::fprintf(stderr, "swimcap-client-session: %s\n", st.error().ToString().c_str());
    return 1;
  }
  node.Run(g_stop);
  return 0;
}
