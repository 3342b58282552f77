#include "server/console/console_state.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <fstream>

namespace swimcap::console {

using nlohmann::json;

namespace {

std::uint64_t U64(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number_integer()) return 0;
  if (it->is_number_unsigned()) return it->get<std::uint64_t>();
  const auto v = it->get<std::int64_t>();  // a parsed reply says unsigned; a built one may not
  return v > 0 ? static_cast<std::uint64_t>(v) : 0;
}
std::int64_t I64(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number_integer()) return 0;
  return it->get<std::int64_t>();
}
std::string Str(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_string()) return {};
  return it->get<std::string>();
}
bool Bool(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_boolean() && it->get<bool>();
}
double Num(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return 0;
  const double v = it->get<double>();
  return std::isfinite(v) && v > 0 ? v : 0;
}
// Growth of a cumulative counter; one that went down was reset and counts from zero.
std::uint64_t Growth(std::uint64_t before, std::uint64_t now) { return now >= before ? now - before : now; }
// The drop reasons of proto CameraStatus.drops (DropCounts), as the daemon names them.
constexpr std::array<const char*, 4> kDropReasons = {"device_gap", "queue_overflow", "damaged", "write_error"};
constexpr std::array<const char*, 4> kDropReasonText = {"device gap", "queue overflow", "damaged", "write error"};
// A status camera's id: "camera" (server/session_server.cpp CameraJson), else "camera_id".
std::string CameraName(const json& c) {
  if (!c.is_object()) return {};
  std::string id = Str(c, "camera");
  return id.empty() ? Str(c, "camera_id") : id;
}
// "10 device gap, 2 queue overflow" for the reasons that are not zero.
template <typename Counts>
std::string ReasonsText(const Counts& drops) {
  std::string out;
  for (std::size_t r = 0; r < kDropReasons.size(); ++r) {
    if (drops[r] == 0) continue;
    if (!out.empty()) out += ", ";
    out += std::to_string(drops[r]) + " " + kDropReasonText[r];
  }
  return out;
}

// A status camera's configured format ("format": pixel_format, width, height, rate_num,
// rate_den, field_order; the negotiated VideoFormat of the node's Hello), or null when the
// daemon does not report one or reports one that is not a usable format.
json FormatJson(const json& c) {
  const auto it = c.find("format");
  if (it == c.end() || !it->is_object()) return nullptr;
  const json& f = *it;
  const std::string pix = Str(f, "pixel_format");
  const std::uint64_t w = U64(f, "width"), h = U64(f, "height"), num = U64(f, "rate_num"), den = U64(f, "rate_den");
  if (pix.empty() || pix.size() > 32 || w == 0 || h == 0 || w > 65535 || h > 65535 || num == 0 || den == 0 ||
      num > 1000000 || den > 1000000) {
    return nullptr;
  }
  return {{"pixel_format", pix}, {"width", w}, {"height", h}, {"rate_num", num}, {"rate_den", den},
          {"fps", static_cast<double>(num) / static_cast<double>(den)}, {"field_order", Str(f, "field_order")}};
}

// The daemon's reply is trusted only as far as its shape: anything not an array is none.
const json& Array(const json& j, const char* key) {
  static const json empty = json::array();
  if (!j.is_object()) return empty;
  const auto it = j.find(key);
  return it != j.end() && it->is_array() ? *it : empty;
}

}  // namespace

Status StateOptions::Check() const {
  if (camera_live_timeout <= Duration(0)) {
    return MakeError(ErrorCode::kInvalidArgument, "console.camera_live_timeout_ms must be > 0");
  }
  if (max_sync_uncertainty <= Duration(0)) {
    return MakeError(ErrorCode::kInvalidArgument, "console.max_sync_uncertainty_us must be > 0");
  }
  if (drops_window <= Duration(0)) {
    return MakeError(ErrorCode::kInvalidArgument, "console.drops_window_ms must be > 0");
  }
  return OkStatus();
}

std::string NextTakeName(const std::string& last) {
  if (last.empty()) return "take1";
  std::size_t digits = 0;
  while (digits < last.size() && std::isdigit(static_cast<unsigned char>(last[last.size() - 1 - digits]))) ++digits;
  if (digits == 0 || digits > 9) return last.size() < 64 ? last + "2" : last;
  const std::string stem = last.substr(0, last.size() - digits);
  const std::string num = std::to_string(std::stoull(last.substr(last.size() - digits)) + 1);
  std::string padded = num.size() < digits ? std::string(digits - num.size(), '0') + num : num;
  std::string out = stem + padded;
  return out.size() <= 64 ? out : last;
}

