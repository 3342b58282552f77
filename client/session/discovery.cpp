#include "client/session/discovery.h"

#include <arpa/inet.h>

#include <algorithm>

#include <fmt/format.h>

#include "client/clocksync/udp_socket.h"
#include "proto/datagram.h"

namespace swimcap::session {

Result<std::string> DiscoverServer(const DiscoveryOptions& o, const std::atomic<bool>& stop) {
  if (o.key.size() < proto::kMinKeyBytes) {
    return MakeError(ErrorCode::kInvalidArgument, "discovery: key must be at least {} bytes", proto::kMinKeyBytes);
  }
  SWIMCAP_ASSIGN_OR_RETURN(const sockaddr_in target,
                           clocksync::ParseIpv4Endpoint(o.broadcast, o.clock_port, "discovery broadcast"));
  SWIMCAP_ASSIGN_OR_RETURN(clocksync::UdpSocket socket, clocksync::UdpSocket::Bind("0.0.0.0", 0, {true, false, false}));
  proto::DatagramSigner signer(o.key_id, o.key, o.node_id + ".discovery", proto::DatagramSigner::InitialSequenceFromClock());
  proto::Keyring ring;
  SWIMCAP_RETURN_IF_ERROR(ring.Add(o.key_id, o.key));
  proto::DatagramVerifier verifier(std::move(ring));
  const MonotonicTime started = NowMonotonic();
  Duration wait = o.reply_timeout;
  std::uint64_t attempts = 0, rejected = 0;
  std::string last_rejection;
  while (!stop.load()) {
    proto::ClockSyncRequest request;
    request.set_sequence(++attempts);
    request.set_t1_ns(NowMonotonic().ns());
    SWIMCAP_ASSIGN_OR_RETURN(auto datagram, signer.SignClockSyncRequest(request, std::nullopt));
    if (Status st = socket.SendTo(datagram, target); !st) return st.error().Context("discovery");
    const MonotonicTime until = NowMonotonic() + wait;
    while (!stop.load() && NowMonotonic() < until) {
      auto rx = socket.Receive(std::min<Duration>(until - NowMonotonic(), Milliseconds(100)));
      if (!rx) return rx.error().Context("discovery");
      if (!rx->has_value()) continue;
      auto verified = verifier.Verify((*rx)->data);
      if (!verified) {
        ++rejected;
        last_rejection = fmt::format("{} from {}", verified.error().message, clocksync::FormatEndpoint((*rx)->from));
        continue;
      }
      if (!verified->payload.has_clock_sync_reply() || verified->payload.clock_sync_reply().sequence() != request.sequence()) {
        continue;  // an answer to an earlier attempt, or not an answer: keep listening
      }
      char text[INET_ADDRSTRLEN] = {};
      ::inet_ntop(AF_INET, &(*rx)->from.sin_addr, text, sizeof text);
      return std::string(text);
    }
    if (o.max_wait > Duration(0) && NowMonotonic() - started >= o.max_wait) {
      return MakeError(ErrorCode::kTimeout,
                       "no swimcap-server answered {} discovery request(s) to {} in {}{}", attempts,
                       clocksync::FormatEndpoint(target), FormatDuration(NowMonotonic() - started),
                       rejected ? fmt::format(" ({} reply(ies) failed verification, last: {})", rejected, last_rejection)
                                : "");
    }
    wait = std::min<Duration>(wait * 2, Seconds(5));
  }
  return MakeError(ErrorCode::kUnavailable, "discovery stopped before a server answered");
}

}  // namespace swimcap::session
