// Test tool: the operator console over a scripted session instead of swimcap-server, so the
// browser test of the camera tiles (tests/console/tiles_test.sh) sees exactly known per-camera
// counts, drops and queue depths without waiting for real nodes to misbehave. The script:
// nodes n1 (cam0, cam1) and n2 (cam0); every camera writes 25 frames/s while a take is
// recording; n1/cam1 loses 2 frames/s to device sequence gaps and 1 every 2 s to writer
// queue overflow while recording (tile red, drops alert); n2/cam0 lost 4 frames to queue
// overflow before the console started (tile amber, no alert); n1/cam0 is clean. Start/Stop
// behave like the daemon's control channel (take ids 001.., STOP acks with frames written).
// Every camera reports a configured format (1920x1080 gray, 720x576 dv bottom-first,
// 1280x720 uyvy422 at 29.97) and serves a 320x240 thumbnail.
//   console_fake_session --token T --web-root server/web [--listen 127.0.0.1:0] [--jpeg FILE]
// Prints "console listening on 127.0.0.1:PORT" once ready; runs until SIGINT/SIGTERM.
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "server/console/console_server.h"

namespace swimcap::console {
namespace {

using nlohmann::json;

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

class ScriptedSession final : public ConsoleBackend {
 public:
  explicit ScriptedSession(std::string jpeg) : jpeg_(std::move(jpeg)), start_(NowMonotonic()) {}

  Result<json> Snapshot() override {
    std::lock_guard lock(mu_);
    Advance();
    json nodes = json::array();
    for (const std::string node : {"n1", "n2"}) {
      json cams = json::array();
      std::uint64_t written = 0, dropped = 0;
      for (const auto& [id, c] : cams_) {
        if (id.rfind(node + "/", 0) != 0) continue;
        const std::uint64_t total = c.gap + c.overflow;
        cams.push_back({{"camera", id.substr(node.size() + 1)}, {"fps", recording() ? 25.0 : 0.0},
                        {"frames_captured", c.written + total}, {"frames_written", c.written},
                        {"drops", {{"device_gap", c.gap}, {"queue_overflow", c.overflow}, {"damaged", 0},
                                   {"write_error", 0}, {"total", total}}},
                        {"queue_depth", recording() ? c.queue : 0}, {"queue_capacity", 64}, {"last_error", ""},
                        {"format", kFormats.at(id)}});
        written += c.written;
        dropped += total;
      }
      nodes.push_back({{"node", node}, {"host", node == "n1" ? "lap1" : "lap2"}, {"connected", true},
                       {"devices", node == "n1" ? json{"cam0", "cam1"} : json{"cam0"}},
                       {"state", recording() ? "recording" : "idle"}, {"clock_synced", true},
                       {"clock_offset_ns", node == "n1" ? 1200000 : -800000}, {"clock_uncertainty_ns", 150000},
                       {"disk_free_bytes", 400000000000ULL - written * 300000ULL}, {"frames_written", written},
                       {"frames_dropped", dropped}, {"software_version", "0.1.0"}, {"last_seen_ago_ms", 200},
                       {"cameras", cams}});
    }
    json j = {{"ok", true}, {"session", "pool"}, {"state", recording() ? "recording" : "idle"},
              {"session_ns", SessionNs()}, {"nodes", nodes}};
    if (recording()) j["take"] = current_;
    return j;
  }
  Result<json> Takes() override {
    std::lock_guard lock(mu_);
    return json{{"ok", true}, {"takes", finished_}};
  }
  Result<json> Start(const std::string& name) override {
    std::lock_guard lock(mu_);
    Advance();
    if (recording()) return MakeError(ErrorCode::kState, "cannot arm: take {} is recording", current_["id"].get<std::string>());
    const std::string id = fmt::format("{:03d}", finished_.size() + 1);
    const std::int64_t t0 = SessionNs() + 250000000;
    current_ = {{"id", id}, {"name", name}, {"number", finished_.size() + 1}, {"output_dir", "pool/" + id + "_" + name},
                {"mode", "scheduled"}, {"outcome", "recording"}, {"t0_ns", t0}, {"t1_ns", nullptr},
                {"frames_written", json::object()}, {"frames_written_total", 0}};
    at_start_.clear();
    for (const auto& [cam, c] : cams_) at_start_[cam.substr(0, cam.find('/'))] += c.written;
    return json{{"ok", true}, {"take", id}, {"name", name}, {"output_dir", current_["output_dir"]}, {"t0_ns", t0}};
  }
  Result<json> Stop() override {
    std::lock_guard lock(mu_);
    Advance();
    if (!recording()) return MakeError(ErrorCode::kState, "cannot stop: no take is recording");
    json take = current_;
    take["t1_ns"] = SessionNs();
    take["outcome"] = "stopped";
    std::map<std::string, std::uint64_t> now;
    for (const auto& [cam, c] : cams_) now[cam.substr(0, cam.find('/'))] += c.written;
    std::uint64_t total = 0;
    for (const auto& [node, frames] : now) {
      take["frames_written"][node] = frames - at_start_[node];
      total += frames - at_start_[node];
    }
    take["frames_written_total"] = total;
    finished_.push_back(take);
    current_ = nullptr;
    return json{{"ok", true}, {"take", take}};
  }
  Result<json> Abort() override { return Stop(); }
  Result<Preview> GetPreview(const std::string& camera, std::uint32_t) override {
    std::lock_guard lock(mu_);
    if (!cams_.count(camera)) return MakeError(ErrorCode::kNotFound, "no camera {}", camera);
    if (jpeg_.empty() || !recording()) return MakeError(ErrorCode::kUnavailable, "camera '{}' is not streaming", camera);
    return Preview{camera, 320, 240, jpeg_};
  }

