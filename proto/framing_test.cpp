#include "proto/framing.h"

#include <atomic>
#include <csignal>
#include <random>
#include <thread>

#include <fcntl.h>
#include <pthread.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "proto/messages.h"
#include "proto/testing/samples.h"

namespace swimcap::proto {
namespace {

using ::testing::HasSubstr;
using testing::SampleEnvelopes;

std::vector<std::uint8_t> EncodeAll(const std::vector<Envelope>& envelopes) {
  std::vector<std::uint8_t> stream;
  for (const Envelope& envelope : envelopes) {
    auto frame = EncodeFrame(envelope);
    EXPECT_TRUE(frame.ok());
    stream.insert(stream.end(), frame->begin(), frame->end());
  }
  return stream;
}

void ExpectSameEnvelopes(FrameDecoder& decoder, const std::vector<Envelope>& expected) {
  ASSERT_EQ(decoder.pending(), expected.size());
  for (const Envelope& want : expected) {
    auto got = decoder.Next();
    ASSERT_TRUE(got.has_value());
    EXPECT_EQ(got->SerializeAsString(), want.SerializeAsString()) << EnvelopeMessageName(want);
  }
  EXPECT_FALSE(decoder.Next().has_value());
}

std::vector<std::uint8_t> Header(std::uint32_t length) {
  return {static_cast<std::uint8_t>(length >> 24), static_cast<std::uint8_t>(length >> 16),
          static_cast<std::uint8_t>(length >> 8), static_cast<std::uint8_t>(length)};
}

TEST(Framing, HeaderIsBigEndianLength) {
  Envelope envelope = SampleEnvelopes()[0];
  auto frame = EncodeFrame(envelope);
  ASSERT_TRUE(frame.ok());
  const std::size_t body = envelope.ByteSizeLong();
  ASSERT_EQ(frame->size(), body + 4);
  EXPECT_EQ(std::vector<std::uint8_t>(frame->begin(), frame->begin() + 4),
            Header(static_cast<std::uint32_t>(body)));
}

TEST(Framing, WholeStreamAtOnce) {
  const auto envelopes = SampleEnvelopes();
  FrameDecoder decoder;
  ASSERT_TRUE(decoder.Feed(EncodeAll(envelopes)).ok());
  EXPECT_TRUE(decoder.at_frame_boundary());
  EXPECT_EQ(decoder.frames_decoded(), envelopes.size());
  ExpectSameEnvelopes(decoder, envelopes);
}

TEST(Framing, OneByteAtATime) {
  const auto envelopes = SampleEnvelopes();
  const auto stream = EncodeAll(envelopes);
  FrameDecoder decoder;
  std::size_t completed = 0;
  for (std::size_t i = 0; i < stream.size(); ++i) {
    ASSERT_TRUE(decoder.Feed(&stream[i], 1).ok()) << "byte " << i;
    if (decoder.pending() > completed) completed = decoder.pending();
  }
  EXPECT_EQ(completed, envelopes.size());
  ExpectSameEnvelopes(decoder, envelopes);
}

TEST(Framing, RandomChunkSizes) {
  const auto envelopes = SampleEnvelopes();
  const auto stream = EncodeAll(envelopes);
  std::mt19937 rng(20261214);
  for (int round = 0; round < 200; ++round) {
    FrameDecoder decoder;
    std::uniform_int_distribution<std::size_t> chunk(0, round % 2 ? 7 : 300);
    std::size_t pos = 0;
    while (pos < stream.size()) {
      const std::size_t n = std::min(chunk(rng), stream.size() - pos);
      ASSERT_TRUE(decoder.Feed(stream.data() + pos, n).ok());
      pos += n;
    }
    ExpectSameEnvelopes(decoder, envelopes);
  }
}

TEST(Framing, FourGibLengthRejectedFromTheHeaderWithoutAllocating) {
  FrameDecoder decoder;
  const auto header = Header(0xFFFFFFFFu);
  ASSERT_TRUE(decoder.Feed(header.data(), 3).ok());  // not yet known
  EXPECT_FALSE(decoder.failed());
  const Status status = decoder.Feed(header.data() + 3, 1);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.error().code, swimcap::ErrorCode::kProtocol);
  EXPECT_EQ(status.error().message,
            "frame 1: length 4294967295 bytes exceeds the limit of 4194304 bytes");
  EXPECT_EQ(decoder.body_capacity(), 0u);
}

TEST(Framing, ConfigurableLimitIsInclusive) {
  Envelope envelope;
  envelope.mutable_error()->set_code(ERROR_CODE_IO);
  envelope.mutable_error()->set_message(std::string(90, 'x'));
  const std::size_t size = envelope.ByteSizeLong();
  auto frame = EncodeFrame(envelope, size);
  ASSERT_TRUE(frame.ok());
  FrameDecoder exact(size);
  EXPECT_TRUE(exact.Feed(*frame).ok());
  EXPECT_EQ(exact.pending(), 1u);
  FrameDecoder tight(size - 1);
  EXPECT_THAT(tight.Feed(*frame).error().message, HasSubstr("exceeds the limit"));
  EXPECT_EQ(tight.body_capacity(), 0u);
  // The encoder refuses what the peer would refuse.
  EXPECT_THAT(EncodeFrame(envelope, size - 1).error().message, HasSubstr("error message of"));
}

TEST(Framing, ZeroLengthIsAnError) {
  FrameDecoder decoder;
  const auto header = Header(0);
  EXPECT_THAT(decoder.Feed(header).error().message, HasSubstr("frame 1: zero-length frame"));
  EXPECT_THAT(EncodeFrame(Envelope()).error().message, HasSubstr("no message set"));
}

TEST(Framing, GarbagePayloadIsAnErrorAndTheDecoderStaysFailed) {
  const auto envelopes = SampleEnvelopes();
  auto stream = EncodeAll({envelopes[0]});
  const std::vector<std::uint8_t> garbage = {0, 0, 0, 5, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};
  stream.insert(stream.end(), garbage.begin(), garbage.end());
  FrameDecoder decoder;
  const Status status = decoder.Feed(stream);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.error().message, "frame 2: 5 bytes are not a valid Envelope");
  EXPECT_EQ(decoder.pending(), 1u);  // the good frame before it is still delivered
  // Sticky: a perfectly good frame afterwards is not decoded.
  const auto good = EncodeAll({envelopes[1]});
  EXPECT_EQ(decoder.Feed(good).error().message, status.error().message);
  EXPECT_EQ(decoder.pending(), 1u);
  EXPECT_TRUE(decoder.failed());
}

