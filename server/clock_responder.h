// The server's clock-sync responder (DESIGN.md "Time"): answers signed ClockSyncRequest
// datagrams with t2 = the kernel receive timestamp of the request (SO_TIMESTAMPNS) and
// t3 = CLOCK_MONOTONIC read just before the reply is signed and sent. Session time is the
// server's CLOCK_MONOTONIC, so both are session time as they stand. Requests that fail
// verification (bad MAC, replay, unknown key) are dropped and counted; no reply leaks
// anything to an unauthenticated sender. One thread, blocking socket.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "client/clocksync/udp_socket.h"
#include "common/result.h"
#include "proto/datagram.h"

namespace swimcap::server {

struct ClockResponderCounters {
  std::uint64_t replies = 0;
  std::uint64_t kernel_timestamps = 0;
  proto::DatagramCounters verifier;
};

class ClockResponder {
 public:
  ClockResponder(std::uint32_t key_id, std::vector<std::uint8_t> key, proto::Keyring keyring);
  ~ClockResponder();
  ClockResponder(const ClockResponder&) = delete;
  ClockResponder& operator=(const ClockResponder&) = delete;

  /// Binds host:port (port 0 = any) and starts answering.
  Status Start(const std::string& host, std::uint16_t port);
  void Stop();
  std::uint16_t port() const { return port_; }
  ClockResponderCounters counters() const;

 private:
  void Loop();

  proto::DatagramSigner signer_;
  proto::DatagramVerifier verifier_;
  clocksync::UdpSocket socket_;
  std::uint16_t port_ = 0;
  mutable std::mutex mutex_;
  ClockResponderCounters counters_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace swimcap::server