ConsoleState::ConsoleState(StateOptions options) : options_(std::move(options)) {}

void ConsoleState::UpdateStatus(const json& status, MonotonicTime now) {
  std::lock_guard lock(mu_);
  status_ = status.is_object() ? status : json::object();
  status_error_.clear();
  status_time_ = now;
  for (const auto& n : Array(status_, "nodes")) {
    if (!n.is_object()) continue;
    const std::string id = Str(n, "node");
    if (id.empty()) continue;
    auto [it, fresh] = nodes_.try_emplace(id);
    NodeTrack& t = it->second;
    const std::uint64_t dropped = U64(n, "frames_dropped");
    if (fresh) {
      t.last_dropped = dropped;
    } else if (dropped > t.last_dropped) {
      t.drops_changed = now;
      t.last_dropped = dropped;
    }
    const std::uint64_t disk = U64(n, "disk_free_bytes");
    if (n.contains("disk_free_bytes")) {
      if (t.disk_time.valid() && now - t.disk_time >= Milliseconds(900)) {
        const double dt = ToSeconds(now - t.disk_time);
        const double rate = disk < t.last_disk ? static_cast<double>(t.last_disk - disk) / dt : 0.0;
        t.disk_rate = 0.7 * t.disk_rate + 0.3 * rate;
        t.last_disk = disk;
        t.disk_time = now;
      } else if (!t.disk_time.valid()) {
        t.last_disk = disk;
        t.disk_time = now;
      }
    }
  }
  // Per-take counters: the growth of every node's and camera's counters is credited to the
  // latest take. Drops count only while it is current; frames written also after it ended
  // (the last frames are flushed and reported after the daemon closed the take, and nodes
  // write nothing between takes). A counter that went down was reset (node restarted).
  const bool take_current = status_.contains("take") && status_["take"].is_object() &&
                            !Str(status_["take"], "id").empty();
  if (take_current) {
    latest_take_ = Str(status_["take"], "id");
    const std::string name = Str(status_["take"], "name");
    if (!name.empty()) last_take_name_ = name;
  }
  TakeCounters* take = latest_take_.empty() ? nullptr : &take_counters_[latest_take_];
  for (const auto& n : Array(status_, "nodes")) {
    if (!n.is_object()) continue;
    const std::string id = Str(n, "node");
    if (id.empty()) continue;
    const std::uint64_t written = U64(n, "frames_written"), dropped = U64(n, "frames_dropped");
    auto [it, fresh] = node_last_.try_emplace(id, written, dropped);
    if (take) {
      const std::uint64_t dw = fresh ? 0 : Growth(it->second.first, written);
      const std::uint64_t dd = fresh ? 0 : Growth(it->second.second, dropped);
      if (take_current || dw > 0) {
        CameraCounters& c = take->nodes[id];
        c.written += dw;
        if (take_current) c.drops[0] += dd;
      }
    }
    it->second = {written, dropped};
    CountCamerasLocked(n, id, take, take_current, now);
  }
}

void ConsoleState::CountCamerasLocked(const json& node, const std::string& node_id, TakeCounters* take,
                                      bool take_current, MonotonicTime now) {
  for (const auto& c : Array(node, "cameras")) {
    const std::string cam = CameraName(c);
    if (cam.empty()) continue;
    const std::string key = node_id + "/" + cam;
    const json& drops = c.contains("drops") && c["drops"].is_object() ? c["drops"] : json::object();
    CameraCounters cur;
    cur.captured = U64(c, "frames_captured");
    cur.written = U64(c, "frames_written");
    for (std::size_t r = 0; r < kDropReasons.size(); ++r) cur.drops[r] = U64(drops, kDropReasons[r]);
    CameraStats& st = camera_stats_[key];
    if (st.seen) {
      if (cur.drops_total() > st.last.drops_total()) st.drops_changed = now;
      if (take) {
        const std::uint64_t dw = Growth(st.last.written, cur.written);
        if (take_current || dw > 0) {
          CameraCounters& t = take->cameras[key];
          t.written += dw;
          if (take_current) {
            for (std::size_t r = 0; r < kDropReasons.size(); ++r) t.drops[r] += Growth(st.last.drops[r], cur.drops[r]);
          }
        }
      }
    } else if (take && take_current) {
      take->cameras.try_emplace(key);
    }
    st.last = cur;
    st.seen = true;
  }
}

