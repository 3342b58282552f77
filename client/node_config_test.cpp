#include "client/node_config.h"

#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

namespace swimcap::client {
namespace {

TEST(NodeConfig, TheExampleConfigIsValid) {
  const char* src = std::getenv("SWIMCAP_SOURCE_DIR");
  ASSERT_NE(src, nullptr);
  auto node = LoadNodeConfig(std::string(src) + "/deploy/config/node.example.toml");
  ASSERT_TRUE(node.ok()) << node.error().ToString();
  EXPECT_EQ(node->name, "poolside-1");
  ASSERT_EQ(node->cameras.size(), 2u);
  EXPECT_EQ(node->cameras[0].format.ToString(), "yuv420p 720x576 25/1 fps bottom-first");
  EXPECT_EQ(node->cameras[1].format.pixel_format, capture::PixelFormat::kDv);
  EXPECT_EQ(node->cameras[0].recording.sync_interval, Seconds(1));
  EXPECT_EQ(node->cameras[0].recording.low_space_bytes, 256ull << 20);
  EXPECT_EQ(node->session.key_file, "/etc/swimcap/key");
  EXPECT_EQ(node->session.orphan_timeout, Seconds(60));
}

TEST(NodeConfig, OverridesAndOptions) {
  auto node = ParseNodeConfig(R"(
[node]
name = "n1"
output_root = "/tmp/x"
[recording]
codec = "rawvideo"
split_every = "10min"
queue_frames = 8
[[cameras]]
name = "a"
backend = "testpattern"
pixel_format = "gray"
width = 64
height = 48
fps = 30000
fps_den = 1001
[cameras.options]
drop_every = 10
[cameras.recording]
codec = "ffv1"
sync_interval = "250ms"
[[cameras]]
name = "b"
backend = "aravis"
)", "n.toml");
  ASSERT_TRUE(node.ok()) << node.error().ToString();
  const auto& a = node->cameras[0];
  EXPECT_EQ(a.recording.media.codec, capture::recording::VideoCodec::kFfv1);
  EXPECT_EQ(a.recording.sync_interval, Milliseconds(250));
  EXPECT_EQ(a.recording.split_every, Seconds(600));
  EXPECT_EQ(a.recording.queue.max_frames, 8u);
  EXPECT_EQ(a.options.at("drop_every"), "10");
  EXPECT_EQ(a.format.FramePeriod(), Nanoseconds(33366667));
  EXPECT_EQ(node->cameras[1].recording.media.codec, capture::recording::VideoCodec::kRawvideo);
}

TEST(NodeConfig, ErrorsNameFileLineAndKey) {
  auto bad = ParseNodeConfig(R"([node]
name = "n1"
output_root = "/tmp/x"
[[cameras]]
name = "a"
backend = "testpattern"
pixel_format = "rgb565"
fsp = 25
[[cameras]]
name = "a/b"
backend = "v4l2"
)", "bad.toml");
  ASSERT_FALSE(bad.ok());
  const std::string& m = bad.error().message;
  EXPECT_NE(m.find("bad.toml:7"), std::string::npos) << m;
  EXPECT_NE(m.find("rgb565"), std::string::npos) << m;
  EXPECT_NE(m.find("bad.toml:8"), std::string::npos) << m;
  EXPECT_NE(m.find("fsp"), std::string::npos) << m;
  EXPECT_NE(m.find("cameras[1].name"), std::string::npos) << m;
  auto none = ParseNodeConfig("[node]\nname = \"n\"\noutput_root = \"/x\"\n", "none.toml");
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().message.find("no [[cameras]]"), std::string::npos);
  auto missing = ParseNodeConfig("[[cameras]]\nname = \"a\"\nbackend = \"x\"\n", "m.toml");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("node.name"), std::string::npos) << missing.error().message;
}

TEST(NodeConfig, SessionTable) {
  const std::string base = R"(
[node]
name = "n1"
output_root = "/tmp/x"
[[cameras]]
name = "a"
backend = "testpattern"
)";
  auto plain = ParseNodeConfig(base, "node.toml");
  ASSERT_TRUE(plain.ok()) << plain.error().ToString();
  EXPECT_EQ(plain->session.server, "127.0.0.1");
  EXPECT_EQ(plain->session.server_port, 7700);
  EXPECT_EQ(plain->session.orphan_timeout, Seconds(60));
  auto node = ParseNodeConfig(base + R"(
[session]
server = "auto"
discovery_broadcast = "10.77.0.255"
server_port = 7710
clock_port = 7711
trigger_port = 7712
key_file = "/etc/swimcap/key"
orphan_timeout = "2s"
clock_offset = "-37ms"
clock_drift_ppm = 40.5
truth_dir = "/tmp/truth"
clock_step_file = "/tmp/n1.clockstep"
no_trigger = true
)", "node.toml");
  ASSERT_TRUE(node.ok()) << node.error().ToString();
  const SessionConfig& s = node->session;
  EXPECT_EQ(s.server, "auto");
  EXPECT_EQ(s.discovery_broadcast, "10.77.0.255");
  EXPECT_EQ(s.server_port, 7710);
  EXPECT_EQ(s.clock_port, 7711);
  EXPECT_EQ(s.trigger_port, 7712);
  EXPECT_EQ(s.key_file, "/etc/swimcap/key");
  EXPECT_EQ(s.orphan_timeout, Seconds(2));
  EXPECT_EQ(s.clock_offset, Milliseconds(-37));
  EXPECT_DOUBLE_EQ(s.clock_drift_ppm, 40.5);
  EXPECT_EQ(s.truth_dir, "/tmp/truth");
  EXPECT_EQ(s.clock_step_file, "/tmp/n1.clockstep");
  EXPECT_TRUE(s.no_trigger);
  // Errors name the file, line and key: typos, both key forms, out of range.
  auto typo = ParseNodeConfig(base + "[session]\nsever = \"10.0.0.1\"\n", "node.toml");
  ASSERT_FALSE(typo.ok());
  EXPECT_NE(typo.error().message.find("node.toml:9: unknown key 'session.sever' (did you mean 'server'?)"), std::string::npos)
      << typo.error().message;
  auto both = ParseNodeConfig(base + "[session]\nkey = \"hex:00\"\nkey_file = \"k\"\n", "node.toml");
  ASSERT_FALSE(both.ok());
  EXPECT_NE(both.error().message.find("either key or key_file"), std::string::npos) << both.error().message;
  auto range = ParseNodeConfig(base + "[session]\nserver_port = 70000\norphan_timeout = \"10ms\"\n", "node.toml");
  ASSERT_FALSE(range.ok());
  EXPECT_NE(range.error().message.find("session.server_port"), std::string::npos) << range.error().message;
  EXPECT_NE(range.error().message.find("session.orphan_timeout"), std::string::npos) << range.error().message;
}

}  // namespace
}  // namespace swimcap::client
