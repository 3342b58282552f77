#include "proto/framing.h"

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "proto/messages.h"

namespace swimcap::proto {
namespace {

std::uint32_t ReadBigEndian32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}

void WriteBigEndian32(std::uint32_t value, std::uint8_t* p) {
  p[0] = static_cast<std::uint8_t>(value >> 24);
  p[1] = static_cast<std::uint8_t>(value >> 16);
  p[2] = static_cast<std::uint8_t>(value >> 8);
  p[3] = static_cast<std::uint8_t>(value);
}

// Waits until fd is ready for `events`; errors other than EINTR are returned.
Status WaitReady(int fd, short events) {
  pollfd p{fd, events, 0};
  for (;;) {
    const int n = ::poll(&p, 1, -1);
    if (n >= 0) return OkStatus();
    if (errno != EINTR)
      return MakeError(swimcap::ErrorCode::kIo, "poll on fd {}: {}", fd, std::strerror(errno));
  }
}

}  // namespace

Result<std::vector<std::uint8_t>> EncodeFrame(const Envelope& envelope,
                                              std::size_t max_message_bytes) {
  const std::size_t size = envelope.ByteSizeLong();
  if (size == 0)
    return MakeError(swimcap::ErrorCode::kInvalidArgument,
                     "encoding frame: envelope has no message set (would be a zero-length frame)");
  if (size > max_message_bytes || size > 0xFFFFFFFFu)
    return MakeError(swimcap::ErrorCode::kResourceExhausted,
                     "encoding frame: {} message of {} bytes exceeds the limit of {} bytes",
                     EnvelopeMessageName(envelope), size, max_message_bytes);
  std::vector<std::uint8_t> frame(kFrameHeaderBytes + size);
  WriteBigEndian32(static_cast<std::uint32_t>(size), frame.data());
  if (!envelope.SerializeWithCachedSizesToArray(frame.data() + kFrameHeaderBytes))
    return MakeError(swimcap::ErrorCode::kInternal, "encoding frame: serialization failed");
  return frame;
}

FrameDecoder::FrameDecoder(std::size_t max_message_bytes)
    : max_message_bytes_(std::min<std::size_t>(max_message_bytes, 0x7FFFFFFF)) {}

Status FrameDecoder::Fail(swimcap::Error error) {
  status_ = std::move(error);
  std::vector<std::uint8_t>().swap(body_);  // release the partial body now; the decoder never resumes
  in_body_ = false;
  return status_;
}

Status FrameDecoder::Feed(std::span<const std::uint8_t> bytes) {
  if (!status_) return status_;
  std::size_t pos = 0;
  while (pos < bytes.size()) {
    if (!in_body_) {
      const std::size_t take = std::min(kFrameHeaderBytes - header_fill_, bytes.size() - pos);
      std::memcpy(header_ + header_fill_, bytes.data() + pos, take);
      header_fill_ += take;
      pos += take;
      if (header_fill_ < kFrameHeaderBytes) break;
      // The length is checked before anything is allocated for the body.
      const std::uint32_t length = ReadBigEndian32(header_);
      if (length == 0)
        return Fail(MakeError(swimcap::ErrorCode::kProtocol,
                              "frame {}: zero-length frame (an Envelope always has a message)",
                              frames_decoded_ + 1));
      if (length > max_message_bytes_)
        return Fail(MakeError(swimcap::ErrorCode::kProtocol,
                              "frame {}: length {} bytes exceeds the limit of {} bytes",
                              frames_decoded_ + 1, length, max_message_bytes_));
      header_fill_ = 0;
      in_body_ = true;
      body_size_ = length;
      body_.clear();
      body_.reserve(length);
      continue;
    }
    const std::size_t take = std::min(body_size_ - body_.size(), bytes.size() - pos);
    body_.insert(body_.end(), bytes.begin() + static_cast<std::ptrdiff_t>(pos),
                 bytes.begin() + static_cast<std::ptrdiff_t>(pos + take));
    pos += take;
    if (body_.size() < body_size_) break;
    Envelope envelope;
    if (!envelope.ParseFromArray(body_.data(), static_cast<int>(body_.size())))
      return Fail(MakeError(swimcap::ErrorCode::kProtocol,
                            "frame {}: {} bytes are not a valid Envelope", frames_decoded_ + 1,
                            body_size_));
    ready_.push_back(std::move(envelope));
    ++frames_decoded_;
    in_body_ = false;
    std::vector<std::uint8_t>().swap(body_);  // frames are often large previews; do not keep the peak allocation
  }
  return OkStatus();
}

std::optional<Envelope> FrameDecoder::Next() {
  if (ready_.empty()) return std::nullopt;
  Envelope envelope = std::move(ready_.front());
  ready_.pop_front();
  return envelope;
}

Status WriteAll(int fd, std::span<const std::uint8_t> bytes) {
  bool is_socket = true;
  std::size_t done = 0;
  while (done < bytes.size()) {
    ssize_t n;
    if (is_socket) {
      n = ::send(fd, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
      if (n < 0 && errno == ENOTSOCK) {
        is_socket = false;
        continue;
      }
    } else {
      n = ::write(fd, bytes.data() + done, bytes.size() - done);
    }
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      SWIMCAP_RETURN_IF_ERROR(WaitReady(fd, POLLOUT));
      continue;
    }
    if (n < 0 && (errno == EPIPE || errno == ECONNRESET))
      return MakeError(swimcap::ErrorCode::kUnavailable,
                       "writing to fd {}: peer closed the connection after {} of {} bytes", fd,
                       done, bytes.size());
    return MakeError(swimcap::ErrorCode::kIo, "writing to fd {}: {}", fd,
                     n < 0 ? std::strerror(errno) : "write returned 0");
  }
  return OkStatus();
}

Status WriteFrame(int fd, const Envelope& envelope, std::size_t max_message_bytes) {
  SWIMCAP_ASSIGN_OR_RETURN(auto frame, EncodeFrame(envelope, max_message_bytes));
  return WriteAll(fd, frame);
}

Result<Envelope> ReadFrame(int fd, FrameDecoder& decoder) {
  // Small enough for the stack, large enough that a preview takes few syscalls.
  std::uint8_t buffer[16384];
  for (;;) {
    if (auto envelope = decoder.Next()) return std::move(*envelope);
    if (decoder.failed()) return decoder.status().error();
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n > 0) {
      if (auto fed = decoder.Feed(buffer, static_cast<std::size_t>(n)); !fed) return fed.error();
      continue;
    }
    if (n == 0) {
      if (decoder.at_frame_boundary())
        return MakeError(swimcap::ErrorCode::kUnavailable,
                         "reading fd {}: peer closed the connection", fd);
      return MakeError(swimcap::ErrorCode::kProtocol,
                       "reading fd {}: connection closed in the middle of a frame", fd);
    }
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) {
      SWIMCAP_RETURN_IF_ERROR(WaitReady(fd, POLLIN));
      continue;
    }
    if (errno == ECONNRESET)
      return MakeError(swimcap::ErrorCode::kUnavailable, "reading fd {}: connection reset", fd);
    return MakeError(swimcap::ErrorCode::kIo, "reading fd {}: {}", fd, std::strerror(errno));
  }
}

}  // namespace swimcap::proto
