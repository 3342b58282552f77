#include "proto/asio_channel.h"

#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/write.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "proto/messages.h"
#include "proto/testing/samples.h"

namespace swimcap::proto {
namespace {

namespace asio = boost::asio;
using asio::ip::tcp;
using ::testing::HasSubstr;

// A loopback socket pair on an io_context run by two threads (handlers of one connection
// are serialized by its strand, different connections run in parallel).
class AsioChannelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    tcp::acceptor acceptor(io_, tcp::endpoint(asio::ip::address_v4::loopback(), 0));
    client_socket_.connect(acceptor.local_endpoint());
    acceptor.accept(server_socket_);
    work_.emplace(io_.get_executor());
    for (int i = 0; i < 2; ++i) threads_.emplace_back([this] { io_.run(); });
  }
  void TearDown() override {
    work_.reset();
    io_.stop();
    for (auto& thread : threads_) thread.join();
  }

  // Waits (bounded) until `done` holds, under the test mutex.
  template <typename Pred>
  bool WaitFor(Pred done) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, std::chrono::seconds(20), done);
  }

  asio::io_context io_;
  tcp::socket client_socket_{io_};
  tcp::socket server_socket_{io_};
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work_;
  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable cv_;
};

TEST_F(AsioChannelTest, EchoKeepsOrderAcrossLargeAndSmallFrames) {
  auto server = FramedConnection::Create(std::move(server_socket_));
  auto client = FramedConnection::Create(std::move(client_socket_));
  std::vector<Envelope> sent;
  for (int round = 0; round < 10; ++round)
    for (const Envelope& e : testing::SampleEnvelopes()) sent.push_back(e);
  Envelope big;
  *big.mutable_preview_reply() = testing::SamplePreviewReply();
  std::string jpeg = big.preview_reply().jpeg();
  jpeg.resize(2 << 20, 'j');
  big.mutable_preview_reply()->set_jpeg(jpeg);
  sent.insert(sent.begin() + 5, big);

  std::vector<Envelope> received;
  std::optional<swimcap::Error> server_closed, client_closed;
  server->Start([&server](Envelope&& e) { ASSERT_TRUE(server->Send(e).ok()); },
                [&](const swimcap::Error& reason) {
                  std::lock_guard lock(mutex_);
                  server_closed = reason;
                  cv_.notify_all();
                });
  client->Start(
      [&](Envelope&& e) {
        std::lock_guard lock(mutex_);
        received.push_back(std::move(e));
        cv_.notify_all();
      },
      [&](const swimcap::Error& reason) {
        std::lock_guard lock(mutex_);
        client_closed = reason;
        cv_.notify_all();
      });
  // Send from two threads: each thread's own frames keep their order.
  std::thread other([&] {
    for (std::size_t i = 0; i < sent.size(); i += 2) ASSERT_TRUE(client->Send(sent[i]).ok());
  });
  other.join();
  for (std::size_t i = 1; i < sent.size(); i += 2) ASSERT_TRUE(client->Send(sent[i]).ok());
  ASSERT_TRUE(WaitFor([&] { return received.size() == sent.size(); })) << received.size();
  {
    std::lock_guard lock(mutex_);
    std::size_t even = 0, odd = 1, big_seen = 0;
    for (const Envelope& got : received) {
      const std::string bytes = got.SerializeAsString();
      if (got.has_preview_reply() && got.preview_reply().jpeg().size() > 1000) ++big_seen;
      if (even < sent.size() && bytes == sent[even].SerializeAsString()) {
        even += 2;
      } else if (odd < sent.size() && bytes == sent[odd].SerializeAsString()) {
        odd += 2;
      } else {
        ADD_FAILURE() << "frame out of order: " << EnvelopeMessageName(got);
      }
    }
    EXPECT_EQ(big_seen, 1u);
  }
  EXPECT_EQ(server->frames_received(), sent.size());

  client->Close();
  ASSERT_TRUE(WaitFor([&] { return server_closed && client_closed; }));
  EXPECT_EQ(client_closed->message, "closed locally");
  EXPECT_EQ(server_closed->code, swimcap::ErrorCode::kUnavailable);
  EXPECT_THAT(server_closed->message, HasSubstr("peer closed the connection"));
  EXPECT_EQ(client->Send(sent[0]).error().code, swimcap::ErrorCode::kUnavailable);
  EXPECT_EQ(client->queued_bytes(), 0u);
}

TEST_F(AsioChannelTest, FramingErrorClosesWithTheReasonAfterDeliveringGoodFrames) {
  auto server = FramedConnection::Create(std::move(server_socket_));
  std::vector<Envelope> received;
  std::optional<swimcap::Error> closed;
  server->Start(
      [&](Envelope&& e) {
        std::lock_guard lock(mutex_);
        received.push_back(std::move(e));
      },
      [&](const swimcap::Error& reason) {
        std::lock_guard lock(mutex_);
        closed = reason;
        cv_.notify_all();
      });
  auto good = EncodeFrame(testing::SampleEnvelopes()[0]);
  ASSERT_TRUE(good.ok());
  std::vector<std::uint8_t> bytes = *good;
  for (std::uint8_t b : {0xFF, 0xFF, 0xFF, 0xFF}) bytes.push_back(b);  // 4 GiB header
  asio::write(client_socket_, asio::buffer(bytes));
  ASSERT_TRUE(WaitFor([&] { return closed.has_value(); }));
  std::lock_guard lock(mutex_);
  EXPECT_EQ(received.size(), 1u);
  EXPECT_EQ(closed->code, swimcap::ErrorCode::kProtocol);
  EXPECT_THAT(closed->message, HasSubstr("frame 2: length 4294967295 bytes exceeds the limit"));
}

TEST_F(AsioChannelTest, BoundedWriteQueueRefusesInsteadOfBuffering) {
  FramedConnectionOptions options;
  options.max_queued_bytes = 300'000;
  // The peer never reads: the kernel buffers fill and the queue must stop growing.
  auto client = FramedConnection::Create(std::move(client_socket_), options);
  client->Start([](Envelope&&) {}, [](const swimcap::Error&) {});
  Envelope big;
  *big.mutable_preview_reply() = testing::SamplePreviewReply();
  std::string jpeg = big.preview_reply().jpeg();
  jpeg.resize(100'000, 'j');
  big.mutable_preview_reply()->set_jpeg(jpeg);
  int refused = 0;
  for (int i = 0; i < 200 && refused == 0; ++i) {
    const Status status = client->Send(big);
    if (!status.ok()) {
      ++refused;
      EXPECT_EQ(status.error().code, swimcap::ErrorCode::kResourceExhausted);
      EXPECT_THAT(status.error().message, HasSubstr("write queue full"));
    }
  }
  EXPECT_EQ(refused, 1);
  EXPECT_LE(client->queued_bytes(), options.max_queued_bytes);
  EXPECT_FALSE(client->closed());
  // Oversized and empty envelopes are refused at Send() too.
  EXPECT_FALSE(client->Send(Envelope()).ok());
  client->Close();
}

}  // namespace
}  // namespace swimcap::proto
