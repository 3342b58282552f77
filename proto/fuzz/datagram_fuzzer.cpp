// libFuzzer target: the signed datagram verifier with a fixed keyring.
// Input byte 0 selects the mode; the rest is
//   mode even: a whole datagram (header, MAC, length rules; almost all stop at the MAC)
//   mode odd:  a SignedPayload, sealed here with the fuzz key so the parser and the
//              payload rules behind the MAC are reached.
// Bits 1..2 of the mode byte choose the receiver's clock (none, or a session time near or
// far from the sample send times) so the stale rule is exercised too. An accepted
// datagram must be rejected as a replay the second time.
#include <cstdint>
#include <cstdlib>

#include <google/protobuf/stubs/logging.h>

#include "proto/datagram.h"
#include "proto/messages.h"
#include "proto/testing/samples.h"

namespace {

void Check(bool condition) {
  if (!condition) std::abort();
}

}  // namespace

// protobuf logs every invalid-UTF-8 string it rejects; the parse failure is what counts.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap;
  using namespace swimcap::proto;
  if (size < 1) return 0;
  const std::uint8_t mode = data[0];
  std::span<const std::uint8_t> rest(data + 1, size - 1);

  std::vector<std::uint8_t> datagram;
  if (mode & 1) {
    auto sealed = SealDatagram(testing::kFuzzKeyId, testing::FuzzKey(), rest);
    if (!sealed) return 0;
    datagram = std::move(*sealed);
  } else {
    datagram.assign(rest.begin(), rest.end());
  }

  std::optional<SessionTime> now;
  switch ((mode >> 1) & 3) {
    case 1: now = SessionTime::FromNs(5'000'000'000'000); break;
    case 2: now = SessionTime::FromNs(0); break;
    case 3: now = SessionTime::FromNs(std::numeric_limits<std::int64_t>::min() + 1); break;
    default: break;
  }

  VerifierOptions options;
  options.max_datagram_bytes = 2048;  // let the sealed path reach longer payloads
  DatagramVerifier verifier(testing::FuzzKeyring(), options);
  auto first = verifier.Verify(datagram, now);
  Check(verifier.counters().accepted + verifier.counters().total_rejected() == 1);
  if (first) {
    Check(ValidateSignedPayload(first->payload).ok());
    Check(first->key_id == testing::kFuzzKeyId);
    auto second = verifier.Verify(datagram, now);
    Check(!second.ok());
    Check(verifier.counters().count(DatagramRejection::kReplayed) == 1);
  }
  return 0;
}
