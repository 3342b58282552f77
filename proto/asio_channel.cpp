#include "proto/asio_channel.h"

#include <boost/asio/bind_executor.hpp>
#include <boost/asio/buffer.hpp>
#include <boost/asio/error.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>

namespace swimcap::proto {

namespace asio = boost::asio;

std::shared_ptr<FramedConnection> FramedConnection::Create(asio::ip::tcp::socket socket,
                                                           FramedConnectionOptions options) {
  return std::shared_ptr<FramedConnection>(new FramedConnection(std::move(socket), options));
}

FramedConnection::FramedConnection(asio::ip::tcp::socket socket, FramedConnectionOptions options)
    : socket_(std::move(socket)),
      strand_(asio::make_strand(socket_.get_executor())),
      options_(options),
      decoder_(options.max_message_bytes),
      read_buffer_(options.read_chunk_bytes == 0 ? 4096 : options.read_chunk_bytes) {}

void FramedConnection::Start(MessageHandler on_message, CloseHandler on_close) {
  asio::post(strand_, [self = shared_from_this(), on_message = std::move(on_message),
                       on_close = std::move(on_close)]() mutable {
    self->on_message_ = std::move(on_message);
    self->on_close_ = std::move(on_close);
    if (!self->closed_) self->DoRead();
  });
}

void FramedConnection::DoRead() {
  socket_.async_read_some(
      asio::buffer(read_buffer_),
      asio::bind_executor(strand_, [self = shared_from_this()](const boost::system::error_code& ec,
                                                               std::size_t n) {
        if (self->closed_) return;
        if (ec) {
          if (ec == asio::error::eof && self->decoder_.at_frame_boundary()) {
            self->Shutdown(MakeError(swimcap::ErrorCode::kUnavailable, "peer closed the connection"));
          } else if (ec == asio::error::eof) {
            self->Shutdown(MakeError(swimcap::ErrorCode::kProtocol,
                                     "peer closed the connection in the middle of a frame"));
          } else {
            self->Shutdown(MakeError(swimcap::ErrorCode::kUnavailable, "reading: {}", ec.message()));
          }
          return;
        }
        const Status fed = self->decoder_.Feed(self->read_buffer_.data(), n);
        // Frames decoded before a framing error are still delivered, in order.
        while (auto envelope = self->decoder_.Next()) {
          ++self->frames_received_;
          if (self->on_message_) self->on_message_(std::move(*envelope));
          if (self->closed_) return;  // the handler closed the connection
        }
        if (!fed) {
          self->Shutdown(fed.error());
          return;
        }
        self->DoRead();
      }));
}

Status FramedConnection::Send(const Envelope& envelope) {
  if (closed_flag_) return MakeError(swimcap::ErrorCode::kUnavailable, "connection is closed");
  SWIMCAP_ASSIGN_OR_RETURN(auto frame, EncodeFrame(envelope, options_.max_message_bytes));
  const std::size_t size = frame.size();
  std::size_t queued = queued_bytes_.load();
  do {
    if (queued + size > options_.max_queued_bytes)
      return MakeError(swimcap::ErrorCode::kResourceExhausted,
                       "write queue full: {} bytes queued, {} more would exceed {}", queued, size,
                       options_.max_queued_bytes);
  } while (!queued_bytes_.compare_exchange_weak(queued, queued + size));
  asio::post(strand_, [self = shared_from_this(), frame = std::move(frame)]() mutable {
    if (self->closed_) {
      self->queued_bytes_ -= frame.size();
      return;
    }
    self->write_queue_.push_back(std::move(frame));
    if (!self->writing_) self->DoWrite();
  });
  return OkStatus();
}

void FramedConnection::DoWrite() {
  writing_ = true;
  asio::async_write(
      socket_, asio::buffer(write_queue_.front()),
      asio::bind_executor(strand_, [self = shared_from_this()](const boost::system::error_code& ec,
                                                               std::size_t) {
        // The frame in flight stays queued until here, even across Shutdown(): the socket
        // may still be reading from its buffer on another thread until completion.
        self->writing_ = false;
        self->queued_bytes_ -= self->write_queue_.front().size();
        self->write_queue_.pop_front();
        if (self->closed_) return;
        if (ec) {
          self->Shutdown(MakeError(swimcap::ErrorCode::kUnavailable, "writing: {}", ec.message()));
          return;
        }
        if (!self->write_queue_.empty()) self->DoWrite();
      }));
}

void FramedConnection::Close() {
  asio::post(strand_, [self = shared_from_this()] {
    self->Shutdown(MakeError(swimcap::ErrorCode::kUnavailable, "closed locally"));
  });
}

void FramedConnection::Shutdown(swimcap::Error reason) {
  if (closed_) return;
  closed_ = true;
  closed_flag_ = true;
  boost::system::error_code ignored;
  socket_.shutdown(asio::ip::tcp::socket::shutdown_both, ignored);
  socket_.close(ignored);
  // Drop what was not started; the frame in flight (if any) is released by its handler.
  while (write_queue_.size() > (writing_ ? 1u : 0u)) {
    queued_bytes_ -= write_queue_.back().size();
    write_queue_.pop_back();
  }
  if (on_close_) {
    CloseHandler on_close = std::move(on_close_);
    on_close_ = nullptr;
    on_message_ = nullptr;  // breaks cycles through captured shared_ptrs
    on_close(reason);
  }
}

}  // namespace swimcap::proto
