#include "server/node_registry.h"

#include <gtest/gtest.h>

namespace swimcap::server {
namespace {

SessionTime T(std::int64_t ms) { return SessionTime::FromNs(ms * 1000000); }

TEST(NodeRegistry, ConnectStatusDisconnectReconnect) {
  NodeRegistry nodes;
  const auto& n1 = nodes.Connect("n1", "laptop1", "10.0.0.11:4000", "0.1.0", {"sim0", "sim1"},
                                 T(100));
  EXPECT_TRUE(n1.connected);
  EXPECT_EQ(n1.connections, 1u);
  nodes.Connect("n2", "laptop2", "10.0.0.12:4000", "0.1.0", {}, T(110));
  EXPECT_EQ(nodes.ConnectedIds(), (std::vector<std::string>{"n1", "n2"}));

  NodeStatusUpdate status;
  status.state = "idle";
  status.clock_synced = true;
  status.clock_offset = Milliseconds(-37);
  status.clock_uncertainty = Microseconds(40);
  status.disk_free_bytes = 123;
  ASSERT_TRUE(nodes.UpdateStatus("n1", status, T(1100)).ok());
  EXPECT_EQ(nodes.Find("n1")->status.clock_offset, Milliseconds(-37));
  EXPECT_TRUE(nodes.Find("n1")->has_status);
  EXPECT_EQ(nodes.Find("n1")->last_seen, T(1100));

  EXPECT_EQ(nodes.UpdateStatus("n9", status, T(1)).error().code, ErrorCode::kNotFound);
  ASSERT_TRUE(nodes.Disconnect("n2", T(1200)).ok());
  EXPECT_EQ(nodes.UpdateStatus("n2", status, T(1300)).error().code, ErrorCode::kState);
  EXPECT_EQ(nodes.ConnectedIds(), (std::vector<std::string>{"n1"}));
  EXPECT_EQ(nodes.Disconnect("zz", T(1)).error().code, ErrorCode::kNotFound);

  const auto& again = nodes.Connect("n2", "laptop2", "10.0.0.12:4001", "0.1.0", {}, T(2000));
  EXPECT_EQ(again.connections, 2u);
  EXPECT_EQ(again.first_seen, T(110));
  EXPECT_EQ(again.address, "10.0.0.12:4001");
  EXPECT_EQ(nodes.size(), 2u);
  ASSERT_EQ(nodes.Snapshot().size(), 2u);
  EXPECT_EQ(nodes.Snapshot()[0].node_id, "n1");
}

TEST(NodeRegistry, SilentNodes) {
  NodeRegistry nodes;
  nodes.Connect("a", "", "", "", {}, T(0));
  nodes.Connect("b", "", "", "", {}, T(0));
  ASSERT_TRUE(nodes.Touch("b", T(2500)).ok());
  EXPECT_EQ(nodes.Silent(T(3000), Seconds(2)), (std::vector<std::string>{"a"}));
  EXPECT_TRUE(nodes.Silent(T(1000), Seconds(2)).empty());
  ASSERT_TRUE(nodes.Disconnect("a", T(3000)).ok());
  EXPECT_TRUE(nodes.Silent(T(10000), Seconds(20)).empty());
  EXPECT_EQ(nodes.Touch("q", T(1)).error().code, ErrorCode::kNotFound);
}

TEST(AckTracker, CollectsAcksAndReportsMissingLateAndFailed) {
  AckTracker acks;
  acks.Expect(7, "start 001", {"n3", "n1", "n2", "n1"}, T(1000));
  EXPECT_FALSE(acks.Complete(7));
  EXPECT_EQ(acks.Missing(7), (std::vector<std::string>{"n1", "n2", "n3"}));

  ASSERT_TRUE(acks.Ack(7, "n1", AckRecord{true, "", T(900), false, {}, {}, {}}).ok());
  ASSERT_TRUE(acks.Ack(7, "n2", AckRecord{false, "camera gone", T(950), false, {}, {}, {}}).ok());
  EXPECT_EQ(acks.Missing(7), (std::vector<std::string>{"n3"}));
  ASSERT_TRUE(acks.Ack(7, "n3", AckRecord{true, "", T(1001), false, {}, {}, {}}).ok());
  EXPECT_TRUE(acks.Complete(7));
  EXPECT_EQ(acks.Late(7), (std::vector<std::string>{"n3"}));
  EXPECT_EQ(acks.Failed(7), (std::vector<std::string>{"n2"}));

  EXPECT_EQ(acks.Ack(7, "n1", AckRecord{}).error().code, ErrorCode::kAlreadyExists);
  EXPECT_EQ(acks.Ack(7, "n9", AckRecord{}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(acks.Ack(8, "n1", AckRecord{}).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(acks.Deadline(7), T(1000));
  acks.Forget(7);
  EXPECT_FALSE(acks.Known(7));
  EXPECT_FALSE(acks.Complete(7));
}

TEST(AckTracker, LateJoinerCanBeAdded) {
  AckTracker acks;
  acks.Expect(1, "arm", {"a"}, T(10));
  acks.AddNode(1, "b");
  acks.AddNode(1, "b");
  EXPECT_EQ(acks.Missing(1), (std::vector<std::string>{"a", "b"}));
  ASSERT_TRUE(acks.Ack(1, "b", AckRecord{true, "", T(5), false, {}, {}, {}}).ok());
  EXPECT_EQ(acks.Missing(1), (std::vector<std::string>{"a"}));
}

}  // namespace
}  // namespace swimcap::server
