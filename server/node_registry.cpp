#include "server/node_registry.h"

#include <algorithm>

namespace swimcap::server {

const NodeRecord& NodeRegistry::Connect(const std::string& node_id, const std::string& host,
                                        const std::string& address,
                                        const std::string& software_version,
                                        std::vector<std::string> devices, SessionTime now) {
  NodeRecord& node = nodes_[node_id];
  if (node.connections == 0) node.first_seen = now;
  node.node_id = node_id;
  node.host = host;
  node.address = address;
  node.software_version = software_version;
  node.devices = std::move(devices);
  node.connected = true;
  node.connections += 1;
  node.last_seen = now;
  return node;
}

Status NodeRegistry::Disconnect(const std::string& node_id, SessionTime now) {
  auto it = nodes_.find(node_id);
  if (it == nodes_.end()) return MakeError(ErrorCode::kNotFound, "unknown node '{}'", node_id);
  it->second.connected = false;
  it->second.last_seen = now;
  return OkStatus();
}

Status NodeRegistry::UpdateStatus(const std::string& node_id, const NodeStatusUpdate& status,
                                  SessionTime now) {
  auto it = nodes_.find(node_id);
  if (it == nodes_.end()) return MakeError(ErrorCode::kNotFound, "unknown node '{}'", node_id);
  if (!it->second.connected) {
    return MakeError(ErrorCode::kState, "status from node '{}' which is not connected", node_id);
  }
  it->second.status = status;
  it->second.has_status = true;
  it->second.last_seen = now;
  return OkStatus();
}

Status NodeRegistry::Touch(const std::string& node_id, SessionTime now) {
  auto it = nodes_.find(node_id);
  if (it == nodes_.end()) return MakeError(ErrorCode::kNotFound, "unknown node '{}'", node_id);
  it->second.last_seen = now;
  return OkStatus();
}

const NodeRecord* NodeRegistry::Find(const std::string& node_id) const {
  auto it = nodes_.find(node_id);
  return it == nodes_.end() ? nullptr : &it->second;
}

std::vector<NodeRecord> NodeRegistry::Snapshot() const {
  std::vector<NodeRecord> out;
  out.reserve(nodes_.size());
  for (const auto& [id, node] : nodes_) out.push_back(node);
  return out;
}

std::vector<std::string> NodeRegistry::ConnectedIds() const {
  std::vector<std::string> out;
  for (const auto& [id, node] : nodes_) {
    if (node.connected) out.push_back(id);
  }
  return out;
}

std::vector<std::string> NodeRegistry::Silent(SessionTime now, Duration timeout) const {
  std::vector<std::string> out;
  for (const auto& [id, node] : nodes_) {
    if (node.connected && now - node.last_seen > timeout) out.push_back(id);
  }
  return out;
}

void AckTracker::Expect(std::uint64_t command_id, std::string what,
                        std::vector<std::string> nodes, SessionTime deadline) {
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  commands_[command_id] = Pending{std::move(what), std::move(nodes), deadline, {}};
}

void AckTracker::AddNode(std::uint64_t command_id, const std::string& node_id) {
  auto it = commands_.find(command_id);
  if (it == commands_.end()) return;
  auto& nodes = it->second.nodes;
  if (std::find(nodes.begin(), nodes.end(), node_id) == nodes.end()) {
    nodes.push_back(node_id);
    std::sort(nodes.begin(), nodes.end());
  }
}

Status AckTracker::Ack(std::uint64_t command_id, const std::string& node_id, AckRecord ack) {
  auto it = commands_.find(command_id);
  if (it == commands_.end()) {
    return MakeError(ErrorCode::kNotFound, "ack from '{}' for unknown command {}", node_id,
                     command_id);
  }
  Pending& pending = it->second;
  if (std::find(pending.nodes.begin(), pending.nodes.end(), node_id) == pending.nodes.end()) {
    return MakeError(ErrorCode::kInvalidArgument, "node '{}' was not sent command {} ({})",
                     node_id, command_id, pending.what);
  }
  if (pending.acks.count(node_id) != 0) {
    return MakeError(ErrorCode::kAlreadyExists, "node '{}' acked command {} twice", node_id,
                     command_id);
  }
  ack.late = pending.deadline.valid() && ack.received > pending.deadline;
  pending.acks.emplace(node_id, std::move(ack));
  return OkStatus();
}

bool AckTracker::Complete(std::uint64_t command_id) const {
  auto it = commands_.find(command_id);
  return it != commands_.end() && it->second.acks.size() == it->second.nodes.size();
}

std::vector<std::string> AckTracker::Missing(std::uint64_t command_id) const {
  std::vector<std::string> out;
  auto it = commands_.find(command_id);
  if (it == commands_.end()) return out;
  for (const auto& node : it->second.nodes) {
    if (it->second.acks.count(node) == 0) out.push_back(node);
  }
  return out;
}

std::vector<std::string> AckTracker::Failed(std::uint64_t command_id) const {
  std::vector<std::string> out;
  auto it = commands_.find(command_id);
  if (it == commands_.end()) return out;
  for (const auto& [node, ack] : it->second.acks) {
    if (!ack.ok) out.push_back(node);
  }
  return out;
}

std::vector<std::string> AckTracker::Late(std::uint64_t command_id) const {
  std::vector<std::string> out;
  auto it = commands_.find(command_id);
  if (it == commands_.end()) return out;
  for (const auto& [node, ack] : it->second.acks) {
    if (ack.late) out.push_back(node);
  }
  return out;
}

const std::map<std::string, AckRecord>* AckTracker::Acks(std::uint64_t command_id) const {
  auto it = commands_.find(command_id);
  return it == commands_.end() ? nullptr : &it->second.acks;
}

SessionTime AckTracker::Deadline(std::uint64_t command_id) const {
  auto it = commands_.find(command_id);
  return it == commands_.end() ? SessionTime::Invalid() : it->second.deadline;
}

}  // namespace swimcap::server
