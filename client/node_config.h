// The capture node's TOML config (deploy/config/node.example.toml documents every key),
// read with common/config.h: unknown keys and bad values are errors naming file, line, key.
#pragma once

#include <string>
#include <vector>

#include "capture/camera.h"
#include "capture/recording/camera_recorder.h"
#include "common/result.h"

namespace swimcap::client {

struct CameraConfig {
  std::string name;      ///< file names in the take folder start with it
  std::string backend;   ///< registry name: testpattern, sim, aravis, v4l2, dv1394
  std::string device;    ///< backend device id ("" = the first device the backend lists)
  capture::Format format;
  capture::DeviceOptions options;  ///< backend-specific, checked by the backend
  capture::recording::CameraRecorderOptions recording;  ///< node defaults + camera overrides
};

/// [session]: how `swimcap-client session` joins a swimcap-server (ignored by `record`).
/// Every key is optional; command-line flags override them.
struct SessionConfig {
  std::string server = "127.0.0.1";   ///< server IPv4 address, or "auto": find it by broadcast
  std::string discovery_broadcast = "255.255.255.255";  ///< where "auto" asks (client/session/discovery.h)
  std::uint16_t server_port = 7700;   ///< TCP, node control channel
  std::uint16_t clock_port = 7701;    ///< UDP, clock-sync responder
  std::string trigger_bind = "0.0.0.0";
  std::uint16_t trigger_port = 7702;  ///< UDP, START/STOP datagrams
  std::string key;                    ///< pre-shared key text (hex:/base64:), or
  std::string key_file;               ///< a file holding it (one line)
  std::uint32_t key_id = 1;
  Duration orphan_timeout = Seconds(60);  ///< stop a take this long after losing the server
  // Test and demo settings (ground truth on one machine; docs/protocol.md "Session by hand").
  Duration clock_offset{0};           ///< injected node clock offset
  double clock_drift_ppm = 0;         ///< injected node clock drift
  std::string truth_dir;              ///< clock ground truth per take ("" = none)
  std::string clock_step_file;        ///< test hook: +-N ms in this file steps the node clock
  std::string trigger_key;            ///< verify trigger datagrams with this key instead
  bool no_trigger = false;            ///< never listen for trigger datagrams
};

struct NodeConfig {
  std::string name;         ///< node folder name under every take (the node id in a session)
  std::string output_root;  ///< takes go to <output_root>/<take>/<name>/
  std::uint64_t reserve_mib = 512;  ///< free space a take must leave (pre-take check and low-space stop)
  std::vector<CameraConfig> cameras;
  SessionConfig session;
};

Result<NodeConfig> LoadNodeConfig(const std::string& path);
Result<NodeConfig> ParseNodeConfig(std::string_view text, const std::string& source);

}  // namespace swimcap::client
