// Server discovery (client/session/discovery.h) against the real clock-sync responder of
// swimcap-server on loopback: the responder's address comes back; a server with another key
// is never taken for ours (its replies fail the MAC and are counted); nobody answering times
// out with a message that says where it asked. Broadcast across hosts is exercised by
// tests/net/session_test.sh (a node with server = "auto" in a network namespace).
#include "client/session/discovery.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <thread>

#include "server/clock_responder.h"

namespace swimcap::session {
namespace {

proto::Keyring Ring(const std::vector<std::uint8_t>& key) {
  proto::Keyring ring;
  EXPECT_TRUE(ring.Add(1, key).ok());
  return ring;
}

TEST(Discovery, FindsTheServerThatHoldsTheKey) {
  const std::vector<std::uint8_t> key(32, 9);
  server::ClockResponder responder(1, key, Ring(key));
  ASSERT_TRUE(responder.Start("127.0.0.1", 0).ok());
  DiscoveryOptions o;
  o.broadcast = "127.0.0.1";
  o.clock_port = responder.port();
  o.key = key;
  o.node_id = "n1";
  o.max_wait = Seconds(5);
  std::atomic<bool> stop{false};
  auto found = DiscoverServer(o, stop);
  ASSERT_TRUE(found.ok()) << found.error().ToString();
  EXPECT_EQ(*found, "127.0.0.1");
  // The responder counts a reply after sending it: wait for the count, not for luck.
  for (int i = 0; i < 100 && responder.counters().replies == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_GE(responder.counters().replies, 1u);
  // Discovery signs as "<node>.discovery": the node's own clock-sync sender is untouched.
  auto again = DiscoverServer(o, stop);
  ASSERT_TRUE(again.ok()) << again.error().ToString();
  responder.Stop();
}

TEST(Discovery, AServerWithAnotherKeyIsNotOurs) {
  const std::vector<std::uint8_t> theirs(32, 1), ours(32, 2);
  server::ClockResponder responder(1, theirs, Ring(theirs));
  ASSERT_TRUE(responder.Start("127.0.0.1", 0).ok());
  DiscoveryOptions o;
  o.broadcast = "127.0.0.1";
  o.clock_port = responder.port();
  o.key = ours;
  o.reply_timeout = Milliseconds(150);
  o.max_wait = Milliseconds(600);
  std::atomic<bool> stop{false};
  auto found = DiscoverServer(o, stop);
  ASSERT_FALSE(found.ok());
  EXPECT_EQ(found.error().code, ErrorCode::kTimeout);
  // Our requests fail its MAC: it never answers, and says so in its counters.
  EXPECT_EQ(responder.counters().replies, 0u);
  EXPECT_THAT(found.error().message, ::testing::HasSubstr("discovery request(s) to 127.0.0.1:"));
  responder.Stop();
}

TEST(Discovery, ForgedRepliesAreCountedNotTaken) {
  // A host that answers with the right layout but without the key: its replies fail the MAC.
  const std::vector<std::uint8_t> ours(32, 3), forger(32, 4);
  auto fake = clocksync::UdpSocket::Bind("127.0.0.1", 0, {false, false, false});
  ASSERT_TRUE(fake.ok());
  std::atomic<bool> stop{false};
  std::thread forge([&] {
    proto::DatagramSigner signer(1, forger, "server", 1);
    for (int i = 0; i < 20 && !stop; ++i) {
      auto rx = fake->Receive(Milliseconds(100));
      if (!rx.ok() || !rx->has_value()) continue;
      proto::ClockSyncReply reply;
      reply.set_sequence(static_cast<std::uint64_t>(i + 1));
      reply.set_t2_ns(1);
      reply.set_t3_ns(2);
      auto d = signer.SignClockSyncReply(reply, std::nullopt);
      ASSERT_TRUE(d.ok());
      (void)fake->SendTo(*d, (*rx)->from);
    }
  });
  DiscoveryOptions o;
  o.broadcast = "127.0.0.1";
  o.clock_port = fake->local_port();
  o.key = ours;
  o.reply_timeout = Milliseconds(150);
  o.max_wait = Milliseconds(600);
  auto found = DiscoverServer(o, stop);
  stop = true;
  forge.join();
  ASSERT_FALSE(found.ok());
  EXPECT_THAT(found.error().message, ::testing::HasSubstr("failed verification"));
  EXPECT_THAT(found.error().message, ::testing::HasSubstr("bad-mac"));
}

TEST(Discovery, BadOptionsAreRefused) {
  DiscoveryOptions o;
  std::atomic<bool> stop{false};
  EXPECT_EQ(DiscoverServer(o, stop).error().code, ErrorCode::kInvalidArgument);
  o.key.assign(32, 1);
  o.broadcast = "not-an-address";
  EXPECT_FALSE(DiscoverServer(o, stop).ok());
}

}  // namespace
}  // namespace swimcap::session
