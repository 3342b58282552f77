// A small IPv4 UDP socket that reports, for every datagram it receives, the receive time
// on CLOCK_MONOTONIC as close to the wire as the host allows: the kernel's receive
// timestamp (SO_TIMESTAMPNS, taken in the network stack before the socket queue, so
// scheduler delay of the receiving thread does not enter clock-sync samples) where the
// kernel gives one, else the time poll() returned. SO_TIMESTAMPNS stamps on
// CLOCK_REALTIME; it is converted with a realtime/monotonic pair read right after the
// datagram is dequeued (a wall-clock step between the two reads moves one sample).
// Used by the clock-sync responder (server) and client, and by the trigger receiver.
#pragma once

#include <netinet/in.h>

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::clocksync {

/// "10.77.0.1:7701" / "0.0.0.0" forms; `what` names the option in errors.
Result<sockaddr_in> ParseIpv4Endpoint(const std::string& host, std::uint16_t port,
                                      const std::string& what = "address");
std::string FormatEndpoint(const sockaddr_in& address);

struct ReceivedDatagram {
  std::vector<std::uint8_t> data;
  sockaddr_in from{};
  MonotonicTime received;      ///< CLOCK_MONOTONIC (true host clock, not a LocalClock)
  bool kernel_timestamp = false;
};

class UdpSocket {
 public:
  UdpSocket() = default;
  ~UdpSocket();
  UdpSocket(UdpSocket&& other) noexcept;
  UdpSocket& operator=(UdpSocket&& other) noexcept;
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  struct Options {
    bool broadcast = false;       ///< SO_BROADCAST (trigger sender)
    bool reuse_address = false;   ///< SO_REUSEADDR (several receivers on one host)
    bool kernel_timestamps = true;///< request SO_TIMESTAMPNS
  };
  /// Binds to host:port (port 0 = any free port).
  static Result<UdpSocket> Bind(const std::string& host, std::uint16_t port, Options options);

  Status SendTo(std::span<const std::uint8_t> bytes, const sockaddr_in& to);
  /// Waits up to `timeout` for one datagram; nullopt on timeout. Datagrams larger than
  /// `max_bytes` are reported truncated (their size is kept so the verifier rejects them).
  Result<std::optional<ReceivedDatagram>> Receive(Duration timeout, std::size_t max_bytes = 2048);

  std::uint16_t local_port() const;
  bool kernel_timestamps() const { return kernel_timestamps_; }
  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  void Close();

 private:
  explicit UdpSocket(int fd) : fd_(fd) {}
  int fd_ = -1;
  bool kernel_timestamps_ = false;
};

}  // namespace swimcap::clocksync