 private:
  struct Cam {
    std::uint64_t written = 0, gap = 0, overflow = 0;
    std::uint32_t queue = 0;
  };
  bool recording() const { return current_.is_object(); }
  std::int64_t SessionNs() const { return 1000000000LL + (NowMonotonic() - start_).count(); }
  // Counters advance with wall time while a take records (25 fps; n1/cam1 drops as above).
  void Advance() {
    const MonotonicTime now = NowMonotonic();
    if (!last_.valid() || !recording()) {
      last_ = now;
      return;
    }
    accum_ += now - last_;
    last_ = now;
    while (accum_ >= Milliseconds(40)) {
      accum_ -= Milliseconds(40);
      ++ticks_;
      for (auto& [id, c] : cams_) ++c.written;
      if (ticks_ % 12 == 0) ++cams_["n1/cam1"].gap;        // 2 per second
      if (ticks_ % 50 == 0) ++cams_["n1/cam1"].overflow;   // 1 every 2 s
      cams_["n1/cam0"].queue = static_cast<std::uint32_t>(ticks_ % 4);
      cams_["n1/cam1"].queue = static_cast<std::uint32_t>(20 + ticks_ % 10);
      cams_["n2/cam0"].queue = 2;
    }
  }

  // Each camera's configured format as the daemon reports it (nodes[].cameras[].format):
  // none is the thumbnail's 320x240, so the tiles must show both apart.
  inline static const std::map<std::string, json> kFormats = {
      {"n1/cam0", {{"pixel_format", "gray"}, {"width", 1920}, {"height", 1080}, {"rate_num", 25}, {"rate_den", 1},
                   {"field_order", "progressive"}}},
      {"n1/cam1", {{"pixel_format", "dv"}, {"width", 720}, {"height", 576}, {"rate_num", 25}, {"rate_den", 1},
                   {"field_order", "bottom-first"}}},
      {"n2/cam0", {{"pixel_format", "uyvy422"}, {"width", 1280}, {"height", 720}, {"rate_num", 30000},
                   {"rate_den", 1001}, {"field_order", "progressive"}}},
  };
  std::mutex mu_;
  const std::string jpeg_;
  const MonotonicTime start_;
  MonotonicTime last_;
  Duration accum_{0};
  std::uint64_t ticks_ = 0;
  std::map<std::string, Cam> cams_ = {{"n1/cam0", {}}, {"n1/cam1", {}}, {"n2/cam0", {0, 0, 4, 0}}};
  std::map<std::string, std::uint64_t> at_start_;
  json current_ = nullptr;
  json finished_ = json::array();
};

int Main(int argc, char** argv) {
  CLI::App app{"operator console over a scripted session (test tool)"};
  ConsoleOptions o;
  o.listen = "127.0.0.1:0";
  std::string jpeg_path;
  app.add_option("--token", o.token, "console login token (>= 16 characters)")->required();
  app.add_option("--listen", o.listen, "host:port");
  app.add_option("--web-root", o.web_root, "folder with index.html, app.js, style.css (server/web)")->required();
  app.add_option("--jpeg", jpeg_path, "thumbnail served for every camera while recording");
  CLI11_PARSE(app, argc, argv);
  std::string jpeg;
  if (!jpeg_path.empty()) {
    std::ifstream in(jpeg_path, std::ios::binary);
    if (!in) {
      std::fprintf(stderr, "console_fake_session: cannot read --jpeg %s\n", jpeg_path.c_str());
      return 2;
    }
    jpeg.assign(std::istreambuf_iterator<char>(in), {});
  }
  o.status_period = Milliseconds(250);
  ScriptedSession session(std::move(jpeg));
  ConsoleServer server(o, session);
  if (auto st = server.Start(); !st) {
    std::fprintf(stderr, "console_fake_session: %s\n", st.error().ToString().c_str());
    return 1;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::printf("console listening on 127.0.0.1:%u\n", static_cast<unsigned>(server.port()));
  std::fflush(stdout);
  while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  server.Stop();
  return 0;
}

}  // namespace
}  // namespace swimcap::console

int main(int argc, char** argv) { return swimcap::console::Main(argc, argv); }
