// What the operator console needs from the session daemon, as a narrow interface so the
// HTTP/WebSocket layer is tested without sockets to a real server (a fake backend) and the
// daemon can satisfy it through its control channel (control_backend.h). Replies are the
// control channel's JSON (server/control_channel.h: {"ok": true, ...}); a failed call is an
// Error the console shows to the operator. Implementations must be callable from several
// threads at once (the poller and HTTP workers).
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::console {

/// One JPEG thumbnail of a camera.
struct Preview {
  std::string camera;      ///< "node/camera"
  std::uint32_t width = 0;   ///< of the JPEG
  std::uint32_t height = 0;
  std::string jpeg;        ///< JPEG bytes
};

class ConsoleBackend {
 public:
  virtual ~ConsoleBackend() = default;
  /// The control channel's "status" reply: session, state, nodes[], take.
  virtual Result<nlohmann::json> Snapshot() = 0;
  /// The control channel's "takes" reply: takes[] that ended.
  virtual Result<nlohmann::json> Takes() = 0;
  /// Arm and start a take (scheduled T0); the reply carries take, name, output_dir, t0_ns.
  virtual Result<nlohmann::json> Start(const std::string& take_name) = 0;
  /// Stop the recording take; returns when the take has finished (acks or timeout).
  virtual Result<nlohmann::json> Stop() = 0;
  virtual Result<nlohmann::json> Abort() = 0;
  /// A thumbnail at most `max_width` pixels wide. `camera` is "node/camera".
  virtual Result<Preview> GetPreview(const std::string& camera, std::uint32_t max_width) = 0;
};

}  // namespace swimcap::console
