// Finding the swimcap-server on the capture LAN without configuring its address
// ([session] server = "auto", or --server auto).
//
// No new message: the node broadcasts a signed ClockSyncRequest to the clock-sync port
// (default 255.255.255.255:7701) and takes the source address of the first reply that
// verifies with the session key. Only a server holding the pre-shared key can answer, so a
// stray or hostile host on the hub cannot pose as the server (a forged reply fails the MAC).
// The requests are signed as sender "<node id>.discovery", so the clock-sync exchange that
// follows (sender "<node id>") keeps its own replay window on the server. The server's
// responder must listen on 0.0.0.0 (the default `network.bind`) to see broadcasts.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::session {

struct DiscoveryOptions {
  std::string broadcast = "255.255.255.255";  ///< where requests go (or the subnet's x.x.x.255)
  std::uint16_t clock_port = 7701;            ///< the server's clock-sync UDP port
  std::uint32_t key_id = 1;
  std::vector<std::uint8_t> key;              ///< the session's pre-shared key
  std::string node_id = "node";
  Duration reply_timeout = Milliseconds(500); ///< per attempt
  Duration max_wait = Seconds(0);             ///< give up after this long (0 = until `stop`)
};

/// The IPv4 address of the first server that answers (dotted quad). Retries every
/// `reply_timeout` (backing off to 5 s) until found, `stop` is set (kUnavailable), or
/// `max_wait` passed (kTimeout). Replies that do not verify are counted in the error text.
Result<std::string> DiscoverServer(const DiscoveryOptions& options, const std::atomic<bool>& stop);

}  // namespace swimcap::session
