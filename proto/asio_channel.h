// The framed control channel over a Boost.Asio TCP socket: an async read loop that hands
// every decoded Envelope to a callback, and a bounded write queue. The server keeps one
// per node, the client one to the server.
//
// Threading: every handler runs on the connection's strand, so on_message and on_close
// never run concurrently with each other. Send() and Close() may be called from any
// thread. on_close runs exactly once, with the reason (peer closed: kUnavailable; framing
// error: kProtocol; Close(): kUnavailable "closed locally"; write queue full is refused by
// Send() without closing).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <vector>

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/strand.hpp>

#include "common/result.h"
#include "proto/framing.h"
#include "proto/swimcap.pb.h"

namespace swimcap::proto {

struct FramedConnectionOptions {
  /// Largest frame accepted or sent (both ends must agree).
  std::size_t max_message_bytes = kDefaultMaxMessageBytes;
  /// Bytes of encoded frames waiting to be written; Send() beyond this is refused with
  /// kResourceExhausted (a stalled peer must not make us buffer without bound). Room for a
  /// few full-size previews.
  std::size_t max_queued_bytes = std::size_t{16} << 20;
  /// Size of each async read.
  std::size_t read_chunk_bytes = 64 * 1024;
};

class FramedConnection : public std::enable_shared_from_this<FramedConnection> {
 public:
  using MessageHandler = std::function<void(Envelope&& envelope)>;
  using CloseHandler = std::function<void(const swimcap::Error& reason)>;

  /// `socket` must be connected. Nothing happens until Start().
  static std::shared_ptr<FramedConnection> Create(boost::asio::ip::tcp::socket socket,
                                                  FramedConnectionOptions options = {});

  /// Starts the read loop. Call once.
  void Start(MessageHandler on_message, CloseHandler on_close);

  /// Encodes and queues one frame. Fails (without closing) when the envelope is empty or
  /// too large, or the queue is full; fails with kUnavailable after close.
  Status Send(const Envelope& envelope);

  /// Closes the socket; pending writes are dropped. on_close gets "closed locally".
  void Close();

  std::size_t queued_bytes() const { return queued_bytes_.load(); }
  bool closed() const { return closed_flag_.load(); }
  std::uint64_t frames_received() const { return frames_received_.load(); }

 private:
  FramedConnection(boost::asio::ip::tcp::socket socket, FramedConnectionOptions options);
  void DoRead();
  void DoWrite();
  void Shutdown(swimcap::Error reason);

  boost::asio::ip::tcp::socket socket_;
  boost::asio::strand<boost::asio::any_io_executor> strand_;
  FramedConnectionOptions options_;
  FrameDecoder decoder_;
  std::vector<std::uint8_t> read_buffer_;
  std::deque<std::vector<std::uint8_t>> write_queue_;  // strand only
  bool writing_ = false;                               // strand only
  bool closed_ = false;                                // strand only
  std::atomic<bool> closed_flag_{false};               // any thread, for Send()
  std::atomic<std::size_t> queued_bytes_{0};
  std::atomic<std::uint64_t> frames_received_{0};
  MessageHandler on_message_;
  CloseHandler on_close_;
};

}  // namespace swimcap::proto