bool ConsoleState::CameraDropsRisingLocked(const std::string& camera, MonotonicTime now) const {
  const auto it = camera_stats_.find(camera);
  return it != camera_stats_.end() && it->second.drops_changed.valid() &&
         now - it->second.drops_changed <= options_.drops_window;
}

void ConsoleState::UpdateStatusError(const Error& error, MonotonicTime now) {
  std::lock_guard lock(mu_);
  status_error_ = error.ToString();
  status_time_ = now;
}

void ConsoleState::UpdateTakes(const json& takes) {
  std::lock_guard lock(mu_);
  takes_ = json::array();
  for (const auto& t : Array(takes, "takes")) {
    if (t.is_object()) takes_.push_back(t);
  }
  if (!takes_.empty()) {
    const std::string name = Str(takes_.back(), "name");
    if (!name.empty() && !(status_.is_object() && status_.contains("take"))) last_take_name_ = name;
  }
}

void ConsoleState::UpdatePreview(Preview preview, MonotonicTime now) {
  std::lock_guard lock(mu_);
  CameraTrack& c = cameras_[preview.camera];
  c.preview = std::move(preview);
  c.last_ok = now;
  c.last_answer = now;
  c.seq++;
  c.last_error.clear();
}

void ConsoleState::UpdatePreviewError(const std::string& camera, const Error& error, MonotonicTime now) {
  std::lock_guard lock(mu_);
  CameraTrack& c = cameras_[camera];
  c.last_error = error.message;
  if (error.code == ErrorCode::kUnavailable) c.last_answer = now;
}

