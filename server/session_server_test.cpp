// swimcap-server in-process: the control channel refuses unauthenticated clients, every
// command is checked against the take state, nodes that break the protocol are cut off,
// and a take without acks still finishes with a manifest saying who did not answer.
#include "server/session_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "proto/framing.h"
#include "proto/hello_auth.h"
#include "proto/messages.h"
#include "server/control_channel.h"

namespace swimcap::server {
namespace {

using nlohmann::json;
const char* kToken = "test-token-0123456789";

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("swimcap_server_test." + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    ServerOptions o;
    o.session_name = "unit";
    o.node_output_root = (dir_ / "nodes").string();
    o.log_dir = (dir_ / "server").string();
    o.bind_host = "127.0.0.1";
    o.node_port = 0;
    o.clock_port = 0;
    o.control_port = 0;
    o.control_token = kToken;
    o.trigger_targets = {"127.0.0.1:9"};
    o.key = std::vector<std::uint8_t>(32, 7);
    o.stop_ack_timeout = Milliseconds(200);
    options_ = o;
    server_ = std::make_unique<SessionServer>(o);
    auto st = server_->Start();
    ASSERT_TRUE(st.ok()) << st.error().ToString();
  }
  void TearDown() override {
    server_->Stop();
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  json Ctl(json request) {
    auto r = ControlRequest("127.0.0.1", server_->control_port(), request, Seconds(5));
    EXPECT_TRUE(r.ok()) << r.error().ToString();
    return r.ok() ? *r : json::object();
  }
  int ConnectNode() {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(server_->node_port());
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    return fd;
  }
  // The server's first frame on a node connection.
  proto::HelloChallenge ReadChallenge(int fd, proto::FrameDecoder& decoder) {
    auto env = proto::ReadFrame(fd, decoder);
    EXPECT_TRUE(env.ok() && env->has_hello_challenge()) << (env.ok() ? proto::EnvelopeMessageName(*env) : env.error().message);
    return env.ok() ? env->hello_challenge() : proto::HelloChallenge();
  }
  static proto::Envelope HelloAs(const std::string& id) {
    proto::Envelope hello;
    hello.mutable_hello()->set_protocol_version(proto::kProtocolVersion);
    hello.mutable_hello()->set_node_id(id);
    return hello;
  }
  // Hello as node `id` with the given camera names, signed with the session key for the
  // connection's challenge; returns the connected fd.
  int JoinNode(const std::string& id, const std::vector<std::string>& cameras, proto::FrameDecoder& decoder) {
    const int fd = ConnectNode();
    proto::Envelope hello = HelloAs(id);
    for (const auto& c : cameras) {
      auto* d = hello.mutable_hello()->add_devices();
      d->set_backend("sim");
      d->set_id(c);
      if (c == "lat-1") {  // the negotiated format a node announces first
        auto* f = d->add_formats();
        f->set_pixel_format(proto::PIXEL_FORMAT_UYVY422);
        f->set_width(1920);
        f->set_height(1080);
        f->set_rate_num(25);
        f->set_rate_den(1);
        f->set_field_order(proto::FIELD_ORDER_BOTTOM_FIRST);
      }
    }
    proto::SignHello(*hello.mutable_hello(), options_.key_id, options_.key, ReadChallenge(fd, decoder));
    EXPECT_TRUE(proto::WriteFrame(fd, hello).ok());
    auto reply = proto::ReadFrame(fd, decoder);
    EXPECT_TRUE(reply.ok() && reply->has_hello_reply() && reply->hello_reply().accepted());
    return fd;
  }
  proto::TakeCommand NextCommand(int fd, proto::FrameDecoder& decoder) {
    auto env = proto::ReadFrame(fd, decoder);
    EXPECT_TRUE(env.ok() && env->has_take_command()) << (env.ok() ? proto::EnvelopeMessageName(*env) : env.error().message);
    return env.ok() ? env->take_command() : proto::TakeCommand();
  }
  void Ack(int fd, const std::string& node, const proto::TakeCommand& cmd, std::uint64_t frames_per_camera = 0) {
    proto::Envelope env;
    auto* ack = env.mutable_take_ack();
    ack->set_command_id(cmd.command_id());
    ack->set_node_id(node);
    ack->set_ok(true);
    if (frames_per_camera > 0) {
      for (const char* cam : {"lat-1", "lat-2"}) {
        auto* c = ack->add_cameras();
        c->set_camera_id(cam);
        c->set_frames_written(frames_per_camera);
        c->set_fps(25);
      }
    }
    EXPECT_TRUE(proto::WriteFrame(fd, env).ok());
  }
  std::filesystem::path dir_;
  ServerOptions options_;
  std::unique_ptr<SessionServer> server_;
};

TEST_F(ServerTest, CameraStatsAreKeptPerNodeAndTheTakeRecordsFramesWritten) {
  proto::FrameDecoder decoder;
  const int fd = JoinNode("n1", {"lat-1", "lat-2"}, decoder);
  proto::Envelope status;
  auto* r = status.mutable_status_report();
  r->set_node_id("n1");
  r->set_state(proto::NODE_STATE_IDLE);
  auto* c = r->add_cameras();
  c->set_camera_id("lat-1");
  c->set_fps(24.9);
  c->set_frames_captured(500);
  c->set_frames_written(480);
  c->mutable_drops()->set_device_gap(3);
  c->mutable_drops()->set_queue_overflow(2);
  c->mutable_drops()->set_damaged(1);
  c->set_queue_depth(7);
  c->set_last_error("");
  r->add_cameras()->set_camera_id("lat-2");
  ASSERT_TRUE(proto::WriteFrame(fd, status).ok());
  json node;
  for (int i = 0; i < 50 && node.is_null(); ++i) {
    auto st = Ctl({{"command", "status"}, {"token", kToken}});
    for (const auto& n : st["nodes"]) {
      if (n["node"] == "n1" && n.contains("cameras")) node = n;
    }
    if (node.is_null()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_FALSE(node.is_null());
  ASSERT_EQ(node["cameras"].size(), 2u);
  const json& cam = node["cameras"][0];
  EXPECT_EQ(cam["camera"], "lat-1");
  EXPECT_DOUBLE_EQ(cam["fps"].get<double>(), 24.9);
  EXPECT_EQ(cam["frames_captured"], 500);
  EXPECT_EQ(cam["frames_written"], 480);
  EXPECT_EQ(cam["drops"]["device_gap"], 3);
  EXPECT_EQ(cam["drops"]["queue_overflow"], 2);
  EXPECT_EQ(cam["drops"]["damaged"], 1);
  EXPECT_EQ(cam["drops"]["total"], 6);
  EXPECT_EQ(cam["queue_depth"], 7);
  // The format the Hello announced, in node.toml's names, for the console's tiles.
  EXPECT_EQ(cam["format"], json({{"pixel_format", "uyvy422"}, {"width", 1920}, {"height", 1080}, {"rate_num", 25},
                                 {"rate_den", 1}, {"field_order", "bottom-first"}}))
      << cam.dump();
  EXPECT_FALSE(node["cameras"][1].contains("format")) << "lat-2 announced no format";
  EXPECT_EQ(node["frames_written"], 480);

  auto start = Ctl({{"command", "start"}, {"name", "stats"}, {"lead_ms", 50}, {"token", kToken}});
  ASSERT_TRUE(start.value("ok", false)) << start.dump();
  Ack(fd, "n1", NextCommand(fd, decoder));  // ARM
  Ack(fd, "n1", NextCommand(fd, decoder));  // START
  std::thread stopper([&] { Ack(fd, "n1", NextCommand(fd, decoder), 100); });
  auto stop = Ctl({{"command", "stop"}, {"lead_ms", 20}, {"token", kToken}});
  stopper.join();
  ASSERT_TRUE(stop.value("ok", false)) << stop.dump();
  EXPECT_EQ(stop["take"]["frames_written"]["n1"], 200);
  EXPECT_EQ(stop["take"]["frames_written_total"], 200);
  const json manifest = json::parse(std::ifstream(stop["manifest"].get<std::string>()));
  EXPECT_EQ(manifest["finished_because"], "all nodes acked stop");
  EXPECT_EQ(manifest["take"]["frames_written_total"], 200);
  ASSERT_EQ(manifest["nodes"]["n1"]["stop"]["cameras"].size(), 2u);
  EXPECT_EQ(manifest["nodes"]["n1"]["stop"]["cameras"][1]["frames_written"], 100);
  auto takes = Ctl({{"command", "takes"}, {"token", kToken}});
  EXPECT_EQ(takes["takes"][0]["frames_written_total"], 200);
  ::close(fd);
}

TEST_F(ServerTest, ARestartedServerResumesTheActiveTakeAndTellsReconnectingNodes) {
  proto::FrameDecoder decoder;
  int fd = JoinNode("n1", {"lat-1"}, decoder);
  auto start = Ctl({{"command", "start"}, {"name", "long"}, {"lead_ms", 20}, {"token", kToken}});
  ASSERT_TRUE(start.value("ok", false)) << start.dump();
  const proto::TakeCommand arm = NextCommand(fd, decoder);
  const proto::TakeCommand go = NextCommand(fd, decoder);
  Ack(fd, "n1", arm);
  Ack(fd, "n1", go);
  ::close(fd);
  server_->Stop();  // as if killed: the session state on disk is all that is left
  server_ = std::make_unique<SessionServer>(options_);
  ASSERT_TRUE(server_->Start().ok());
  auto status = Ctl({{"command", "status"}, {"token", kToken}});
  EXPECT_EQ(status["state"], "recording") << status.dump();
  EXPECT_EQ(status["take"]["id"], "001");
  EXPECT_EQ(status["take"]["t0_ns"], start["t0_ns"]);
  // The node comes back and is told the take with the original command ids and T0.
  proto::FrameDecoder decoder2;
  fd = JoinNode("n1", {"lat-1"}, decoder2);
  const proto::TakeCommand arm2 = NextCommand(fd, decoder2);
  const proto::TakeCommand go2 = NextCommand(fd, decoder2);
  EXPECT_EQ(arm2.action(), proto::TakeCommand::ACTION_ARM);
  EXPECT_EQ(arm2.command_id(), arm.command_id());
  EXPECT_EQ(arm2.output_dir(), "unit/001_long");
  EXPECT_EQ(go2.command_id(), go.command_id());
  EXPECT_EQ(go2.session_time_ns(), go.session_time_ns());
  Ack(fd, "n1", arm2);
  Ack(fd, "n1", go2);
  std::thread stopper([&] { Ack(fd, "n1", NextCommand(fd, decoder2), 10); });
  auto stop = Ctl({{"command", "stop"}, {"lead_ms", 20}, {"token", kToken}});
  stopper.join();
  ASSERT_TRUE(stop.value("ok", false)) << stop.dump();
  EXPECT_EQ(stop["take"]["id"], "001");
  const json manifest = json::parse(std::ifstream(stop["manifest"].get<std::string>()));
  EXPECT_EQ(manifest["finished_because"], "all nodes acked stop");
  bool resumed = false;
  for (const auto& e : manifest["events"]) resumed = resumed || e["event"] == "take_resumed_after_restart";
  EXPECT_TRUE(resumed);
  // Numbering continues after yet another restart.
  server_->Stop();
  server_ = std::make_unique<SessionServer>(options_);
  ASSERT_TRUE(server_->Start().ok());
  auto next = Ctl({{"command", "start"}, {"name", "after"}, {"lead_ms", 10}, {"token", kToken}});
  EXPECT_EQ(next["take"], "002") << next.dump();
  ::close(fd);
}

TEST_F(ServerTest, ReloadAppliesLiveSettingsAndNamesTheRest) {
  ServerOptions changed = options_;
  changed.start_lead = Milliseconds(400);
  changed.trigger_targets = {"127.0.0.1:10", "127.0.0.1:11"};
  changed.node_port = 7790;
  changed.control_token = "another-token-0123456789";
  auto report = server_->Reload(changed);
  ASSERT_TRUE(report.ok()) << report.error().ToString();
  EXPECT_EQ(report->applied, (std::vector<std::string>{
                                 "network.trigger_targets [127.0.0.1:9] -> [127.0.0.1:10, 127.0.0.1:11]",
                                 "trigger.start_lead_ms 250 -> 400"}));
  EXPECT_EQ(report->needs_restart, (std::vector<std::string>{"control.token (old) -> (new)",
                                                             "network.node_port 0 -> 7790"}));
  // The old token still works (it needs a restart); the new lead is used at once.
  auto start = Ctl({{"command", "start"}, {"name", "lead"}, {"token", kToken}});
  ASSERT_TRUE(start.value("ok", false)) << start.dump();
  std::ifstream log(dir_ / "server" / "unit" / "session.jsonl");
  std::int64_t lead_ns = -1;
  bool reload_logged = false;
  for (std::string line; std::getline(log, line);) {
    const json e = json::parse(line);
    if (e["event"] == "take_start_scheduled") lead_ns = e["lead_ns"].get<std::int64_t>();
    if (e["event"] == "config_reloaded") reload_logged = e["needs_restart"].size() == 2;
  }
  EXPECT_EQ(lead_ns, Milliseconds(400).count());
  EXPECT_TRUE(reload_logged);
  ServerOptions bad = options_;
  bad.trigger_repeats = 0;
  EXPECT_FALSE(server_->Reload(bad).ok());
  EXPECT_TRUE(server_->Healthy());
  EXPECT_NE(server_->StatusLine().find("session 'unit'"), std::string::npos) << server_->StatusLine();
}


TEST_F(ServerTest, ControlChannelRequiresTheToken) {
  auto no_token = Ctl({{"command", "start"}, {"name", "sneaky"}});
  EXPECT_FALSE(no_token.value("ok", true));
  EXPECT_EQ(no_token["error"]["code"], "authentication-failed");
  auto wrong = Ctl({{"command", "start"}, {"name", "sneaky"}, {"token", "test-token-0123456780"}});
  EXPECT_EQ(wrong["error"]["code"], "authentication-failed");
  auto status = Ctl({{"command", "status"}, {"token", kToken}});
  ASSERT_TRUE(status.value("ok", false)) << status.dump();
  EXPECT_EQ(status["state"], "idle");  // the unauthenticated start armed nothing
  EXPECT_EQ(status["control_rejected"], 2);
}

TEST_F(ServerTest, CommandsAreCheckedAgainstTheState) {
  auto stop = Ctl({{"command", "stop"}, {"token", kToken}});
  EXPECT_EQ(stop["error"]["code"], "wrong-state") << stop.dump();
  EXPECT_NE(stop["error"]["message"].get<std::string>().find("state idle"), std::string::npos);
  auto bad_name = Ctl({{"command", "start"}, {"name", "a/b"}, {"token", kToken}});
  EXPECT_EQ(bad_name["error"]["code"], "invalid-argument");
  auto unknown = Ctl({{"command", "format-disk"}, {"token", kToken}});
  EXPECT_EQ(unknown["error"]["code"], "invalid-argument");
  auto preview = Ctl({{"command", "preview"}, {"camera", "nope"}, {"token", kToken}});
  EXPECT_EQ(preview["error"]["code"], "not-found");
}

TEST_F(ServerTest, NodeThatSkipsHelloIsCutOff) {
  const int fd = ConnectNode();
  proto::Envelope env;
  auto* cmd = env.mutable_take_command();
  cmd->set_command_id(1);
  cmd->set_action(proto::TakeCommand::ACTION_START);
  cmd->set_take_id("001");
  cmd->set_session_time_ns(1);
  proto::FrameDecoder decoder;
  (void)ReadChallenge(fd, decoder);
  ASSERT_TRUE(proto::WriteFrame(fd, env).ok());
  auto reply = proto::ReadFrame(fd, decoder);
  ASSERT_TRUE(reply.ok()) << reply.error().ToString();
  ASSERT_TRUE(reply->has_error());
  EXPECT_NE(reply->error().message().find("first message must be hello"), std::string::npos);
  auto after = proto::ReadFrame(fd, decoder);
  EXPECT_FALSE(after.ok());  // closed
  ::close(fd);
}

// A Hello naming a live node must be signed for its own connection: unsigned, wrong-key and
// replayed Hellos are refused with an authentication error, counted, and the live
// connection keeps its node (it still gets the take commands).
TEST_F(ServerTest, UnauthenticatedHelloCannotTakeOverALiveNode) {
  proto::FrameDecoder live_decoder;
  const int live = JoinNode("n1", {"lat-1"}, live_decoder);
  proto::Envelope recorded;  // a valid Hello as seen on the LAN, for its own connection only
  auto attempt = [&](const std::string& what, auto&& sign) {
    const int fd = ConnectNode();
    proto::FrameDecoder decoder;
    const proto::HelloChallenge challenge = ReadChallenge(fd, decoder);
    proto::Envelope hello = HelloAs("n1");
    sign(*hello.mutable_hello(), challenge);
    EXPECT_TRUE(proto::WriteFrame(fd, hello).ok());
    auto reply = proto::ReadFrame(fd, decoder);
    ASSERT_TRUE(reply.ok() && reply->has_hello_reply()) << what;
    EXPECT_FALSE(reply->hello_reply().accepted()) << what;
    EXPECT_EQ(reply->hello_reply().error().code(), proto::ERROR_CODE_AUTHENTICATION) << what;
    EXPECT_FALSE(proto::ReadFrame(fd, decoder).ok()) << what << ": connection not closed";
    ::close(fd);
  };
  attempt("unsigned", [](proto::Hello&, const proto::HelloChallenge&) {});
  attempt("wrong key", [&](proto::Hello& h, const proto::HelloChallenge& c) {
    proto::SignHello(h, options_.key_id, std::vector<std::uint8_t>(32, 9), c);
  });
  {
    // Signed for another connection's nonce (a replay).
    const int other = ConnectNode();
    proto::FrameDecoder d;
    recorded = HelloAs("n1");
    proto::SignHello(*recorded.mutable_hello(), options_.key_id, options_.key, ReadChallenge(other, d));
    ::close(other);
  }
  attempt("replayed", [&](proto::Hello& h, const proto::HelloChallenge&) { h = recorded.hello(); });
  auto status = Ctl({{"command", "status"}, {"token", kToken}});
  EXPECT_EQ(status["hello_auth_rejected"], 3) << status.dump();
  ASSERT_EQ(status["nodes"].size(), 1u);
  EXPECT_TRUE(status["nodes"][0]["connected"].get<bool>()) << status.dump();
  // The live connection is still n1's: it gets the ARM of the next take.
  auto start = Ctl({{"command", "start"}, {"name", "t1"}, {"lead_ms", 50}, {"token", kToken}});
  ASSERT_TRUE(start.value("ok", false)) << start.dump();
  EXPECT_EQ(NextCommand(live, live_decoder).action(), proto::TakeCommand::ACTION_ARM);
  ::close(live);
}

TEST_F(ServerTest, TakeWithSilentNodeFinishesAndReportsMissingAcks) {
  const int fd = ConnectNode();
  proto::FrameDecoder decoder;
  proto::Envelope hello = HelloAs("quiet");
  proto::SignHello(*hello.mutable_hello(), options_.key_id, options_.key, ReadChallenge(fd, decoder));
  ASSERT_TRUE(proto::WriteFrame(fd, hello).ok());
  auto reply = proto::ReadFrame(fd, decoder);
  ASSERT_TRUE(reply.ok() && reply->has_hello_reply());
  EXPECT_TRUE(reply->hello_reply().accepted());
  EXPECT_EQ(reply->hello_reply().config().session_name(), "unit");

  auto start = Ctl({{"command", "start"}, {"name", "t1"}, {"lead_ms", 50}, {"token", kToken}});
  ASSERT_TRUE(start.value("ok", false)) << start.dump();
  EXPECT_EQ(start["take"], "001");
  EXPECT_EQ(start["output_dir"], "unit/001_t1");
  EXPECT_EQ(start["acks"]["missing"], json::array({"quiet"}));
  // The node got ARM then START over TCP, START with T0 in the future.
  auto arm = proto::ReadFrame(fd, decoder);
  ASSERT_TRUE(arm.ok() && arm->has_take_command());
  EXPECT_EQ(arm->take_command().action(), proto::TakeCommand::ACTION_ARM);
  auto go = proto::ReadFrame(fd, decoder);
  ASSERT_TRUE(go.ok() && go->has_take_command());
  EXPECT_EQ(go->take_command().action(), proto::TakeCommand::ACTION_START);
  EXPECT_EQ(go->take_command().session_time_ns(), start["t0_ns"].get<std::int64_t>());

  auto again = Ctl({{"command", "start"}, {"name", "t2"}, {"token", kToken}});
  EXPECT_EQ(again["error"]["code"], "wrong-state");

  auto stop = Ctl({{"command", "stop"}, {"lead_ms", 20}, {"token", kToken}});
  ASSERT_TRUE(stop.value("ok", false)) << stop.dump();
  EXPECT_EQ(stop["take"]["outcome"], "stopped");
  EXPECT_EQ(stop["acks"]["missing"], json::array({"quiet"}));
  std::ifstream in(stop["manifest"].get<std::string>());
  ASSERT_TRUE(in.good());
  const json manifest = json::parse(in);
  EXPECT_EQ(manifest["nodes"]["quiet"]["missing_acks"], json::array({"arm", "start", "stop"}));
  EXPECT_EQ(manifest["finished_because"], "stop ack timeout");
  auto takes = Ctl({{"command", "takes"}, {"token", kToken}});
  ASSERT_EQ(takes["takes"].size(), 1u);
  ::close(fd);
}

TEST(ServerConfig, ExampleFileLoadsAndErrorsNameTheFile) {
  const char* src = std::getenv("SWIMCAP_SOURCE_DIR");
  ASSERT_NE(src, nullptr);
  ServerOptions o;
  auto st = LoadServerConfig(std::string(src) + "/deploy/config/server.example.toml", o);
  ASSERT_TRUE(st.ok()) << st.error().ToString();
  EXPECT_EQ(o.session_name, "pool-2026-12-14");
  EXPECT_EQ(o.trigger_targets, std::vector<std::string>{"10.77.0.255:7702"});
  EXPECT_EQ(o.start_lead, Milliseconds(250));
  EXPECT_EQ(o.key.size(), 32u);
  EXPECT_TRUE(o.Check().ok()) << o.Check().error().ToString();

  const auto bad = std::filesystem::temp_directory_path() / "swimcap_bad_server.toml";
  std::ofstream(bad) << "[sesion]\nname = \"x\"\n";
  auto err = LoadServerConfig(bad.string(), o);
  ASSERT_FALSE(err.ok());
  EXPECT_NE(err.error().message.find("swimcap_bad_server.toml"), std::string::npos);
  EXPECT_NE(err.error().message.find("sesion"), std::string::npos);
  std::ofstream(bad) << "[network]\nnode_port = \"x\"\n";
  EXPECT_FALSE(LoadServerConfig(bad.string(), o).ok());
  std::ofstream(bad) << "[network]\nnode_port = 70000\n";
  EXPECT_FALSE(LoadServerConfig(bad.string(), o).ok());
  // Values outside their field's type are refused, not wrapped (found by fuzz_server_config):
  // 4294967299 repeats would otherwise load as 3 and pass Check; huge leads overflowed int64 ns.
  for (const char* text : {"[network]\ntrigger_repeats = 4294967299\n", "[session]\nfirst_take_number = 4294967296\n",
                           "[security]\nkey_id = -1\n", "[trigger]\nstart_lead_ms = 9223372036854775\n",
                           "[trigger]\nstop_ack_timeout_ms = -5\n"}) {
    std::ofstream(bad) << text;
    auto wrapped = LoadServerConfig(bad.string(), o);
    ASSERT_FALSE(wrapped.ok()) << text;
    EXPECT_NE(wrapped.error().message.find("swimcap_bad_server.toml"), std::string::npos) << text;
    EXPECT_NE(wrapped.error().message.find("must be"), std::string::npos) << wrapped.error().message;
  }
  std::filesystem::remove(bad);
  ServerOptions weak;
  weak.control_token = "short";
  weak.key = std::vector<std::uint8_t>(32, 1);
  EXPECT_NE(weak.Check().error().message.find("control.token"), std::string::npos);
}

TEST(ControlDecoder, RejectsBadFramesAndReassemblesPartialOnes) {
  const auto frame = EncodeControlFrame({{"command", "status"}});
  ControlDecoder d;
  for (std::uint8_t b : frame) ASSERT_TRUE(d.Feed({&b, 1}).ok());
  auto msg = d.Next();
  ASSERT_TRUE(msg.has_value());
  EXPECT_EQ((*msg)["command"], "status");
  EXPECT_FALSE(d.Next().has_value());

  ControlDecoder zero;
  const std::uint8_t z[4] = {0, 0, 0, 0};
  EXPECT_FALSE(zero.Feed(z).ok());
  ControlDecoder huge;
  const std::uint8_t h[4] = {0xff, 0xff, 0xff, 0xff};
  EXPECT_FALSE(huge.Feed(h).ok());
  ControlDecoder junk;
  const std::uint8_t j[7] = {0, 0, 0, 3, '[', '1', ']'};  // JSON, but not an object
  EXPECT_FALSE(junk.Feed(j).ok());
  EXPECT_TRUE(junk.failed());
  EXPECT_TRUE(TokenMatches("abc", "abc"));
  EXPECT_FALSE(TokenMatches("abc", "abd"));
  EXPECT_FALSE(TokenMatches("abc", "ab"));
  EXPECT_FALSE(TokenMatches("", ""));
}

}  // namespace
}  // namespace swimcap::server
