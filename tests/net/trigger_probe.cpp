// swimcap-trigger-probe: sends hostile START datagrams at a node's trigger port so the
// net test can check that each is rejected and counted (tests/net/session_test.sh):
//   forged  signed with a key the node does not hold       -> bad-mac
//   replay  a valid datagram, then the same bytes again    -> the copy: replayed
//   stale   valid signature, send time 10 s in the past    -> stale
// All of them name a take id ("probe") no node has, so even the valid one changes nothing.
#include <cstdio>
#include <string>

#include "client/clocksync/udp_socket.h"
#include "proto/datagram.h"

int main(int argc, char** argv) {
  using namespace swimcap;
  if (argc != 4) {
    std::fprintf(stderr, "usage: swimcap-trigger-probe HOST:PORT KEY(hex:...) BIND_HOST\n");
    return 2;
  }
  const std::string target = argv[1];
  const auto colon = target.rfind(':');
  auto to = clocksync::ParseIpv4Endpoint(target.substr(0, colon),
                                         static_cast<std::uint16_t>(std::stoi(target.substr(colon + 1))));
  auto key = proto::ParseKey(argv[2]);
  if (!to || !key) {
    std::fprintf(stderr, "swimcap-trigger-probe: bad target or key\n");
    return 2;
  }
  auto sock = clocksync::UdpSocket::Bind(argv[3], 0, {true, false, false});
  if (!sock) {
    std::fprintf(stderr, "swimcap-trigger-probe: %s\n", sock.error().ToString().c_str());
    return 1;
  }
  proto::Trigger trigger;
  trigger.set_action(proto::Trigger::ACTION_START);
  trigger.set_take_id("probe");
  const SessionTime now = SessionTime::FromNs(NowMonotonic().ns());
  trigger.set_session_time_ns((now + Seconds(1)).ns());
  trigger.set_sequence(1);
  std::vector<std::uint8_t> wrong(32, 0x5a);
  proto::DatagramSigner forger(1, wrong, "server", proto::DatagramSigner::InitialSequenceFromClock());
  // A sender id of its own, so its replay window is not the real server's.
  proto::DatagramSigner signer(1, *key, "probe", proto::DatagramSigner::InitialSequenceFromClock());
  auto forged = forger.SignTrigger(trigger, now);
  auto valid = signer.SignTrigger(trigger, now);
  auto stale = signer.SignTrigger(trigger, now - Seconds(10));
  int sent = 0;
  for (const auto* d : {&forged, &valid, &valid, &stale}) {
    if (*d && sock->SendTo(**d, *to)) ++sent;
  }
  std::printf("swimcap-trigger-probe: sent %d datagrams (forged, valid, replay, stale) to %s\n", sent,
              target.c_str());
  return sent == 4 ? 0 : 1;
}
