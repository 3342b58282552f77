// `swimcap-client session` / swimcap-client-session: a capture node joined to a swimcap-server
// session (the networked half of swimcap-client; `swimcap-client record` is the standalone half).
//   swimcap-client session --config /etc/swimcap/node.toml [--server 10.77.0.1 --key-file k ...]
// The node config gives the node name (= node id), output root, recording options and the
// [[cameras]] (any backend of the capture registry), and an optional [session] table (server,
// ports, key, orphan timeout; test settings: injected clock offset/drift, truth dir). Flags
// override the file. docs/protocol.md "Starting a session by hand".
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <thread>

#include <CLI/CLI.hpp>

#include "client/node_config.h"
#include "client/session/discovery.h"
#include "client/session/node_session.h"
#include "client/session/session_command.h"
#include "common/preflight/notify.h"
#include "proto/datagram.h"

namespace {
std::atomic<bool> g_stop{false};
std::atomic<bool> g_hup{false};
void OnSignal(int) { g_stop = true; }
void OnHup(int) { g_hup = true; }

bool ReadKeyFile(const std::string& path, std::string& key) {
  std::ifstream in(path);
  return in && std::getline(in, key) && !key.empty();
}
}  // namespace

int swimcap::session::RunSessionCommand(int argc, char** argv) {
  using namespace swimcap;
  CLI::App app{"swimcap-client session: capture node in a networked session"};
  std::string config_path, node_id, server_host, key, key_file, trigger_key, output_root, truth_dir, clock_step_file;
  int server_port = -1, clock_port = -1, trigger_port = -1, orphan_ms = -1;
  double offset_ms = 0, drift_ppm = 0;
  bool offset_given = false, drift_given = false, no_trigger = false, open_only = false;
  app.add_option("--config", config_path, "node config (TOML): [node], [[cameras]], [session]")->required();
  app.add_option("--node-id", node_id, "node id (default: [node] name)");
  app.add_option("--server", server_host, "server IPv4 address, or 'auto' to find it by broadcast ([session] server)");
  app.add_option("--server-port", server_port, "server TCP port ([session] server_port)");
  app.add_option("--clock-port", clock_port, "server clock-sync UDP port ([session] clock_port)");
  app.add_option("--trigger-port", trigger_port, "UDP port to receive START/STOP on ([session] trigger_port)");
  app.add_flag("--no-trigger", no_trigger, "test: do not listen for trigger datagrams");
  app.add_option("--key", key, "pre-shared key (hex:/base64:) ([session] key)");
  app.add_option("--key-file", key_file, "file holding the pre-shared key ([session] key_file)");
  app.add_option("--trigger-key", trigger_key, "test: verify triggers with this key instead");
  app.add_option("--output-root", output_root, "take folders go below this (default: [node] output_root)");
  app.add_option("--clock-offset-ms", offset_ms, "test: inject a node clock offset ([session] clock_offset)")
      ->each([&](const std::string&) { offset_given = true; });
  app.add_option("--clock-drift-ppm", drift_ppm, "test: inject a node clock drift ([session] clock_drift_ppm)")
      ->each([&](const std::string&) { drift_given = true; });
  app.add_option("--truth-dir", truth_dir, "test: write clock ground truth here ([session] truth_dir)");
  app.add_option("--clock-step-file", clock_step_file,
                 "test hook: a file here holding +-N (ms) steps the node clock by it ([session] clock_step_file)");
  app.add_option("--orphan-timeout-ms", orphan_ms, "stop a take this long after losing the server");
  app.add_flag("--open-and-exit", open_only,
               "open every camera and exit (checks the cameras; builds the sim's pre-render cache)");
  CLI11_PARSE(app, argc, argv);

  auto fail = [](const std::string& what) {
    std::fprintf(stderr, "swimcap-client session: %s\n", what.c_str());
    return 2;
  };
  auto node = client::LoadNodeConfig(config_path);
  if (!node) return fail(node.error().ToString());
  const client::SessionConfig& sc = node->session;

  session::NodeOptions o;
  o.node_id = node_id.empty() ? node->name : node_id;
  o.server_host = server_host.empty() ? sc.server : server_host;
  o.server_port = static_cast<std::uint16_t>(server_port >= 0 ? server_port : sc.server_port);
  o.clock_port = static_cast<std::uint16_t>(clock_port >= 0 ? clock_port : sc.clock_port);
  o.trigger_bind = sc.trigger_bind;
  o.trigger_port = static_cast<std::uint16_t>(trigger_port >= 0 ? trigger_port : sc.trigger_port);
  o.trigger_disabled = no_trigger || sc.no_trigger;
  o.key_id = sc.key_id;
  o.output_root = output_root.empty() ? node->output_root : output_root;
  o.reserve_mib = node->reserve_mib;
  o.cameras = node->cameras;
  o.orphan_timeout = orphan_ms >= 0 ? Milliseconds(orphan_ms) : sc.orphan_timeout;
  o.clock.offset = offset_given ? Nanoseconds(static_cast<std::int64_t>(offset_ms * 1e6)) : sc.clock_offset;
  o.clock.drift_ppm = drift_given ? drift_ppm : sc.clock_drift_ppm;
  o.truth_dir = truth_dir.empty() ? sc.truth_dir : truth_dir;
  o.clock_step_file = clock_step_file.empty() ? sc.clock_step_file : clock_step_file;

  if (key.empty() && key_file.empty()) {
    key = sc.key;
    key_file = sc.key_file;
  }
  if (!key_file.empty() && !ReadKeyFile(key_file, key)) return fail("cannot read key file " + key_file);
  if (!open_only) {
    if (key.empty()) return fail(config_path + ": no key: set [session] key or key_file, or --key/--key-file");
    auto parsed = proto::ParseKey(key);
    if (!parsed) return fail("key: " + parsed.error().ToString());
    o.key = *parsed;
    if (trigger_key.empty()) trigger_key = sc.trigger_key;
    if (!trigger_key.empty()) {
      auto tk = proto::ParseKey(trigger_key);
      if (!tk) return fail("trigger key: " + tk.error().ToString());
      o.trigger_key = *tk;
    }
  } else {
    o.key.assign(proto::kMinKeyBytes, 0);  // not used: no session is joined
  }

  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGHUP, OnHup);
  std::signal(SIGPIPE, SIG_IGN);
  if (!open_only && o.server_host == "auto") {
    // Find the server by a signed broadcast (client/session/discovery.h), retrying until one
    // holding our key answers or we are told to stop.
    session::DiscoveryOptions d;
    d.broadcast = sc.discovery_broadcast;
    d.clock_port = o.clock_port;
    d.key_id = o.key_id;
    d.key = o.key;
    d.node_id = o.node_id;
    std::fprintf(stderr, "swimcap-client session: looking for the server (broadcast to %s:%u)\n", d.broadcast.c_str(),
                 o.clock_port);
    // systemd: READY after 20 s without an answer (and watchdog pings meanwhile), so a server
    // that is not up yet does not get the node killed and restarted in a loop.
    (void)preflight::NotifyStatus("looking for the server by broadcast");
    preflight::WatchdogPinger searching([] { return true; });
    d.max_wait = Seconds(20);
    Result<std::string> found = MakeError(ErrorCode::kUnavailable, "not searched");
    bool said_ready = false;
    for (;;) {
      found = session::DiscoverServer(d, g_stop);
      if (found || g_stop || found.error().code != ErrorCode::kTimeout) break;
      std::fprintf(stderr, "swimcap-client session: %s; still looking\n", found.error().message.c_str());
      if (!said_ready) {
        (void)preflight::NotifyReady("no server answered the discovery broadcast yet; still looking");
        said_ready = true;
      }
    }
    if (!found) {
      std::fprintf(stderr, "swimcap-client session: %s\n", found.error().ToString().c_str());
      return g_stop ? 0 : 1;
    }
    std::fprintf(stderr, "swimcap-client session: found the server at %s\n", found->c_str());
    o.server_host = *found;
  }
  session::NodeSession node_session(o);
  if (open_only) {
    if (auto st = node_session.OpenCamerasOnly(); !st) {
      std::fprintf(stderr, "swimcap-client session: %s\n", st.error().ToString().c_str());
      return 1;
    }
    std::fprintf(stderr, "swimcap-client session: opened %zu camera(s) of %s\n", o.cameras.size(), config_path.c_str());
    return 0;
  }
  if (auto st = node_session.Start(); !st) {
    std::fprintf(stderr, "swimcap-client session: %s\n", st.error().ToString().c_str());
    return 1;
  }
  // systemd (Type=notify): READY=1 once the server accepted our Hello, or after
  // `ready_grace` without a server (so an unreachable server at boot does not make systemd
  // kill and restart the node in a loop: it keeps retrying and says so in STATUS=);
  // STATUS= as it changes; WATCHDOG=1 while the session loop ticks; STOPPING=1 on a signal.
  preflight::WatchdogPinger watchdog([&node_session] { return node_session.Healthy(); });
  std::mutex notify_mu;
  std::condition_variable notify_cv;
  bool notify_done = false;
  std::thread notifier([&] {
    const MonotonicTime started = NowMonotonic();
    const Duration ready_grace = Seconds(20);
    bool ready = false;
    std::string last;
    std::unique_lock lock(notify_mu);
    while (!notify_done) {
      lock.unlock();
      if (g_hup.exchange(false)) {
        // The cameras and the session are opened once; re-reading them under a running take
        // is not safe. Say so instead of dying on SIGHUP's default action.
        std::fprintf(stderr,
                     "swimcap-client session: SIGHUP: %s is read at start only; nothing reloaded "
                     "(restart the node between takes to apply changes)\n",
                     config_path.c_str());
      }
      const std::string line = node_session.StatusLine();
      Status st;
      if (!ready && (node_session.counters().connects > 0 || NowMonotonic() - started > ready_grace)) {
        st = preflight::NotifyReady(line);
        ready = true;
      } else if (ready && line != last) {
        st = preflight::NotifyStatus(line);
      }
      if (!st) std::fprintf(stderr, "swimcap-client session: %s\n", st.error().ToString().c_str());
      last = line;
      lock.lock();
      notify_cv.wait_for(lock, std::chrono::milliseconds(200), [&] { return notify_done; });
    }
  });
  node_session.Run(g_stop);
  {
    std::lock_guard lock(notify_mu);
    notify_done = true;
  }
  notify_cv.notify_all();
  notifier.join();
  if (auto st = preflight::NotifyStopping(); !st) {
    std::fprintf(stderr, "swimcap-client session: %s\n", st.error().ToString().c_str());
  }
  watchdog.Stop();
  return 0;
}
