// The networked half of swimcap-client: one node's session with swimcap-server.
//
//  - TCP to the server (proto/ Envelope frames): Hello with the node's cameras, then a
//    StatusReport every second; TakeCommands (ARM/START/STOP/ABORT) answered by TakeAcks;
//    PreviewRequests answered with a downscaled JPEG (rate-limited per camera).
//    Reconnects with exponential backoff (200 ms .. 5 s) forever and says Hello again.
//  - Clock sync (client/clocksync/): continuous bursts; the mapping feeds the recorder.
//  - Trigger receiver: signed START/STOP datagrams (UDP broadcast or unicast), verified
//    (MAC, replay window, stale rule against the synced clock), rejections counted. The
//    UDP and TCP copies of a command share its command id, so it is applied once.
//  - Cameras: the node config's [[cameras]] (client/node_config.h), created through the
//    capture backend registry exactly as `swimcap-client record` does (sim, aravis, v4l2,
//    dv1394, testpattern), each wrapped in an ObservedCamera (node clock, live counts,
//    preview frames).
//  - Status: every second, per camera fps, frames captured/written, drops by reason and the
//    backlog not yet on disk (client/session/take_stats.h); the STOP ack carries each
//    camera's counts for the take.
//  - Recording: capture/recording TakeRecorder; cameras stream while armed and exactly
//    the frames with T0 <= session time < T1 are kept. A START that arrives after T0 (a
//    node that joined late, or an immediate-mode start) keeps frames from its arrival.
//  - A server that disappears mid-take does not stop the recording: the node stops at the
//    scheduled T1, or `orphan_timeout` after it lost the server, and tells the server
//    what it kept when it is back (acks for the take's commands on re-told state).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "client/clocksync/clock_sync_client.h"
#include "client/clocksync/local_clock.h"
#include "client/node_config.h"
#include "common/result.h"

namespace swimcap::session {

struct NodeOptions {
  std::string node_id = "node";
  std::string server_host = "127.0.0.1";
  std::uint16_t server_port = 7700;     ///< TCP
  std::uint16_t clock_port = 7701;      ///< UDP responder
  std::string trigger_bind = "0.0.0.0";
  std::uint16_t trigger_port = 7702;    ///< UDP, START/STOP datagrams
  bool trigger_disabled = false;        ///< test option: never listen for trigger datagrams
  std::uint32_t key_id = 1;
  std::vector<std::uint8_t> key;        ///< pre-shared key (>= 16 bytes)
  /// Trigger datagrams are accepted with this key only; tests give a node a wrong one.
  std::vector<std::uint8_t> trigger_key;  ///< empty = `key`
  std::string output_root;              ///< overrides the server's NodeConfig.output_root
  std::uint64_t reserve_mib = 512;      ///< free space a take must leave (node config)
  clocksync::LocalClockOptions clock;   ///< injected offset/drift (tests); identity otherwise
  std::vector<client::CameraConfig> cameras;  ///< from the node config's [[cameras]]
  Duration orphan_timeout = Seconds(60);  ///< stop a take this long after losing the server
  Duration status_period = Seconds(1);
  std::string truth_dir;                ///< clock ground truth per take, "" = none
  /// Test hook (fault matrix): while the node runs, a file here holding a signed number of
  /// milliseconds ("+1000", "-1000") steps the node's LocalClock by it at the next tick
  /// (every 50 ms) and is removed. "" = no hook. The clock sync must then detect the step.
  std::string clock_step_file;
  clocksync::ClockSyncOptions sync;     ///< server_host/port are filled from the above

  Status Check() const;
};

struct NodeCounters {
  std::uint64_t connects = 0;
  std::uint64_t triggers_accepted = 0;
  std::uint64_t triggers_applied = 0;   ///< the first copy of a command (UDP or TCP)
  proto::DatagramCounters trigger_verifier;
  std::uint64_t takes_finished = 0;
};

class NodeSession {
 public:
  explicit NodeSession(NodeOptions options);
  ~NodeSession();
  NodeSession(const NodeSession&) = delete;
  NodeSession& operator=(const NodeSession&) = delete;

  /// Creates and opens every camera (an error names the camera), starts clock sync and the
  /// trigger receiver.
  Status Start();
  /// Only creates and opens the cameras, then closes them: checks the camera config and
  /// builds what a backend prepares at Open() (e.g. the sim's pre-render cache).
  Status OpenCamerasOnly();
  /// Runs the server connection until `stop` becomes true (reconnecting as needed).
  void Run(const std::atomic<bool>& stop);
  NodeCounters counters() const;
  /// True while Run()'s loop keeps ticking (at least every 5 s); the systemd watchdog pings
  /// only while this holds.
  bool Healthy() const;
  /// One line for systemd's STATUS=: connection, take state, clock offset +- uncertainty.
  std::string StatusLine() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace swimcap::session
