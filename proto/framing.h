// TCP framing of the control channel: each frame is a 4-byte big-endian length N followed
// by N bytes of serialized Envelope. 0 < N <= max_message_bytes.
//
// FrameDecoder is incremental (feed whatever read() returned, even one byte at a time)
// and enforces the maximum from the length header before allocating anything for the
// body, so a hostile "4 GiB" header costs nothing. The first error (zero length,
// oversized, unparseable Envelope) is sticky: the stream has lost its framing and the
// caller closes the connection.
//
// WriteFrame/ReadFrame are blocking helpers over a file descriptor (partial writes,
// EINTR, and non-blocking descriptors via poll). The Asio helpers are in
// proto/asio_channel.h.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "common/result.h"
#include "proto/swimcap.pb.h"

namespace swimcap::proto {

inline constexpr std::size_t kFrameHeaderBytes = 4;
/// Default frame limit: room for a full-size preview JPEG of a 1080p frame.
inline constexpr std::size_t kDefaultMaxMessageBytes = std::size_t{4} << 20;

/// Serializes `envelope` into a frame (header + body). Fails if the envelope is larger than
/// `max_message_bytes` (the peer would reject it) or empty (nothing set serializes to zero
/// bytes, which the protocol forbids).
Result<std::vector<std::uint8_t>> EncodeFrame(const Envelope& envelope,
                                              std::size_t max_message_bytes =
                                                  kDefaultMaxMessageBytes);

class FrameDecoder {
 public:
  /// `max_message_bytes` is clamped to 2^31 - 1 (protobuf's own limit).
  explicit FrameDecoder(std::size_t max_message_bytes = kDefaultMaxMessageBytes);

  /// Consumes `bytes`; complete Envelopes become available through Next(). Returns the
  /// decoder's error once it has failed (then and on every later call).
  Status Feed(std::span<const std::uint8_t> bytes);
  Status Feed(const void* data, std::size_t size) {
    return Feed(std::span<const std::uint8_t>(static_cast<const std::uint8_t*>(data), size));
  }

  /// The oldest complete Envelope not yet taken, if any.
  std::optional<Envelope> Next();
  /// Envelopes decoded and not yet taken.
  std::size_t pending() const { return ready_.size(); }

  bool failed() const { return !status_.ok(); }
  const Status& status() const { return status_; }
  /// True between frames (no partial header or body buffered): a clean place for EOF.
  bool at_frame_boundary() const { return header_fill_ == 0 && !in_body_; }
  /// Bytes allocated for the body being assembled (0 between frames); lets tests check
  /// that a bad length header never allocates.
  std::size_t body_capacity() const { return body_.capacity(); }
  std::size_t max_message_bytes() const { return max_message_bytes_; }
  /// Frames decoded since construction (including ones taken by Next()).
  std::uint64_t frames_decoded() const { return frames_decoded_; }

 private:
  Status Fail(swimcap::Error error);

  std::size_t max_message_bytes_;
  std::uint8_t header_[kFrameHeaderBytes] = {};
  std::size_t header_fill_ = 0;
  bool in_body_ = false;
  std::size_t body_size_ = 0;
  std::vector<std::uint8_t> body_;
  std::deque<Envelope> ready_;
  std::uint64_t frames_decoded_ = 0;
  Status status_;
};

/// Writes one frame to `fd`, looping over partial writes and EINTR; waits with poll() when
/// a non-blocking descriptor returns EAGAIN. Sockets are written with MSG_NOSIGNAL, so a
/// closed peer gives kUnavailable instead of SIGPIPE.
Status WriteFrame(int fd, const Envelope& envelope,
                  std::size_t max_message_bytes = kDefaultMaxMessageBytes);
/// Writes raw bytes with the same loop (used by WriteFrame; exposed for tests).
Status WriteAll(int fd, std::span<const std::uint8_t> bytes);

/// Returns the next Envelope from `decoder`, reading from `fd` as needed (bytes beyond that
/// frame stay in the decoder for the next call). EOF between frames is kUnavailable "peer
/// closed the connection"; EOF inside a frame is kProtocol.
Result<Envelope> ReadFrame(int fd, FrameDecoder& decoder);

}  // namespace swimcap::proto
