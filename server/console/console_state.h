// The console's view of the session: the daemon's latest status and take list, the latest
// thumbnail per camera, derived health (drops rising, disk time left at the current write
// rate, sync uncertainty), alerts, whether Start is allowed, and the take log with the
// operator's notes. Filled by the poller (console_server.cpp) from a ConsoleBackend; read by
// HTTP handlers and WebSocket pushes. Thread-safe (one mutex; every call is short).
// Per-camera figures (fps, frames captured/written, drops by reason, writer queue) come from
// the daemon's status nodes[].cameras[] (StatusReport.cameras, cumulative since the camera
// opened); a take's per-camera frames and drops are the growth of those counters while it
// was the latest take (docs/console-api.md "The state message").
// Times: MonotonicTime of this host for ages and rates, RealtimeTime for note stamps.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/result.h"
#include "common/time.h"
#include "server/console/console_backend.h"

namespace swimcap::console {

struct StateOptions {
  /// Nodes that must be connected before Start (besides every node seen so far).
  std::vector<std::string> expected_nodes;
  /// A camera is "lost" when its last good thumbnail is older than this.
  Duration camera_live_timeout = Seconds(5);
  /// Alert when a node's clock offset uncertainty (+-) is above this, or it is unsynced.
  Duration max_sync_uncertainty = Milliseconds(2);
  /// Alert when a node's disk lasts less than this at its current write rate...
  Duration low_disk_time = Seconds(15 * 60);
  /// ...or has less than this many bytes free.
  std::uint64_t low_disk_bytes = std::uint64_t{2} << 30;
  /// Drops are "rising" (red) when the count grew within this window.
  Duration drops_window = Seconds(10);
  /// Notes and start overrides are appended to this JSONL file when not empty.
  std::string notes_file;

  Status Check() const;
};

/// "crawl7" -> "crawl8", "gait_09" -> "gait_10", "take" -> "take2", "" -> "take1".
std::string NextTakeName(const std::string& last);

class ConsoleState {
 public:
  explicit ConsoleState(StateOptions options);

  // ---- poller inputs ------------------------------------------------------------------
  void UpdateStatus(const nlohmann::json& status, MonotonicTime now);
  void UpdateStatusError(const Error& error, MonotonicTime now);
  void UpdateTakes(const nlohmann::json& takes);
  void UpdatePreview(Preview preview, MonotonicTime now);
  /// A failed thumbnail. kUnavailable ("not streaming": the node streams only while a take is
  /// armed) still proves the node answers for the camera, so it stays live (not streaming).
  void UpdatePreviewError(const std::string& camera, const Error& error, MonotonicTime now);
  /// "node/camera" of every camera of a connected node, sorted.
  std::vector<std::string> LiveNodeCameras() const;

  // ---- operator inputs ----------------------------------------------------------------
  /// Adds a note to take `take_id` ("" = the current take, else the last one).
  /// kInvalidArgument for empty or over-long (> 2000 bytes) text, kNotFound for no take.
  Result<nlohmann::json> AddNote(const std::string& take_id, const std::string& text,
                                 RealtimeTime now);
  /// Records that Start was forced past `blockers` (logged in the take log and notes file).
  void LogOverride(const std::string& take_id, const std::vector<std::string>& blockers,
                   const std::string& reason, RealtimeTime now);

  // ---- views --------------------------------------------------------------------------
  /// Reasons Start is not allowed now (empty = allowed): cameras not live, nodes missing,
  /// no nodes, daemon unreachable.
  std::vector<std::string> StartBlockers(MonotonicTime now) const;
  /// Full state for GET /api/state and the WebSocket "state" message (docs/console-api.md).
  nlohmann::json ToJson(MonotonicTime now) const;
  std::optional<Preview> LatestPreview(const std::string& camera) const;
  std::string session_name() const;

 private:
  struct NodeTrack {
    std::uint64_t last_dropped = 0;
    MonotonicTime drops_changed;
    std::uint64_t last_disk = 0;
    MonotonicTime disk_time;
    double disk_rate = 0;  ///< bytes/s being written (EWMA), >= 0
  };
  struct CameraTrack {
    Preview preview;
    MonotonicTime last_ok;      ///< last thumbnail
    MonotonicTime last_answer;  ///< last thumbnail or "not streaming" answer
    std::uint64_t seq = 0;  ///< thumbnail number (the page reloads the image when it changes)
    std::string last_error;
  };
  /// A camera's cumulative counters as last reported, or their growth within one take.
  struct CameraCounters {
    std::uint64_t captured = 0;
    std::uint64_t written = 0;
    std::uint64_t drops[4] = {0, 0, 0, 0};  ///< device_gap, queue_overflow, damaged, write_error
    std::uint64_t drops_total() const { return drops[0] + drops[1] + drops[2] + drops[3]; }
  };
  struct CameraStats {
    CameraCounters last;            ///< as last reported (cumulative)
    bool seen = false;
    MonotonicTime drops_changed;    ///< when the drop count last grew
    std::uint64_t drops_before_window = 0;  ///< total when the drops started rising
  };
  struct TakeCounters {
    std::map<std::string, CameraCounters> nodes;    ///< node -> growth (written, drops[0] = dropped)
    std::map<std::string, CameraCounters> cameras;  ///< "node/camera" -> growth
  };

  nlohmann::json AlertsLocked(MonotonicTime now) const;
  void CountCamerasLocked(const nlohmann::json& node, const std::string& node_id, TakeCounters* take,
                          bool take_current, MonotonicTime now);
  bool CameraDropsRisingLocked(const std::string& camera, MonotonicTime now) const;
  std::vector<std::string> StartBlockersLocked(MonotonicTime now) const;
  void AppendNotesFile(const nlohmann::json& entry) const;

  const StateOptions options_;
  mutable std::mutex mu_;
  nlohmann::json status_;          ///< last good status reply (null before the first)
  std::string status_error_;       ///< last poll error, empty when the last poll was good
  MonotonicTime status_time_;
  nlohmann::json takes_ = nlohmann::json::array();
  std::map<std::string, NodeTrack> nodes_;
  std::map<std::string, CameraTrack> cameras_;
  std::map<std::string, CameraStats> camera_stats_;    ///< by "node/camera"
  std::map<std::string, std::pair<std::uint64_t, std::uint64_t>> node_last_;  ///< node -> written, dropped
  std::map<std::string, TakeCounters> take_counters_;  ///< by take id
  std::string latest_take_;        ///< current take, else the last one that was current
  std::map<std::string, std::vector<nlohmann::json>> notes_;  ///< by take id
  std::string last_take_name_;
};

}  // namespace swimcap::console
