#include "server/control_channel.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <openssl/crypto.h>

namespace swimcap::server {

std::vector<std::uint8_t> EncodeControlFrame(const nlohmann::json& message) {
  const std::string body = message.dump();
  std::vector<std::uint8_t> out(4 + body.size());
  const auto n = static_cast<std::uint32_t>(body.size());
  out[0] = static_cast<std::uint8_t>(n >> 24);
  out[1] = static_cast<std::uint8_t>(n >> 16);
  out[2] = static_cast<std::uint8_t>(n >> 8);
  out[3] = static_cast<std::uint8_t>(n);
  std::memcpy(out.data() + 4, body.data(), body.size());
  return out;
}

Status ControlDecoder::Feed(std::span<const std::uint8_t> bytes) {
  if (!status_.ok()) return status_;
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
  std::size_t pos = 0;
  while (buffer_.size() - pos >= 4) {
    const std::uint32_t n = (std::uint32_t{buffer_[pos]} << 24) | (std::uint32_t{buffer_[pos + 1]} << 16) |
                            (std::uint32_t{buffer_[pos + 2]} << 8) | std::uint32_t{buffer_[pos + 3]};
    if (n == 0 || n > kMaxControlMessageBytes) {
      status_ = MakeError(ErrorCode::kProtocol, "control frame length {} not in 1..{}", n,
                          kMaxControlMessageBytes);
      return status_;
    }
    if (buffer_.size() - pos - 4 < n) break;
    const auto* begin = reinterpret_cast<const char*>(buffer_.data() + pos + 4);
    auto parsed = nlohmann::json::parse(begin, begin + n, nullptr, false);
    if (parsed.is_discarded() || !parsed.is_object()) {
      status_ = MakeError(ErrorCode::kProtocol, "control frame is not a JSON object");
      return status_;
    }
    ready_.push_back(std::move(parsed));
    pos += 4 + n;
  }
  buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(pos));
  return status_;
}

std::optional<nlohmann::json> ControlDecoder::Next() {
  if (ready_pos_ >= ready_.size()) {
    ready_.clear();
    ready_pos_ = 0;
    return std::nullopt;
  }
  return std::move(ready_[ready_pos_++]);
}

bool TokenMatches(std::string_view expected, std::string_view given) {
  if (expected.empty() || expected.size() != given.size()) return false;
  return CRYPTO_memcmp(expected.data(), given.data(), expected.size()) == 0;
}

nlohmann::json ErrorReply(const Error& error) {
  return {{"ok", false},
          {"error", {{"code", ErrorCodeName(error.code)}, {"message", error.message}}}};
}

Result<nlohmann::json> ControlRequest(const std::string& host, std::uint16_t port,
                                      const nlohmann::json& request, Duration timeout) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  if (inet_pton(AF_INET, host.c_str(), &address.sin_addr) != 1) {
    return MakeError(ErrorCode::kInvalidArgument, "server address '{}' is not IPv4", host);
  }
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return MakeError(ErrorCode::kIo, "socket: {}", std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
    return MakeError(ErrorCode::kUnavailable, "cannot connect to swimcap-server at {}:{}: {}",
                     host, port, std::strerror(errno));
  }
  const auto frame = EncodeControlFrame(request);
  std::size_t sent = 0;
  while (sent < frame.size()) {
    const ssize_t n = ::send(fd, frame.data() + sent, frame.size() - sent, MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      return MakeError(ErrorCode::kUnavailable, "send: {}", std::strerror(errno));
    }
    sent += static_cast<std::size_t>(n);
  }
  ControlDecoder decoder;
  const MonotonicTime deadline = NowMonotonic() + timeout;
  std::vector<std::uint8_t> buf(65536);
  while (true) {
    if (auto reply = decoder.Next()) return std::move(*reply);
    const Duration left = deadline - NowMonotonic();
    if (left <= Duration(0)) {
      return MakeError(ErrorCode::kTimeout, "no reply from swimcap-server within {}",
                       FormatDuration(timeout));
    }
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left.count() / 1000000) + 1);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) continue;
    const ssize_t n = ::recv(fd, buf.data(), buf.size(), 0);
    if (n == 0) return MakeError(ErrorCode::kUnavailable, "server closed the control connection");
    if (n < 0) {
      if (errno == EINTR) continue;
      return MakeError(ErrorCode::kUnavailable, "recv: {}", std::strerror(errno));
    }
    SWIMCAP_RETURN_IF_ERROR(decoder.Feed({buf.data(), static_cast<std::size_t>(n)}));
  }
}

}  // namespace swimcap::server
