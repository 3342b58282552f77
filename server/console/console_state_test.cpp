// ConsoleState: derived health (drops rising, disk rate, sync, lost cameras), Start
// blockers, the take log, and tolerance of odd daemon replies.
#include "server/console/console_state.h"

#include <atomic>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace swimcap::console {
namespace {

using nlohmann::json;

json Node(const std::string& id, bool connected, std::uint64_t dropped = 0, std::uint64_t disk = 500ULL << 30,
          std::int64_t unc_ns = 100000, bool synced = true) {
  return {{"node", id}, {"connected", connected}, {"devices", {"cam0"}}, {"state", "idle"},
          {"clock_synced", synced}, {"clock_offset_ns", 0}, {"clock_uncertainty_ns", unc_ns},
          {"disk_free_bytes", disk}, {"frames_written", 0}, {"frames_dropped", dropped}};
}
json Status(json nodes, const std::string& state = "idle") {
  return {{"ok", true}, {"session", "pool"}, {"state", state}, {"session_ns", 1}, {"nodes", std::move(nodes)}};
}
bool HasAlert(const json& st, const std::string& kind) {
  for (const auto& a : st["alerts"]) if (a["kind"] == kind) return true;
  return false;
}
Preview Thumb(const std::string& cam) { return Preview{cam, 64, 48, "\xFF\xD8jpeg"}; }

TEST(NextTakeName, IncrementsTrailingNumber) {
  EXPECT_EQ(NextTakeName(""), "take1");
  EXPECT_EQ(NextTakeName("crawl7"), "crawl8");
  EXPECT_EQ(NextTakeName("gait_09"), "gait_10");
  EXPECT_EQ(NextTakeName("gait_99"), "gait_100");
  EXPECT_EQ(NextTakeName("take"), "take2");
  EXPECT_EQ(NextTakeName("a1234567890"), "a12345678902");  // too many digits: append instead
  EXPECT_EQ(NextTakeName(std::string(64, 'x')), std::string(64, 'x'));
}

TEST(ConsoleState, CamerasAreLiveOnlyWithFreshThumbnails) {
  StateOptions o;
  o.camera_live_timeout = Milliseconds(500);
  ConsoleState s(o);
  const MonotonicTime t0 = NowMonotonic();
  EXPECT_FALSE(s.StartBlockers(t0).empty());  // nothing heard yet: daemon unreachable
  s.UpdateStatus(Status({Node("n1", true), Node("n2", true)}), t0);
  EXPECT_EQ(s.StartBlockers(t0).size(), 2u);
  s.UpdatePreview(Thumb("n1/cam0"), t0);
  s.UpdatePreview(Thumb("n2/cam0"), t0);
  EXPECT_TRUE(s.StartBlockers(t0).empty());
  json st = s.ToJson(t0);
  EXPECT_TRUE(st["can_start"].get<bool>());
  EXPECT_TRUE(st["nodes"][0]["cameras"][0]["live"].get<bool>());
  EXPECT_EQ(st["nodes"][0]["cameras"][0]["thumb_seq"], 1);
  // n2's camera stops sending pictures.
  const MonotonicTime t1 = t0 + Milliseconds(900);
  s.UpdatePreview(Thumb("n1/cam0"), t1);
  const auto blockers = s.StartBlockers(t1);
  ASSERT_EQ(blockers.size(), 1u);
  EXPECT_NE(blockers[0].find("n2/cam0"), std::string::npos);
  st = s.ToJson(t1);
  EXPECT_FALSE(st["can_start"].get<bool>());
  EXPECT_TRUE(HasAlert(st, "camera_lost"));
}

TEST(ConsoleState, NotStreamingAnswerIsReadyButATimeoutIsNot) {
  StateOptions o;
  o.camera_live_timeout = Milliseconds(500);
  ConsoleState s(o);
  const MonotonicTime t = NowMonotonic();
  s.UpdateStatus(Status({Node("n1", true), Node("n2", true)}), t);
  // Nodes stream only while armed: "not streaming" proves the camera is there.
  s.UpdatePreviewError("n1/cam0", MakeError(ErrorCode::kUnavailable, "camera 'cam0' is not streaming"), t);
  s.UpdatePreviewError("n2/cam0", MakeError(ErrorCode::kTimeout, "node did not answer"), t);
  const auto blockers = s.StartBlockers(t);
  ASSERT_EQ(blockers.size(), 1u);
  EXPECT_NE(blockers[0].find("n2/cam0"), std::string::npos);
  const json st = s.ToJson(t);
  EXPECT_TRUE(st["nodes"][0]["cameras"][0]["live"].get<bool>());
  EXPECT_FALSE(st["nodes"][0]["cameras"][0]["streaming"].get<bool>());
  EXPECT_FALSE(st["nodes"][1]["cameras"][0]["live"].get<bool>());
  EXPECT_EQ(st["nodes"][1]["cameras"][0]["error"], "node did not answer");
}

TEST(ConsoleState, MissingNodesBlockAndAlert) {
  StateOptions o;
  o.expected_nodes = {"n1", "n3"};
  ConsoleState s(o);
  const MonotonicTime t = NowMonotonic();
  s.UpdateStatus(Status({Node("n1", true), Node("n2", false)}), t);
  s.UpdatePreview(Thumb("n1/cam0"), t);
  const auto blockers = s.StartBlockers(t);
  ASSERT_EQ(blockers.size(), 2u);
  EXPECT_NE(blockers[0].find("n2"), std::string::npos);
  EXPECT_NE(blockers[1].find("n3"), std::string::npos);
  const json st = s.ToJson(t);
  int missing = 0;
  for (const auto& a : st["alerts"]) missing += a["kind"] == "node_missing";
  EXPECT_EQ(missing, 2);
}

TEST(ConsoleState, DropsRisingThenCalm) {
  StateOptions o;
  o.drops_window = Seconds(2);
  ConsoleState s(o);
  const MonotonicTime t = NowMonotonic();
  s.UpdateStatus(Status({Node("n1", true, 5)}), t);  // drops from before the console started
  EXPECT_FALSE(s.ToJson(t)["nodes"][0]["drops_rising"].get<bool>());
  s.UpdateStatus(Status({Node("n1", true, 9)}), t + Seconds(1));
  json st = s.ToJson(t + Seconds(1));
  EXPECT_TRUE(st["nodes"][0]["drops_rising"].get<bool>());
  EXPECT_TRUE(HasAlert(st, "drops"));
  s.UpdateStatus(Status({Node("n1", true, 9)}), t + Seconds(4));
  st = s.ToJson(t + Seconds(4));
  EXPECT_FALSE(st["nodes"][0]["drops_rising"].get<bool>());
  EXPECT_FALSE(HasAlert(st, "drops"));
}

TEST(ConsoleState, DiskTimeLeftFromWriteRate) {
  StateOptions o;
  o.low_disk_time = Seconds(600);
  o.low_disk_bytes = 1ULL << 20;
  ConsoleState s(o);
  const MonotonicTime t = NowMonotonic();
  const std::uint64_t start = 10ULL << 30;
  s.UpdateStatus(Status({Node("n1", true, 0, start)}), t);
  EXPECT_TRUE(s.ToJson(t)["nodes"][0]["disk_seconds_left"].is_null());
  // 50 MB/s for 10 s: the EWMA converges toward 50 MB/s.
  for (int i = 1; i <= 10; ++i) {
    s.UpdateStatus(Status({Node("n1", true, 0, start - static_cast<std::uint64_t>(i) * 50000000ULL)}), t + Seconds(i));
  }
  const json st = s.ToJson(t + Seconds(10));
  const double rate = st["nodes"][0]["disk_write_bytes_per_s"].get<double>();
  EXPECT_GT(rate, 45e6);
  EXPECT_LT(rate, 50.1e6);
  const auto left = st["nodes"][0]["disk_seconds_left"].get<std::int64_t>();
  EXPECT_GT(left, 180);  // ~9.5 GB / 50 MB/s = ~190 s
  EXPECT_LT(left, 230);
  EXPECT_TRUE(HasAlert(st, "disk"));  // under 10 minutes
}

TEST(ConsoleState, SyncAndLowDiskAlerts) {
  StateOptions o;
  o.max_sync_uncertainty = Microseconds(500);
  ConsoleState s(o);
  const MonotonicTime t = NowMonotonic();
  s.UpdateStatus(Status({Node("n1", true, 0, 500ULL << 30, 900000), Node("n2", true, 0, 100ULL << 20),
                         Node("n3", true, 0, 500ULL << 30, 0, false)}), t);
  const json st = s.ToJson(t);
  int sync = 0, disk = 0;
  for (const auto& a : st["alerts"]) {
    sync += a["kind"] == "sync";
    disk += a["kind"] == "disk";
  }
  EXPECT_EQ(sync, 2);  // n1 too uncertain, n3 not synced
  EXPECT_EQ(disk, 1);  // n2 has 100 MiB
}

TEST(ConsoleState, TakeLogCountsFramesPerNodeDuringTheTake) {
  ConsoleState s(StateOptions{});
  const MonotonicTime t = NowMonotonic();
  json st = Status({Node("n1", true)}, "recording");
  st["nodes"][0]["frames_written"] = 100;
  st["take"] = {{"id", "004"}, {"name", "crawl4"}, {"t0_ns", 1000}, {"t1_ns", nullptr}};
  s.UpdateStatus(st, t);
  st["nodes"][0]["frames_written"] = 350;
  st["nodes"][0]["frames_dropped"] = 2;
  s.UpdateStatus(st, t + Seconds(1));
  json view = s.ToJson(t + Seconds(1));
  EXPECT_EQ(view["take"]["nodes"]["n1"]["frames"], 250);
  EXPECT_EQ(view["take"]["nodes"]["n1"]["drops"], 2);
  EXPECT_EQ(view["next_take_name"], "crawl5");
  ASSERT_TRUE(s.AddNote("", "fogged lens", NowRealtime()).ok());
  // The take ends.
  json finished = st["take"];
  finished["t1_ns"] = 1000 + 3000000000LL;
  s.UpdateStatus(Status({Node("n1", true)}), t + Seconds(2));
  s.UpdateTakes({{"ok", true}, {"takes", {finished}}});
  view = s.ToJson(t + Seconds(2));
  ASSERT_EQ(view["take_log"].size(), 1u);
  EXPECT_EQ(view["take_log"][0]["duration_ns"], 3000000000LL);
  EXPECT_EQ(view["take_log"][0]["nodes"]["n1"]["frames"], 250);
  EXPECT_EQ(view["take_log"][0]["notes"][0]["text"], "fogged lens");
  EXPECT_TRUE(view["take"].is_null());
}

// A status camera as server/session_server.cpp CameraJson writes it.
json Cam(const std::string& id, std::uint64_t written, std::uint64_t gap = 0, std::uint64_t overflow = 0,
         std::uint32_t depth = 0, std::uint32_t capacity = 64, const std::string& error = "") {
  return {{"camera", id}, {"fps", 25.0}, {"frames_captured", written + gap + overflow}, {"frames_written", written},
          {"drops", {{"device_gap", gap}, {"queue_overflow", overflow}, {"damaged", 0}, {"write_error", 0},
                     {"total", gap + overflow}}},
          {"queue_depth", depth}, {"queue_capacity", capacity}, {"last_error", error}};
}
json NodeWithCams(const std::string& id, json cams) {
  json n = Node(id, true);
  n["devices"] = {"cam0", "cam1"};
  n["cameras"] = std::move(cams);
  return n;
}
const json& Tile(const json& st, std::size_t node, std::size_t cam) { return st["nodes"][node]["cameras"][cam]; }
int CountAlerts(const json& st, const std::string& kind) {
  int k = 0;
  for (const auto& a : st["alerts"]) k += a["kind"] == kind;
  return k;
}

TEST(ConsoleState, TilesCarryPerCameraStatsAndDropLevels) {
  StateOptions o;
  o.drops_window = Seconds(2);
  ConsoleState s(o);
  const MonotonicTime t = NowMonotonic();
  s.UpdateStatus(Status({NodeWithCams("n1", {Cam("cam0", 100), Cam("cam1", 90, 3)})}), t);
  json st = s.ToJson(t);
  ASSERT_EQ(st["nodes"][0]["cameras"].size(), 2u);
  const json& c0 = Tile(st, 0, 0);
  ASSERT_TRUE(c0["stats"].is_object());
  EXPECT_DOUBLE_EQ(c0["stats"]["fps"].get<double>(), 25.0);
  EXPECT_EQ(c0["stats"]["frames_written"], 100);
  EXPECT_EQ(c0["stats"]["frames_captured"], 100);
  EXPECT_EQ(c0["stats"]["queue_capacity"], 64);
  EXPECT_EQ(c0["drop_level"], "none");
  // Drops from before the console started: amber ("dropped"), not rising, no alert.
  EXPECT_EQ(Tile(st, 0, 1)["drop_level"], "dropped");
  EXPECT_EQ(Tile(st, 0, 1)["stats"]["drops_total"], 3);
  EXPECT_EQ(Tile(st, 0, 1)["stats"]["drops_text"], "3 device gap");
  EXPECT_EQ(CountAlerts(st, "drops"), 0);
  // cam1 drops again, by two reasons: red, an alert naming the camera, the count and why.
  s.UpdateStatus(Status({NodeWithCams("n1", {Cam("cam0", 125), Cam("cam1", 110, 5, 2)})}), t + Seconds(1));
  st = s.ToJson(t + Seconds(1));
  EXPECT_EQ(Tile(st, 0, 0)["drop_level"], "none");
  EXPECT_EQ(Tile(st, 0, 1)["drop_level"], "rising");
  EXPECT_TRUE(Tile(st, 0, 1)["drops_rising"].get<bool>());
  EXPECT_EQ(Tile(st, 0, 1)["stats"]["drops"]["device_gap"], 5);
  EXPECT_EQ(Tile(st, 0, 1)["stats"]["drops"]["queue_overflow"], 2);
  ASSERT_EQ(CountAlerts(st, "drops"), 1);
  for (const auto& a : st["alerts"]) {
    if (a["kind"] != "drops") continue;
    EXPECT_EQ(a["text"], "camera n1/cam1 is dropping frames: 7 so far (5 device gap, 2 queue overflow)");
  }
  // Quiet for longer than the window: back to amber, the alert goes.
  s.UpdateStatus(Status({NodeWithCams("n1", {Cam("cam0", 175), Cam("cam1", 160, 5, 2)})}), t + Seconds(4));
  st = s.ToJson(t + Seconds(4));
  EXPECT_EQ(Tile(st, 0, 1)["drop_level"], "dropped");
  EXPECT_EQ(CountAlerts(st, "drops"), 0);
}

TEST(ConsoleState, QueueFillingAndCameraErrorsAlert) {
  ConsoleState s(StateOptions{});
  const MonotonicTime t = NowMonotonic();
  s.UpdateStatus(Status({NodeWithCams("n1", {Cam("cam0", 10, 0, 0, 50, 64), Cam("cam1", 10, 0, 0, 47, 64, "")})}), t);
  json st = s.ToJson(t);
  ASSERT_EQ(CountAlerts(st, "queue"), 1);  // 50/64 is over 3/4, 47/64 is not
  EXPECT_EQ(Tile(st, 0, 0)["stats"]["queue_depth"], 50);
  s.UpdateStatus(Status({NodeWithCams("n1", {Cam("cam0", 10), Cam("cam1", 10, 0, 0, 0, 0, "write failed: No space left on device")})}),
                 t + Seconds(1));
  st = s.ToJson(t + Seconds(1));
  EXPECT_EQ(CountAlerts(st, "queue"), 0);  // capacity 0 = unknown: no judgement
  ASSERT_EQ(CountAlerts(st, "camera_error"), 1);
  EXPECT_EQ(Tile(st, 0, 1)["stats"]["last_error"], "write failed: No space left on device");
}

TEST(ConsoleState, CamerasOnlyInTheStatusGetTilesAndNodesWithoutStatsDoNot) {
  ConsoleState s(StateOptions{});
  const MonotonicTime t = NowMonotonic();
  json n1 = NodeWithCams("n1", {Cam("cam0", 1), Cam("usb0", 2)});
  n1["cameras"].push_back({{"fps", 3}});  // no id: ignored
  s.UpdateStatus(Status({n1, Node("n2", true)}), t);
  const json st = s.ToJson(t);
  ASSERT_EQ(st["nodes"][0]["cameras"].size(), 3u);  // cam0, cam1 (Hello), usb0 (status only)
  EXPECT_EQ(Tile(st, 0, 2)["id"], "n1/usb0");
  EXPECT_TRUE(Tile(st, 0, 1)["stats"].is_null());  // cam1 not reported
  EXPECT_TRUE(Tile(st, 1, 0)["stats"].is_null());  // n2 reports no cameras[]
  EXPECT_EQ(Tile(st, 1, 0)["drop_level"], "none");
}

TEST(ConsoleState, TilesShowTheConfiguredFormatApartFromTheThumbnail) {
  ConsoleState s(StateOptions{});
  const MonotonicTime t = NowMonotonic();
  json c0 = Cam("cam0", 10), c1 = Cam("cam1", 10), u = Cam("usb0", 1);
  c0["format"] = {{"pixel_format", "dv"}, {"width", 720}, {"height", 576}, {"rate_num", 25}, {"rate_den", 1},
                  {"field_order", "bottom-first"}};
  c1["format"] = {{"pixel_format", "gray"}, {"width", 1280}, {"height", 1024}, {"rate_num", 30000}, {"rate_den", 1001}};
  u["format"] = {{"pixel_format", "gray"}, {"width", 0}, {"height", 1024}, {"rate_num", 25}, {"rate_den", 1}};  // no size
  s.UpdateStatus(Status({NodeWithCams("n1", {c0, c1, u})}), t);
  s.UpdatePreview(Preview{"n1/cam0", 320, 256, "\xFF\xD8jpeg"}, t);
  const json st = s.ToJson(t + Milliseconds(300));
  const json& f = Tile(st, 0, 0)["format"];
  ASSERT_TRUE(f.is_object()) << st.dump();
  EXPECT_EQ(f["pixel_format"], "dv");
  EXPECT_EQ(f["width"], 720);
  EXPECT_EQ(f["height"], 576);
  EXPECT_EQ(f["rate_num"], 25);
  EXPECT_EQ(f["rate_den"], 1);
  EXPECT_DOUBLE_EQ(f["fps"].get<double>(), 25.0);
  EXPECT_EQ(f["field_order"], "bottom-first");
  // The thumbnail keeps its own (scaled) size and age.
  EXPECT_EQ(Tile(st, 0, 0)["thumb_width"], 320);
  EXPECT_EQ(Tile(st, 0, 0)["thumb_height"], 256);
  EXPECT_EQ(Tile(st, 0, 0)["thumb_age_ms"], 300);
  EXPECT_NEAR(Tile(st, 0, 1)["format"]["fps"].get<double>(), 29.97, 0.001);
  EXPECT_EQ(Tile(st, 0, 1)["format"]["field_order"], "");
  EXPECT_TRUE(Tile(st, 0, 2)["format"].is_null());  // width 0: not a format
  // Formats the page must not be handed: wrong types, absurd numbers, no pixel format.
  for (const json& bad : {json("720x576"), json{{"pixel_format", 5}, {"width", 720}, {"height", 576}, {"rate_num", 25}, {"rate_den", 1}},
                          json{{"pixel_format", "gray"}, {"width", 720.5}, {"height", 576}, {"rate_num", 25}, {"rate_den", 1}},
                          json{{"pixel_format", "gray"}, {"width", 720}, {"height", -576}, {"rate_num", 25}, {"rate_den", 1}},
                          json{{"pixel_format", "gray"}, {"width", 720}, {"height", 576}, {"rate_num", 25}, {"rate_den", 0}},
                          json{{"pixel_format", "gray"}, {"width", 1u << 20}, {"height", 576}, {"rate_num", 25}, {"rate_den", 1}},
                          json{{"pixel_format", std::string(40, 'x')}, {"width", 720}, {"height", 576}, {"rate_num", 25}, {"rate_den", 1}}}) {
    json c = Cam("cam0", 10);
    c["format"] = bad;
    s.UpdateStatus(Status({NodeWithCams("n1", {c})}), t);
    EXPECT_TRUE(Tile(s.ToJson(t), 0, 0)["format"].is_null()) << bad.dump();
  }
  // A node that reports no cameras[] has no format either (the Hello ids only).
  s.UpdateStatus(Status({Node("n2", true)}), t);
  EXPECT_TRUE(Tile(s.ToJson(t), 0, 0)["format"].is_null());
}

// The poller thread writes while HTTP workers and WebSocket pushes read (console_server.cpp):
// every view stays whole and the counters end where the last status left them.
TEST(ConsoleState, ConcurrentPollerAndReaders) {
  StateOptions o;
  o.expected_nodes = {"n1"};
  ConsoleState s(o);
  const MonotonicTime t0 = NowMonotonic();
  std::atomic<bool> done{false};
  std::atomic<int> started{0}, views{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&, r] {
      started++;
      do {  // at least one view each, however the threads get scheduled
        const json v = s.ToJson(NowMonotonic());
        EXPECT_TRUE(v["nodes"].is_array());
        (void)s.StartBlockers(NowMonotonic());
        (void)s.LatestPreview("n1/cam0");
        (void)s.LiveNodeCameras();
        if (r == 0) (void)s.AddNote("", "note " + std::to_string(views.load()), NowRealtime());
        views++;
      } while (!done);
    });
  }
  std::thread poller([&] {
    while (started.load() < 3) std::this_thread::yield();  // the readers run while it writes
    for (std::uint64_t i = 1; i <= 300; ++i) {
      const MonotonicTime t = t0 + Milliseconds(static_cast<std::int64_t>(i) * 10);
      json st = Status({NodeWithCams("n1", {Cam("cam0", i * 2), Cam("cam1", i * 2, i / 10)})}, i > 100 ? "recording" : "idle");
      if (i > 100) st["take"] = {{"id", "001"}, {"name", "crawl1"}, {"t0_ns", 5}};
      s.UpdateStatus(st, t);
      s.UpdatePreview(Preview{"n1/cam" + std::to_string(i % 2), 64, 48, "\xFF\xD8jpeg"}, t);
      if (i % 7 == 0) s.UpdatePreviewError("n1/cam1", Error{ErrorCode::kUnavailable, "not streaming"}, t);
      if (i % 50 == 0) s.UpdateTakes(json{{"takes", json::array()}});
    }
    done = true;
  });
  poller.join();
  for (auto& th : readers) th.join();
  EXPECT_GE(views.load(), 3);
  const json v = s.ToJson(t0 + Seconds(3));
  ASSERT_EQ(v["nodes"].size(), 1u);
  EXPECT_EQ(Tile(v, 0, 1)["stats"]["frames_written"], 600);
  EXPECT_EQ(Tile(v, 0, 1)["stats"]["drops_total"], 30);
  // Growth while take 001 was current (reports 101..300, 2 frames each) on cam0.
  EXPECT_EQ(v["take"]["cameras"]["n1/cam0"]["frames"], 400);
}

