// swimcap-server's session: accepts node connections (TCP, proto/ Envelope frames) and
// operator control connections (server/control_channel.h), keeps the node registry and
// the take state machine, schedules START/STOP (signed UDP trigger datagrams repeated,
// plus the same TakeCommand on every TCP connection), collects acks, writes the session
// log (JSONL) and each take's session manifest, and relays previews.
// docs/protocol.md "Session behaviour" describes the flow. One Asio io thread owns all
// state; the clock-sync responder runs on its own thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::server {

struct ServerOptions {
  std::string session_name = "session";  ///< take folders are <session>/<NNN>_<name>
  std::string node_output_root = "/var/lib/swimcap/takes";  ///< sent to nodes (NodeConfig)
  std::string log_dir = "/var/lib/swimcap/server";  ///< session log and session manifests
  std::string bind_host = "0.0.0.0";
  std::uint16_t node_port = 7700;       ///< TCP, nodes
  std::uint16_t clock_port = 7701;      ///< UDP, clock-sync responder
  std::string control_host = "127.0.0.1";
  std::uint16_t control_port = 7703;    ///< TCP, swimcapctl
  std::string control_token;            ///< required, >= 16 characters
  /// Where START/STOP datagrams go: broadcast ("10.77.0.255:7702") and/or unicast
  /// addresses (loopback test setups, one port per node).
  std::vector<std::string> trigger_targets = {"255.255.255.255:7702"};
  int trigger_repeats = 3;              ///< copies of each trigger datagram (1..10)
  Duration trigger_repeat_spacing = Milliseconds(5);
  Duration start_lead = Milliseconds(250);  ///< T0 = now + lead (scheduled mode)
  Duration stop_lead = Milliseconds(250);
  Duration stop_ack_timeout = Seconds(5);   ///< after T1: finish the take without the rest
  std::uint32_t key_id = 1;
  std::vector<std::uint8_t> key;        ///< pre-shared HMAC key (>= 16 bytes)
  std::uint32_t first_take_number = 1;

  Status Check() const;
};

/// Reads a server TOML file (deploy/config/server.example.toml) into `options`: only the
/// keys present override. Errors name the file and the key.
Status LoadServerConfig(const std::string& path, ServerOptions& options);

/// What a config reload (SIGHUP) did: settings taken over live, and settings that differ
/// from the running ones but only take effect after a restart (sockets, key, names).
struct ReloadReport {
  std::vector<std::string> applied;         ///< e.g. "trigger.start_lead_ms 250 -> 400"
  std::vector<std::string> needs_restart;   ///< e.g. "network.node_port 7700 -> 7710"
};

class SessionServer {
 public:
  explicit SessionServer(ServerOptions options);
  ~SessionServer();
  SessionServer(const SessionServer&) = delete;
  SessionServer& operator=(const SessionServer&) = delete;

  /// Binds every socket (errors name the port) and starts the io and clock threads.
  Status Start();
  /// Closes everything and joins the threads.
  void Stop();
  /// Blocks until Stop() or a SIGINT/SIGTERM.
  void Wait();

  /// Applies `options` (already Check()ed) to the running server on its io thread: trigger
  /// targets/repeats, start/stop leads and the stop-ack timeout change live; the rest
  /// is reported as needing a restart. Logged in the session log ("config_reloaded").
  Result<ReloadReport> Reload(const ServerOptions& options);
  /// True while the io thread keeps running its 1 s heartbeat (the systemd watchdog pings
  /// only while this holds).
  bool Healthy() const;
  /// One line for systemd's STATUS=: take state and connected/known nodes.
  std::string StatusLine() const;

  std::uint16_t node_port() const;
  std::uint16_t control_port() const;
  std::uint16_t clock_port() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace swimcap::server
