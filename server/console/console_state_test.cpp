// ConsoleState: derived health (drops rising, disk rate, sync, lost cameras), Start
// blockers, the take log, and tolerance of odd daemon replies.
#include "server/console/console_state.h"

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

TEST(ConsoleState, OddRepliesDoNotCrash) {
  ConsoleState s(StateOptions{});
  const MonotonicTime t = NowMonotonic();
  for (const json& j : {json(nullptr), json(5), json::array(), json{{"nodes", 3}}, json{{"nodes", {1, "x", nullptr}}},
                        json{{"nodes", {{{"node", 5}, {"devices", "cam0"}}}}}, json{{"take", "x"}, {"state", 3}},
                        json{{"nodes", {{{"node", "n"}, {"connected", true}, {"devices", {1, nullptr}},
                                         {"frames_dropped", -4}, {"disk_free_bytes", "lots"}}}}}}) {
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