TEST(Framing, LargePreviewFrame) {
  Envelope envelope;
  *envelope.mutable_preview_reply() = testing::SamplePreviewReply();
  std::string jpeg = envelope.preview_reply().jpeg();
  jpeg.resize(3 << 20, '\x55');
  envelope.mutable_preview_reply()->set_jpeg(jpeg);
  auto frame = EncodeFrame(envelope);
  ASSERT_TRUE(frame.ok());
  FrameDecoder decoder;
  ASSERT_TRUE(decoder.Feed(*frame).ok());
  auto got = decoder.Next();
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->preview_reply().jpeg().size(), jpeg.size());
  EXPECT_TRUE(ValidateEnvelope(*got).ok());
  EXPECT_EQ(decoder.body_capacity(), 0u);  // peak allocation released after the frame
}

// --- blocking helpers over descriptors -------------------------------------------------

struct SocketPair {
  int fds[2] = {-1, -1};
  SocketPair() { EXPECT_EQ(::socketpair(AF_UNIX, SOCK_STREAM, 0, fds), 0); }
  ~SocketPair() {
    for (int fd : fds)
      if (fd >= 0) ::close(fd);
  }
  void Close(int i) {
    ::close(fds[i]);
    fds[i] = -1;
  }
};

TEST(FramingFd, EofBetweenFramesAndInsideAFrame) {
  {
    SocketPair pair;
    ASSERT_TRUE(WriteFrame(pair.fds[0], SampleEnvelopes()[0]).ok());
    pair.Close(0);
    FrameDecoder decoder;
    auto first = ReadFrame(pair.fds[1], decoder);
    ASSERT_TRUE(first.ok()) << first.error().message;
    EXPECT_TRUE(first->has_hello());
    auto eof = ReadFrame(pair.fds[1], decoder);
    ASSERT_FALSE(eof.ok());
    EXPECT_EQ(eof.error().code, swimcap::ErrorCode::kUnavailable);
    EXPECT_THAT(eof.error().message, HasSubstr("peer closed the connection"));
  }
  {
    SocketPair pair;
    auto frame = EncodeFrame(SampleEnvelopes()[0]);
    ASSERT_TRUE(frame.ok());
    ASSERT_TRUE(WriteAll(pair.fds[0], std::span(frame->data(), frame->size() - 3)).ok());
    pair.Close(0);
    FrameDecoder decoder;
    auto cut = ReadFrame(pair.fds[1], decoder);
    ASSERT_FALSE(cut.ok());
    EXPECT_EQ(cut.error().code, swimcap::ErrorCode::kProtocol);
    EXPECT_THAT(cut.error().message, HasSubstr("in the middle of a frame"));
  }
}

TEST(FramingFd, ReadFrameReportsDecoderErrors) {
  SocketPair pair;
  const auto header = Header(0x7FFFFFFF);
  ASSERT_TRUE(WriteAll(pair.fds[0], header).ok());
  FrameDecoder decoder;
  auto result = ReadFrame(pair.fds[1], decoder);
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.error().message, HasSubstr("exceeds the limit"));
}

TEST(FramingFd, WriteToClosedPeerIsUnavailableNotSigpipe) {
  SocketPair pair;
  pair.Close(1);
  const Status status = WriteFrame(pair.fds[0], SampleEnvelopes()[0]);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.error().code, swimcap::ErrorCode::kUnavailable);
}

