// Test-only: a ConsoleBackend with a scripted session (nodes, cameras, takes), thread-safe.
#pragma once

#include <mutex>
#include <string>
#include <vector>

#include "server/console/console_backend.h"

namespace swimcap::console::testing {

class FakeBackend : public ConsoleBackend {
 public:
  FakeBackend() {
    status_ = {{"ok", true}, {"session", "pool"}, {"state", "idle"}, {"session_ns", 5000000000LL},
               {"nodes", nlohmann::json::array({
                   {{"node", "n1"}, {"host", "lap1"}, {"connected", true}, {"devices", {"cam0", "cam1"}},
                    {"state", "idle"}, {"clock_synced", true}, {"clock_offset_ns", 1200000},
                    {"clock_uncertainty_ns", 150000}, {"disk_free_bytes", 500000000000ULL},
                    {"frames_written", 0}, {"frames_dropped", 0}, {"software_version", "0.1.0"}}})}};
  }
  Result<nlohmann::json> Snapshot() override {
    std::lock_guard lock(mu_);
    if (!reachable_) return MakeError(ErrorCode::kUnavailable, "connection refused");
    return status_;
  }
  Result<nlohmann::json> Takes() override {
    std::lock_guard lock(mu_);
    return nlohmann::json{{"ok", true}, {"takes", takes_}};
  }
  Result<nlohmann::json> Start(const std::string& name) override {
    std::lock_guard lock(mu_);
    started_.push_back(name);
    if (status_["state"] != "idle") return MakeError(ErrorCode::kState, "cannot arm: a take is recording");
    const std::string id = fmt::format("{:03d}", started_.size());
    status_["state"] = "recording";
    status_["take"] = {{"id", id}, {"name", name}, {"number", started_.size()}, {"t0_ns", 5250000000LL},
                       {"t1_ns", nullptr}, {"output_dir", "pool/" + id + "_" + name}};
    return nlohmann::json{{"ok", true}, {"take", id}, {"name", name}, {"t0_ns", 5250000000LL}};
  }
  Result<nlohmann::json> Stop() override {
    std::lock_guard lock(mu_);
    stops_++;
    if (status_["state"] != "recording") return MakeError(ErrorCode::kState, "cannot stop: no take is recording");
    auto take = status_["take"];
    take["t1_ns"] = 9250000000LL;
    take["outcome"] = "stopped";
    takes_.push_back(take);
    status_.erase("take");
    status_["state"] = "idle";
    return nlohmann::json{{"ok", true}, {"take", take}};
  }
  Result<nlohmann::json> Abort() override { return Stop(); }
  Result<Preview> GetPreview(const std::string& camera, std::uint32_t) override {
    std::lock_guard lock(mu_);
    previews_++;
    if (camera == dead_camera_) return MakeError(ErrorCode::kTimeout, "node did not answer");
    return Preview{camera, 64, 48, std::string("\xFF\xD8\xFF\xE0jpeg-of-") + camera};
  }

  void SetReachable(bool r) { std::lock_guard lock(mu_); reachable_ = r; }
  void SetDeadCamera(std::string c) { std::lock_guard lock(mu_); dead_camera_ = std::move(c); }
  std::vector<std::string> started() { std::lock_guard lock(mu_); return started_; }
  int stops() { std::lock_guard lock(mu_); return stops_; }
  int previews() { std::lock_guard lock(mu_); return previews_; }

 private:
  std::mutex mu_;
  nlohmann::json status_;
  nlohmann::json takes_ = nlohmann::json::array();
  bool reachable_ = true;
  std::string dead_camera_;
  std::vector<std::string> started_;
  int stops_ = 0;
  int previews_ = 0;
};

}  // namespace swimcap::console::testing