TEST(ConsoleState, TakeLogCountsFramesAndDropsPerCamera) {
  ConsoleState s(StateOptions{});
  const MonotonicTime t = NowMonotonic();
  // Idle, counters from earlier takes (cumulative since the cameras opened).
  s.UpdateStatus(Status({NodeWithCams("n1", {Cam("cam0", 1000, 4), Cam("cam1", 900)})}), t);
  json st = Status({NodeWithCams("n1", {Cam("cam0", 1000, 4), Cam("cam1", 900)})}, "recording");
  st["take"] = {{"id", "002"}, {"name", "crawl2"}, {"t0_ns", 1000}, {"t1_ns", nullptr}};
  s.UpdateStatus(st, t + Seconds(1));
  st["nodes"][0]["cameras"] = {Cam("cam0", 1050, 6, 1), Cam("cam1", 951)};
  s.UpdateStatus(st, t + Seconds(2));
  json view = s.ToJson(t + Seconds(2));
  EXPECT_EQ(view["take"]["cameras"]["n1/cam0"]["frames"], 50);
  EXPECT_EQ(view["take"]["cameras"]["n1/cam0"]["drops"], 3);
  EXPECT_EQ(view["take"]["cameras"]["n1/cam0"]["drops_text"], "2 device gap, 1 queue overflow");
  EXPECT_EQ(view["take"]["cameras"]["n1/cam1"]["frames"], 51);
  // The take ends; the nodes flush their last frames after the daemon closed it: those still
  // count for take 002. Drops while idle do not.
  json finished = st["take"];
  finished["t1_ns"] = 1000 + 2000000000LL;
  finished["frames_written"] = {{"n1", 110}};  // what n1 acknowledged at STOP
  s.UpdateTakes({{"ok", true}, {"takes", {finished}}});
  s.UpdateStatus(Status({NodeWithCams("n1", {Cam("cam0", 1055, 9, 1), Cam("cam1", 955)})}), t + Seconds(3));
  view = s.ToJson(t + Seconds(3));
  ASSERT_EQ(view["take_log"].size(), 1u);
  const json& e = view["take_log"][0];
  EXPECT_EQ(e["cameras"]["n1/cam0"]["frames"], 55);
  EXPECT_EQ(e["cameras"]["n1/cam0"]["drops"], 3);
  EXPECT_EQ(e["cameras"]["n1/cam1"]["frames"], 55);
  EXPECT_EQ(e["nodes"]["n1"]["frames"], 110);  // acked figure wins over status growth
  EXPECT_TRUE(e["nodes"]["n1"]["frames_acked"].get<bool>());
  // A node restart resets its counters: the next take counts from zero, not negative.
  st = Status({NodeWithCams("n1", {Cam("cam0", 0), Cam("cam1", 0)})}, "recording");
  st["take"] = {{"id", "003"}, {"name", "crawl3"}, {"t0_ns", 5000}, {"t1_ns", nullptr}};
  s.UpdateStatus(st, t + Seconds(4));
  st["nodes"][0]["cameras"] = {Cam("cam0", 20), Cam("cam1", 20)};
  s.UpdateStatus(st, t + Seconds(5));
  view = s.ToJson(t + Seconds(5));
  EXPECT_EQ(view["take"]["cameras"]["n1/cam0"]["frames"], 20);
  EXPECT_EQ(view["take"]["cameras"]["n1/cam0"]["drops"], 0);
  EXPECT_EQ(view["take_log"][0]["cameras"]["n1/cam0"]["frames"], 55);  // take 002 unchanged
  EXPECT_EQ(view["next_take_name"], "crawl4");
}