TEST(FramingFd, WorksOnPipesToo) {
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  ASSERT_TRUE(WriteFrame(fds[1], SampleEnvelopes()[3]).ok());
  FrameDecoder decoder;
  auto got = ReadFrame(fds[0], decoder);
  ::close(fds[0]);
  ::close(fds[1]);
  ASSERT_TRUE(got.ok()) << got.error().message;
  EXPECT_TRUE(got->has_status_report());
}

void NoOpHandler(int) {}

// A tiny send buffer forces many partial writes; a non-blocking writer also hits EAGAIN;
// SIGUSR1 without SA_RESTART interrupts the blocking one with EINTR. The reader thread
// reads slowly in small pieces and checks every frame.
void RunPartialWriteTest(bool nonblocking_writer) {
  struct sigaction action = {};
  action.sa_handler = NoOpHandler;
  sigemptyset(&action.sa_mask);
  action.sa_flags = 0;  // no SA_RESTART: blocked calls return EINTR
  struct sigaction old_action = {};
  ASSERT_EQ(::sigaction(SIGUSR1, &action, &old_action), 0);

  SocketPair pair;
  int sndbuf = 1024;  // the kernel rounds up to its minimum (a few KiB)
  ASSERT_EQ(::setsockopt(pair.fds[0], SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf), 0);
  ASSERT_EQ(::setsockopt(pair.fds[1], SOL_SOCKET, SO_RCVBUF, &sndbuf, sizeof sndbuf), 0);
  int effective = 0;
  socklen_t len = sizeof effective;
  ASSERT_EQ(::getsockopt(pair.fds[0], SOL_SOCKET, SO_SNDBUF, &effective, &len), 0);
  // Far below one 200 kB frame: every large frame needs many partial writes.
  ASSERT_LT(effective, 100'000);
  if (nonblocking_writer) {
    const int flags = ::fcntl(pair.fds[0], F_GETFL);
    ASSERT_EQ(::fcntl(pair.fds[0], F_SETFL, flags | O_NONBLOCK), 0);
  }

  std::vector<Envelope> envelopes;
  for (int round = 0; round < 3; ++round) {
    for (const Envelope& e : SampleEnvelopes()) envelopes.push_back(e);
    Envelope big;
    *big.mutable_preview_reply() = testing::SamplePreviewReply();
    std::string jpeg = big.preview_reply().jpeg();
    jpeg.resize(200'000 + 7 * round);
    for (std::size_t i = 4; i < jpeg.size(); ++i) jpeg[i] = static_cast<char>(i * 31 + round);
    big.mutable_preview_reply()->set_jpeg(jpeg);
    envelopes.push_back(big);
  }

  std::atomic<bool> writer_done{false};
  Status write_status;
  std::thread writer([&] {
    for (const Envelope& envelope : envelopes) {
      write_status = WriteFrame(pair.fds[0], envelope);
      if (!write_status.ok()) break;
    }
    writer_done = true;
  });
  const pthread_t writer_handle = writer.native_handle();
  std::thread interrupter([&] {
    while (!writer_done) {
      ::pthread_kill(writer_handle, SIGUSR1);
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });

  FrameDecoder decoder;
  std::size_t received = 0;
  std::string mismatch;
  std::uint8_t buffer[777];
  while (received < envelopes.size()) {
    const ssize_t n = ::read(pair.fds[1], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    ASSERT_GT(n, 0) << "reader: " << std::strerror(errno);
    ASSERT_TRUE(decoder.Feed(buffer, static_cast<std::size_t>(n)).ok());
    while (auto envelope = decoder.Next()) {
      if (envelope->SerializeAsString() != envelopes[received].SerializeAsString())
        mismatch = fmt::format("frame {} differs", received);
      ++received;
    }
  }
  writer.join();
  interrupter.join();
  ::sigaction(SIGUSR1, &old_action, nullptr);
  EXPECT_TRUE(write_status.ok()) << write_status.error().message;
  EXPECT_EQ(mismatch, "");
  EXPECT_EQ(received, envelopes.size());
}

TEST(FramingFd, PartialWritesWithTinySendBufferAndSignals) { RunPartialWriteTest(false); }
TEST(FramingFd, PartialWritesOnNonBlockingSocket) { RunPartialWriteTest(true); }

TEST(FramingFd, ReadFrameAcrossThreadsKeepsOrder) {
  SocketPair pair;
  const auto envelopes = SampleEnvelopes();
  std::thread writer([&] {
    for (int round = 0; round < 20; ++round)
      for (const Envelope& envelope : envelopes) ASSERT_TRUE(WriteFrame(pair.fds[0], envelope).ok());
    ::shutdown(pair.fds[0], SHUT_WR);
  });
  FrameDecoder decoder;
  std::size_t count = 0;
  for (;;) {
    auto envelope = ReadFrame(pair.fds[1], decoder);
    if (!envelope.ok()) {
      EXPECT_EQ(envelope.error().code, swimcap::ErrorCode::kUnavailable) << envelope.error().message;
      break;
    }
    EXPECT_EQ(envelope->message_case(), envelopes[count % envelopes.size()].message_case());
    ++count;
  }
  writer.join();
  EXPECT_EQ(count, 20 * envelopes.size());
}

}  // namespace
}  // namespace swimcap::proto
