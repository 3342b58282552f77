#include "client/clocksync/udp_socket.h"

#include <arpa/inet.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>

#include <fmt/format.h>

namespace swimcap::clocksync {
namespace {

std::int64_t ReadClock(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

}  // namespace

Result<sockaddr_in> ParseIpv4Endpoint(const std::string& host, std::uint16_t port,
                                      const std::string& what) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  const std::string h = host.empty() ? "0.0.0.0" : host;
  if (inet_pton(AF_INET, h.c_str(), &address.sin_addr) != 1) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: '{}' is not an IPv4 address", what, host);
  }
  return address;
}

std::string FormatEndpoint(const sockaddr_in& address) {
  char text[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &address.sin_addr, text, sizeof text);
  return fmt::format("{}:{}", text, ntohs(address.sin_port));
}

UdpSocket::~UdpSocket() { Close(); }

UdpSocket::UdpSocket(UdpSocket&& other) noexcept
    : fd_(other.fd_), kernel_timestamps_(other.kernel_timestamps_) {
  other.fd_ = -1;
}

UdpSocket& UdpSocket::operator=(UdpSocket&& other) noexcept {
  if (this != &other) {
    Close();
    fd_ = other.fd_;
    kernel_timestamps_ = other.kernel_timestamps_;
    other.fd_ = -1;
  }
  return *this;
}

void UdpSocket::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

Result<UdpSocket> UdpSocket::Bind(const std::string& host, std::uint16_t port, Options options) {
  SWIMCAP_ASSIGN_OR_RETURN(sockaddr_in address, ParseIpv4Endpoint(host, port, "bind address"));
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return MakeError(ErrorCode::kIo, "socket(): {}", std::strerror(errno));
  UdpSocket sock(fd);
  const int one = 1;
  if (options.reuse_address) ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (options.broadcast &&
      ::setsockopt(fd, SOL_SOCKET, SO_BROADCAST, &one, sizeof one) != 0) {
    return MakeError(ErrorCode::kIo, "SO_BROADCAST: {}", std::strerror(errno));
  }
  if (options.kernel_timestamps) {
    sock.kernel_timestamps_ = ::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) == 0;
  }
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
    return MakeError(ErrorCode::kUnavailable, "bind {}: {}", FormatEndpoint(address),
                     std::strerror(errno));
  }
  return sock;
}

Status UdpSocket::SendTo(std::span<const std::uint8_t> bytes, const sockaddr_in& to) {
  const ssize_t n = ::sendto(fd_, bytes.data(), bytes.size(), 0,
                             reinterpret_cast<const sockaddr*>(&to), sizeof to);
  if (n < 0) {
    return MakeError(ErrorCode::kUnavailable, "sendto {}: {}", FormatEndpoint(to),
                     std::strerror(errno));
  }
  if (static_cast<std::size_t>(n) != bytes.size()) {
    return MakeError(ErrorCode::kIo, "sendto {}: short write {} of {}", FormatEndpoint(to), n,
                     bytes.size());
  }
  return OkStatus();
}

Result<std::optional<ReceivedDatagram>> UdpSocket::Receive(Duration timeout,
                                                           std::size_t max_bytes) {
  pollfd p{fd_, POLLIN, 0};
  const int ms = static_cast<int>(std::max<std::int64_t>(0, timeout.count() / 1000000));
  const int ready = ::poll(&p, 1, ms);
  if (ready < 0) {
    if (errno == EINTR) return std::optional<ReceivedDatagram>();
    return MakeError(ErrorCode::kIo, "poll: {}", std::strerror(errno));
  }
  if (ready == 0) return std::optional<ReceivedDatagram>();
  const std::int64_t poll_return_mono = ReadClock(CLOCK_MONOTONIC);

  ReceivedDatagram out;
  out.data.resize(max_bytes + 1);
  iovec iov{out.data.data(), out.data.size()};
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + 64];
  msghdr msg{};
  msg.msg_name = &out.from;
  msg.msg_namelen = sizeof out.from;
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;
  const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT | MSG_TRUNC);
  if (n < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
      return std::optional<ReceivedDatagram>();
    }
    return MakeError(ErrorCode::kIo, "recvmsg: {}", std::strerror(errno));
  }
  // Keep the real size of an oversized datagram visible (MSG_TRUNC returns it): the
  // verifier then rejects it as oversized instead of seeing a cut-off one.
  out.data.resize(std::min(static_cast<std::size_t>(n), out.data.size()));
  if (static_cast<std::size_t>(n) > max_bytes) out.data.resize(max_bytes + 1);

  out.received = MonotonicTime::FromNs(poll_return_mono);
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
      timespec ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      const std::int64_t rx_real = static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
      // Bracket the realtime read with two monotonic reads; use their midpoint.
      const std::int64_t m0 = ReadClock(CLOCK_MONOTONIC);
      const std::int64_t r = ReadClock(CLOCK_REALTIME);
      const std::int64_t m1 = ReadClock(CLOCK_MONOTONIC);
      const std::int64_t mono_minus_real = (m0 + (m1 - m0) / 2) - r;
      const std::int64_t rx_mono = rx_real + mono_minus_real;
      // A kernel stamp can never be later than now; a wall-clock step could make it so.
      if (rx_mono <= m1) {
        out.received = MonotonicTime::FromNs(rx_mono);
        out.kernel_timestamp = true;
      }
    }
  }
  return std::optional<ReceivedDatagram>(std::move(out));
}

std::uint16_t UdpSocket::local_port() const {
  sockaddr_in address{};
  socklen_t len = sizeof address;
  if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&address), &len) != 0) return 0;
  return ntohs(address.sin_port);
}

}  // namespace swimcap::clocksync
