#include "server/clock_responder.h"

namespace swimcap::server {

ClockResponder::ClockResponder(std::uint32_t key_id, std::vector<std::uint8_t> key,
                               proto::Keyring keyring)
    : signer_(key_id, std::move(key), "server", proto::DatagramSigner::InitialSequenceFromClock()),
      verifier_(std::move(keyring)) {}

ClockResponder::~ClockResponder() { Stop(); }

Status ClockResponder::Start(const std::string& host, std::uint16_t port) {
  SWIMCAP_ASSIGN_OR_RETURN(socket_, clocksync::UdpSocket::Bind(host, port, {}));
  port_ = socket_.local_port();
  stop_ = false;
  thread_ = std::thread([this] { Loop(); });
  return OkStatus();
}

void ClockResponder::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  socket_.Close();
}

ClockResponderCounters ClockResponder::counters() const {
  std::lock_guard lock(mutex_);
  return counters_;
}

void ClockResponder::Loop() {
  while (!stop_) {
    auto received = socket_.Receive(Milliseconds(100));
    if (!received || !received->has_value()) continue;
    const clocksync::ReceivedDatagram& rx = **received;
    const SessionTime t2 = SessionTime::FromNs(rx.received.ns());
    // Requests carry no usable send time before the node is synced, so the stale rule is
    // not applied here; the replay window still rejects any request seen before.
    auto verified = verifier_.Verify(rx.data, std::nullopt);
    bool replied = false;
    if (verified && verified->payload.has_clock_sync_request()) {
      const auto& request = verified->payload.clock_sync_request();
      proto::ClockSyncReply reply;
      reply.set_sequence(request.sequence());
      reply.set_t1_ns(request.t1_ns());
      reply.set_t2_ns(t2.ns());
      const SessionTime t3 = SessionTime::FromNs(NowMonotonic().ns());
      reply.set_t3_ns(t3.ns());
      auto datagram = signer_.SignClockSyncReply(reply, t3);
      replied = datagram && socket_.SendTo(*datagram, rx.from).ok();
    }
    std::lock_guard lock(mutex_);
    counters_.verifier = verifier_.counters();
    if (replied) {
      counters_.replies++;
      if (rx.kernel_timestamp) counters_.kernel_timestamps++;
    }
  }
}

}  // namespace swimcap::server
