// What the server knows about every capture node (DESIGN.md "Server"), and which nodes
// have acknowledged a take command. Pure bookkeeping over plain structs, so it is unit
// tested without sockets; the daemon fills it from Hello/StatusReport/TakeAck messages.
// Times are session time (the server's CLOCK_MONOTONIC). Not thread-safe: the server's
// io thread owns it.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::server {

/// One camera's counts as a node reports them (StatusReport.cameras: cumulative since the
/// camera was opened; TakeAck.cameras: the take's own counts).
struct CameraCounts {
  std::string camera_id;
  double fps = 0;                      ///< measured frame rate
  std::uint64_t frames_captured = 0;
  std::uint64_t frames_written = 0;    ///< safely on disk (damaged included)
  std::uint64_t drops_device_gap = 0;  ///< lost before the node saw them
  std::uint64_t drops_queue_overflow = 0;  ///< writer queue full
  std::uint64_t drops_damaged = 0;     ///< written, but incomplete/corrupt
  std::uint64_t drops_write_error = 0; ///< the writer failed to store them
  std::uint32_t queue_depth = 0;       ///< frames of the take not yet on disk
  std::uint32_t queue_capacity = 0;    ///< 0 = unknown
  std::string last_error;              ///< "" when healthy
  std::string state;                   ///< "ok", "lost" (the node reopens it) or "" (not reported)
  std::uint64_t reopens = 0;           ///< times the node reopened it after a loss

  std::uint64_t drops_total() const {
    return drops_device_gap + drops_queue_overflow + drops_damaged + drops_write_error;
  }
};

struct NodeStatusUpdate {
  std::string state;               ///< "idle", "armed", "recording", "stopping", "error"
  std::string take_id;             ///< empty when idle
  std::uint64_t disk_free_bytes = 0;
  bool clock_synced = false;
  Duration clock_offset{0};        ///< session - node monotonic
  Duration clock_uncertainty{0};   ///< +- bound on clock_offset
  std::uint64_t frames_written = 0;  ///< summed over the node's cameras
  std::uint64_t frames_dropped = 0;  ///< summed over cameras and drop reasons
  std::vector<CameraCounts> cameras; ///< per camera, in the node's order
};

struct NodeRecord {
  std::string node_id;
  std::string host;                ///< hostname from Hello
  std::string address;             ///< peer address of the TCP connection
  std::string software_version;
  std::vector<std::string> devices;  ///< device ids from Hello
  bool connected = false;
  std::uint32_t connections = 0;   ///< Hellos accepted for this id (1 = never reconnected)
  SessionTime first_seen;
  SessionTime last_seen;           ///< last message of any kind
  NodeStatusUpdate status;
  bool has_status = false;
};

class NodeRegistry {
 public:
  /// A node said Hello. A known id that is still marked connected replaces its old
  /// connection (a restarted node whose old TCP session was not yet noticed dead).
  /// Returns the record (connections > 1 means a reconnect).
  const NodeRecord& Connect(const std::string& node_id, const std::string& host,
                            const std::string& address, const std::string& software_version,
                            std::vector<std::string> devices, SessionTime now);
  /// The node's connection closed. kNotFound for an unknown id.
  Status Disconnect(const std::string& node_id, SessionTime now);
  /// kNotFound for an unknown id, kState if the node is not connected.
  Status UpdateStatus(const std::string& node_id, const NodeStatusUpdate& status,
                      SessionTime now);
  Status Touch(const std::string& node_id, SessionTime now);

  const NodeRecord* Find(const std::string& node_id) const;
  std::vector<NodeRecord> Snapshot() const;  ///< by node id
  std::vector<std::string> ConnectedIds() const;
  /// Connected nodes not heard from for longer than `timeout`.
  std::vector<std::string> Silent(SessionTime now, Duration timeout) const;
  std::size_t size() const { return nodes_.size(); }

 private:
  std::map<std::string, NodeRecord> nodes_;
};

/// One node's answer to a take command.
struct AckRecord {
  bool ok = false;
  std::string error;                 ///< when !ok
  SessionTime received;
  bool late = false;                 ///< received after the command's deadline
  std::optional<std::int64_t> first_kept_frame_ns;
  std::optional<std::int64_t> last_kept_frame_ns;
  std::vector<CameraCounts> cameras;  ///< STOP/ABORT: what each camera kept in the take
};

/// Which nodes have acknowledged which command (by TakeCommand.command_id).
class AckTracker {
 public:
  /// Starts waiting for `nodes` to ack `command_id` by `deadline` (for START: T0).
  void Expect(std::uint64_t command_id, std::string what, std::vector<std::string> nodes,
              SessionTime deadline);
  /// Adds a node to a command already expected (a node that joined late was told it).
  void AddNode(std::uint64_t command_id, const std::string& node_id);
  /// Records an ack. kNotFound for an unknown command, kInvalidArgument for a node that
  /// was not asked, kAlreadyExists for a second ack from the same node.
  Status Ack(std::uint64_t command_id, const std::string& node_id, AckRecord ack);

  bool Known(std::uint64_t command_id) const { return commands_.count(command_id) != 0; }
  /// Every expected node has acked (ok or not).
  bool Complete(std::uint64_t command_id) const;
  /// Expected nodes with no ack yet.
  std::vector<std::string> Missing(std::uint64_t command_id) const;
  /// Nodes that acked with ok == false, and nodes that acked after the deadline.
  std::vector<std::string> Failed(std::uint64_t command_id) const;
  std::vector<std::string> Late(std::uint64_t command_id) const;
  const std::map<std::string, AckRecord>* Acks(std::uint64_t command_id) const;
  SessionTime Deadline(std::uint64_t command_id) const;
  void Forget(std::uint64_t command_id) { commands_.erase(command_id); }

 private:
  struct Pending {
    std::string what;
    std::vector<std::string> nodes;
    SessionTime deadline;
    std::map<std::string, AckRecord> acks;
  };
  std::map<std::uint64_t, Pending> commands_;
};

}  // namespace swimcap::server