TEST(ConsoleState, OddRepliesDoNotCrash) {
  ConsoleState s(StateOptions{});
  const MonotonicTime t = NowMonotonic();
  for (const json& j : {json(nullptr), json(5), json::array(), json{{"nodes", 3}}, json{{"nodes", {1, "x", nullptr}}},
                        json{{"nodes", {{{"node", 5}, {"devices", "cam0"}}}}}, json{{"take", "x"}, {"state", 3}},
                        json{{"nodes", {{{"node", "n"}, {"connected", true}, {"devices", {1, nullptr}},
                                         {"frames_dropped", -4}, {"disk_free_bytes", "lots"}}}}},
                        json{{"nodes", {{{"node", "n"}, {"connected", true}, {"cameras", {1, nullptr, json::object(),
                                         {{"camera", "c"}, {"fps", "fast"}, {"drops", 7}, {"queue_depth", -1}},
                                         {{"camera", 5}, {"frames_written", 1e30}}}}}}}},
                        json{{"nodes", {{{"node", "n"}, {"cameras", "cam0"}}}}}}) {
    s.UpdateStatus(j, t);
    s.UpdateTakes(j);
    const json v = s.ToJson(t);
    EXPECT_TRUE(v.is_object());
    (void)s.StartBlockers(t);
  }
  EXPECT_FALSE(s.AddNote("", "x", NowRealtime()).ok());  // no take at all
}

}  // namespace
}  // namespace swimcap::console
