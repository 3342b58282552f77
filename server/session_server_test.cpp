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

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "proto/framing.h"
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
  std::filesystem::path dir_;
  std::unique_ptr<SessionServer> server_;
};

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
  ASSERT_TRUE(proto::WriteFrame(fd, env).ok());
  proto::FrameDecoder decoder;
  auto reply = proto::ReadFrame(fd, decoder);
  ASSERT_TRUE(reply.ok()) << reply.error().ToString();
  ASSERT_TRUE(reply->has_error());
  EXPECT_NE(reply->error().message().find("first message must be hello"), std::string::npos);
  auto after = proto::ReadFrame(fd, decoder);
  EXPECT_FALSE(after.ok());  // closed
  ::close(fd);
}

TEST_F(ServerTest, TakeWithSilentNodeFinishesAndReportsMissingAcks) {
  const int fd = ConnectNode();
  proto::Envelope hello;
  hello.mutable_hello()->set_protocol_version(proto::kProtocolVersion);
  hello.mutable_hello()->set_node_id("quiet");
  ASSERT_TRUE(proto::WriteFrame(fd, hello).ok());
  proto::FrameDecoder decoder;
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
