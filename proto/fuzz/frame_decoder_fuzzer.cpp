// libFuzzer target: the TCP FrameDecoder fed the input in chunks.
// Input: 2 bytes seeding the chunk sizes, then the byte stream. Every decoded Envelope
// runs through the validators and must survive an encode/decode round trip; the decoder
// must stay failed once failed and never allocate beyond its limit.
#include <cstdint>
#include <cstdlib>

#include <google/protobuf/stubs/logging.h>
#include <random>

#include "proto/framing.h"
#include "proto/messages.h"

namespace {

void Check(bool condition) {
  if (!condition) std::abort();
}

// Small limit so the fuzzer reaches the oversize rule with short inputs.
constexpr std::size_t kLimit = 64 * 1024;

void CheckRoundTrip(const swimcap::proto::Envelope& envelope) {
  using namespace swimcap::proto;
  (void)ValidateEnvelope(envelope);
  auto frame = EncodeFrame(envelope, kLimit);
  if (!frame) return;  // an empty Envelope (zero-length rule) cannot be decoded from input
  FrameDecoder again(kLimit);
  Check(again.Feed(*frame).ok());
  auto decoded = again.Next();
  Check(decoded.has_value() && !again.Next().has_value());
  Check(decoded->SerializeAsString() == envelope.SerializeAsString());
}

}  // namespace

// protobuf logs every invalid-UTF-8 string it rejects; the parse failure is what counts.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap::proto;
  if (size < 2) return 0;
  std::minstd_rand rng(static_cast<unsigned>(data[0]) << 8 | data[1]);
  data += 2;
  size -= 2;
  FrameDecoder decoder(kLimit);
  std::size_t pos = 0;
  bool failed = false;
  while (pos < size) {
    const std::size_t chunk = std::min<std::size_t>(rng() % 64 + 1, size - pos);
    const auto status = decoder.Feed(data + pos, chunk);
    pos += chunk;
    Check(decoder.body_capacity() <= kLimit);
    if (failed) Check(!status.ok());  // sticky
    failed = !status.ok();
    while (auto envelope = decoder.Next()) {
      Check(envelope->ByteSizeLong() <= kLimit);
      CheckRoundTrip(*envelope);
    }
  }
  Check(decoder.failed() == failed);
  return 0;
}