std::vector<std::string> ConsoleState::LiveNodeCameras() const {
  std::lock_guard lock(mu_);
  std::vector<std::string> out;
  for (const auto& n : Array(status_, "nodes")) {
    if (!n.is_object() || !Bool(n, "connected")) continue;
    for (const auto& d : Array(n, "devices")) {
      if (d.is_string()) out.push_back(Str(n, "node") + "/" + d.get<std::string>());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

Result<json> ConsoleState::AddNote(const std::string& take_id, const std::string& text, RealtimeTime now) {
  if (text.empty() || text.size() > 2000) {
    return MakeError(ErrorCode::kInvalidArgument, "note text must be 1..2000 bytes (got {})", text.size());
  }
  std::lock_guard lock(mu_);
  std::string id = take_id;
  if (id.empty() && status_.is_object() && status_.contains("take") && status_["take"].is_object()) {
    id = Str(status_["take"], "id");
  }
  if (id.empty() && !takes_.empty()) id = Str(takes_.back(), "id");
  bool known = status_.is_object() && status_.contains("take") && status_["take"].is_object() &&
               Str(status_["take"], "id") == id;
  for (const auto& t : takes_) known = known || Str(t, "id") == id;
  if (id.empty() || !known) {
    return MakeError(ErrorCode::kNotFound, "no take '{}' in this session", take_id.empty() ? "(current)" : take_id);
  }
  json note = {{"take", id}, {"kind", "note"}, {"text", text}, {"time_unix_ns", now.ns()}};
  notes_[id].push_back(note);
  AppendNotesFile(note);
  return note;
}

void ConsoleState::LogOverride(const std::string& take_id, const std::vector<std::string>& blockers,
                               const std::string& reason, RealtimeTime now) {
  std::lock_guard lock(mu_);
  json note = {{"take", take_id}, {"kind", "override"}, {"blockers", blockers},
               {"text", "started with override" + (reason.empty() ? std::string() : ": " + reason)},
               {"time_unix_ns", now.ns()}};
  notes_[take_id].push_back(note);
  AppendNotesFile(note);
}

void ConsoleState::AppendNotesFile(const json& entry) const {
  if (options_.notes_file.empty()) return;
  std::ofstream out(options_.notes_file, std::ios::app);
  out << entry.dump() << '\n';
}

std::vector<std::string> ConsoleState::StartBlockers(MonotonicTime now) const {
  std::lock_guard lock(mu_);
  return StartBlockersLocked(now);
}

std::vector<std::string> ConsoleState::StartBlockersLocked(MonotonicTime now) const {
  std::vector<std::string> out;
  if (!status_error_.empty() || !status_.is_object() || status_.empty()) {
    out.push_back("session server unreachable" + (status_error_.empty() ? "" : ": " + status_error_));
    return out;
  }
  const auto& nodes = Array(status_, "nodes");
  std::vector<std::string> seen;
  std::size_t cameras = 0;
  for (const auto& n : nodes) {
    if (!n.is_object()) continue;
    const std::string id = Str(n, "node");
    seen.push_back(id);
    if (!Bool(n, "connected")) {
      out.push_back("node " + id + " is not connected");
      continue;
    }
    for (const auto& d : Array(n, "devices")) {
      if (!d.is_string()) continue;
      ++cameras;
      const std::string cam = id + "/" + d.get<std::string>();
      const auto c = cameras_.find(cam);
      if (c == cameras_.end() || !c->second.last_answer.valid() || now - c->second.last_answer > options_.camera_live_timeout) {
        out.push_back("camera " + cam + " is not live");
      }
    }
  }
  for (const auto& e : options_.expected_nodes) {
    if (std::find(seen.begin(), seen.end(), e) == seen.end()) out.push_back("expected node " + e + " never connected");
  }
  if (cameras == 0 && out.empty()) out.push_back("no cameras connected");
  return out;
}

json ConsoleState::AlertsLocked(MonotonicTime now) const {
  json alerts = json::array();
  auto add = [&](const char* level, const std::string& kind, const std::string& text) {
    alerts.push_back({{"level", level}, {"kind", kind}, {"text", text}});
  };
  if (!status_error_.empty()) add("error", "server", "session server unreachable: " + status_error_);
  std::vector<std::string> seen;
  for (const auto& n : Array(status_, "nodes")) {
    if (!n.is_object()) continue;
    const std::string id = Str(n, "node");
    seen.push_back(id);
    if (!Bool(n, "connected")) {
      add("error", "node_missing", "node " + id + " is not connected");
      continue;
    }
    for (const auto& d : Array(n, "devices")) {
      if (!d.is_string()) continue;
      const std::string cam = id + "/" + d.get<std::string>();
      const auto c = cameras_.find(cam);
      if (c != cameras_.end() && c->second.last_answer.valid() && now - c->second.last_answer > options_.camera_live_timeout) {
        add("error", "camera_lost", "camera " + cam + " has not answered for " +
                                        std::to_string((now - c->second.last_answer).count() / 1000000000) + " s");
      }
    }
    const auto t = nodes_.find(id);
    const bool per_camera = n.contains("cameras") && n["cameras"].is_array();
    if (!per_camera && t != nodes_.end() && t->second.drops_changed.valid() &&
        now - t->second.drops_changed <= options_.drops_window) {
      add("error", "drops", "node " + id + " is dropping frames (" + std::to_string(t->second.last_dropped) + " so far)");
    }
    for (const auto& c : Array(n, "cameras")) {
      const std::string cam = CameraName(c);
      if (cam.empty()) continue;
      const std::string key = id + "/" + cam;
      const auto cs = camera_stats_.find(key);
      if (cs != camera_stats_.end() && CameraDropsRisingLocked(key, now)) {
        add("error", "drops", "camera " + key + " is dropping frames: " + std::to_string(cs->second.last.drops_total()) +
                                  " so far (" + ReasonsText(cs->second.last.drops) + ")");
      }
      if (const std::string err = Str(c, "last_error"); !err.empty()) add("error", "camera_error", "camera " + key + ": " + err);
      const std::uint64_t depth = U64(c, "queue_depth"), capacity = U64(c, "queue_capacity");
      if (capacity > 0 && depth * 4 >= capacity * 3) {
        add("warning", "queue", "camera " + key + " writer queue " + std::to_string(depth) + "/" +
                                    std::to_string(capacity) + " full: the disk is not keeping up");
      }
    }
    if (n.contains("clock_synced")) {
      if (!Bool(n, "clock_synced")) {
        add("warning", "sync", "node " + id + " clock is not synced yet");
      } else if (I64(n, "clock_uncertainty_ns") > options_.max_sync_uncertainty.count()) {
        add("warning", "sync", "node " + id + " clock uncertainty +-" +
                                   std::to_string(I64(n, "clock_uncertainty_ns") / 1000) + " us is above the limit");
      }
    }
    if (n.contains("disk_free_bytes")) {
      const std::uint64_t free = U64(n, "disk_free_bytes");
      const double rate = t != nodes_.end() ? t->second.disk_rate : 0.0;
      if (free < options_.low_disk_bytes) {
        add("error", "disk", "node " + id + " has only " + std::to_string(free >> 20) + " MiB free");
      } else if (rate > 1.0 && static_cast<double>(free) / rate < ToSeconds(options_.low_disk_time)) {
        add("warning", "disk", "node " + id + " disk full in " +
                                   std::to_string(static_cast<long long>(static_cast<double>(free) / rate / 60)) + " min");
      }
    }
  }
  for (const auto& e : options_.expected_nodes) {
    if (std::find(seen.begin(), seen.end(), e) == seen.end()) add("error", "node_missing", "expected node " + e + " never connected");
  }
  return alerts;
}

json ConsoleState::ToJson(MonotonicTime now) const {
  std::lock_guard lock(mu_);
  json out = {{"type", "state"}};
  out["server_reachable"] = status_error_.empty() && status_.is_object() && !status_.empty();
  out["server_error"] = status_error_;
  out["session"] = Str(status_, "session");
  out["take_state"] = status_.is_object() && status_.contains("state") ? Str(status_, "state") : "unknown";
  out["session_ns"] = I64(status_, "session_ns");
  out["status_age_ms"] = status_time_.valid() ? (now - status_time_).count() / 1000000 : -1;
  json nodes = json::array();
  for (const auto& n : Array(status_, "nodes")) {
    if (!n.is_object()) continue;
    const std::string id = Str(n, "node");
    json node = {{"node", id}, {"host", Str(n, "host")}, {"connected", Bool(n, "connected")},
                 {"state", Str(n, "state")}, {"software_version", Str(n, "software_version")},
                 {"clock_synced", Bool(n, "clock_synced")}, {"clock_offset_ns", I64(n, "clock_offset_ns")},
                 {"clock_uncertainty_ns", I64(n, "clock_uncertainty_ns")},
                 {"disk_free_bytes", U64(n, "disk_free_bytes")},
                 {"frames_written", U64(n, "frames_written")}, {"frames_dropped", U64(n, "frames_dropped")},
                 {"last_seen_ago_ms", I64(n, "last_seen_ago_ms")}};
    const auto t = nodes_.find(id);
    const double rate = t != nodes_.end() ? t->second.disk_rate : 0.0;
    node["disk_write_bytes_per_s"] = static_cast<std::int64_t>(rate);
    node["disk_seconds_left"] = rate > 1.0 ? json(static_cast<std::int64_t>(static_cast<double>(U64(n, "disk_free_bytes")) / rate)) : json(nullptr);
    node["drops_rising"] = t != nodes_.end() && t->second.drops_changed.valid() && now - t->second.drops_changed <= options_.drops_window;
    // Cameras named in Hello (devices) and, after them, any the status reports besides.
    std::vector<std::string> names;
    for (const auto& d : Array(n, "devices")) {
      if (d.is_string()) names.push_back(d.get<std::string>());
    }
    std::map<std::string, const json*> reported;
    for (const auto& c : Array(n, "cameras")) {
      const std::string cam = CameraName(c);
      if (cam.empty() || reported.count(cam)) continue;
      reported[cam] = &c;
      if (std::find(names.begin(), names.end(), cam) == names.end()) names.push_back(cam);
    }
    json cams = json::array();
    for (const std::string& name : names) {
      const std::string cam = id + "/" + name;
      json c = {{"id", cam}, {"camera", name}, {"node", id}};
      const auto ct = cameras_.find(cam);
      const bool have = ct != cameras_.end() && ct->second.last_ok.valid();
      c["live"] = Bool(n, "connected") && ct != cameras_.end() && ct->second.last_answer.valid() &&
                  now - ct->second.last_answer <= options_.camera_live_timeout;
      c["streaming"] = Bool(n, "connected") && have && now - ct->second.last_ok <= options_.camera_live_timeout;
      c["thumb_seq"] = have ? ct->second.seq : 0;
      c["thumb_width"] = have ? ct->second.preview.width : 0;
      c["thumb_height"] = have ? ct->second.preview.height : 0;
      c["thumb_age_ms"] = have ? json((now - ct->second.last_ok).count() / 1000000) : json(nullptr);
      c["error"] = ct != cameras_.end() ? ct->second.last_error : "";
      const auto rep = reported.find(name);
      c["format"] = rep != reported.end() ? FormatJson(*rep->second) : json(nullptr);
      const auto cs = camera_stats_.find(cam);
      if (rep != reported.end() && cs != camera_stats_.end()) {
        const json& r = *rep->second;
        const CameraCounters& k = cs->second.last;
        json by_reason = json::object();
        for (std::size_t i = 0; i < kDropReasons.size(); ++i) by_reason[kDropReasons[i]] = k.drops[i];
        c["stats"] = {{"fps", Num(r, "fps")}, {"frames_captured", k.captured}, {"frames_written", k.written},
                      {"drops", by_reason}, {"drops_total", k.drops_total()}, {"drops_text", ReasonsText(k.drops)},
                      {"queue_depth", U64(r, "queue_depth")}, {"queue_capacity", U64(r, "queue_capacity")},
                      {"last_error", Str(r, "last_error")}};
        const bool rising = CameraDropsRisingLocked(cam, now);
        c["drops_rising"] = rising;
        c["drop_level"] = rising ? "rising" : k.drops_total() > 0 ? "dropped" : "none";
      } else {
        c["stats"] = nullptr;
        c["drops_rising"] = false;
        c["drop_level"] = "none";
      }
      cams.push_back(c);
    }
    node["cameras"] = cams;
    nodes.push_back(node);
  }
  out["nodes"] = nodes;
  out["alerts"] = AlertsLocked(now);
  const auto blockers = StartBlockersLocked(now);
  out["start_blockers"] = blockers;
  out["can_start"] = blockers.empty() && Str(status_, "state") == "idle";
  out["next_take_name"] = NextTakeName(last_take_name_);
  // The take log: finished takes, then the current one.
  auto log_entry = [&](const json& t, bool current) {
    json e = t;
    e["current"] = current;
    const std::string id = Str(t, "id");
    const std::int64_t t0 = I64(t, "t0_ns"), t1 = I64(t, "t1_ns");
    e["duration_ns"] = t0 != 0 && t1 > t0 ? json(t1 - t0) : json(nullptr);
    // Per node: the frames each node acknowledged on disk at STOP when the daemon has them
    // (take.frames_written), else the growth seen in status reports; per camera: growth.
    const json& acked = t.contains("frames_written") && t["frames_written"].is_object() ? t["frames_written"]
                                                                                         : json::object();
    json per_node = json::object();
    json per_camera = json::object();
    if (const auto c = take_counters_.find(id); c != take_counters_.end()) {
      for (const auto& [node, k] : c->second.nodes) {
        per_node[node] = {{"frames", k.written}, {"drops", k.drops[0]}, {"frames_acked", false}};
      }
      for (const auto& [cam, k] : c->second.cameras) {
        json by_reason = json::object();
        for (std::size_t i = 0; i < kDropReasons.size(); ++i) by_reason[kDropReasons[i]] = k.drops[i];
        per_camera[cam] = {{"frames", k.written}, {"drops", k.drops_total()}, {"drops_by_reason", by_reason},
                           {"drops_text", ReasonsText(k.drops)}};
      }
    }
    for (const auto& [node, frames] : acked.items()) {
      if (!frames.is_number_integer() || frames.get<std::int64_t>() < 0) continue;
      json& pn = per_node[node];
      if (!pn.contains("drops")) pn["drops"] = 0;
      pn["frames"] = U64(acked, node.c_str());
      pn["frames_acked"] = true;
    }
    e["nodes"] = per_node;
    e["cameras"] = per_camera;
    const auto nt = notes_.find(id);
    e["notes"] = nt != notes_.end() ? json(nt->second) : json::array();
    return e;
  };
  json log = json::array();
  for (const auto& t : takes_) log.push_back(log_entry(t, false));
  if (status_.is_object() && status_.contains("take") && status_["take"].is_object()) {
    out["take"] = log_entry(status_["take"], true);
    log.push_back(out["take"]);
  } else {
    out["take"] = nullptr;
  }
  out["take_log"] = log;
  return out;
}

std::optional<Preview> ConsoleState::LatestPreview(const std::string& camera) const {
  std::lock_guard lock(mu_);
  const auto c = cameras_.find(camera);
  if (c == cameras_.end() || !c->second.last_ok.valid()) return std::nullopt;
  return c->second.preview;
}

std::string ConsoleState::session_name() const {
  std::lock_guard lock(mu_);
  return Str(status_, "session");
}

}  // namespace swimcap::console
