// libFuzzer target: Envelope parsing and every message validator.
// The input is parsed as an Envelope (what a frame body is) and, to reach each validator
// with arbitrary contents, also as each message type directly. Nothing may crash, and a
// Hello must always get a HelloReply that itself validates.
#include <cstdint>
#include <cstdlib>

#include <google/protobuf/stubs/logging.h>

#include "proto/framing.h"
#include "proto/messages.h"
#include "proto/testing/samples.h"

namespace {

void Check(bool condition) {
  if (!condition) std::abort();
}

template <typename Message, typename Validator>
void ParseAndValidate(const std::uint8_t* data, std::size_t size, Validator validate) {
  Message message;
  if (message.ParseFromArray(data, static_cast<int>(size))) (void)validate(message);
}

}  // namespace

// protobuf logs every invalid-UTF-8 string it rejects; the parse failure is what counts.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap::proto;
  if (size > (1u << 20)) return 0;
  Envelope envelope;
  if (envelope.ParseFromArray(data, static_cast<int>(size))) {
    const auto status = ValidateEnvelope(envelope);
    if (!status.ok()) Check(!status.error().message.empty());
    (void)EnvelopeMessageName(envelope);
    if (envelope.has_hello()) {
      const HelloReply reply = MakeHelloReply(envelope.hello(), testing::SampleNodeConfig());
      Check(ValidateHelloReply(reply).ok());
      Check(reply.accepted() == (status.ok() && CheckHelloVersion(envelope.hello()).ok()));
    }
    if (envelope.has_error()) (void)FromProtoError(envelope.error());
    auto frame = EncodeFrame(envelope);
    Check(frame.ok() == (envelope.ByteSizeLong() > 0));
  }
  ParseAndValidate<Hello>(data, size, [](const Hello& m) { return ValidateHello(m); });
  ParseAndValidate<HelloReply>(data, size, [](const HelloReply& m) { return ValidateHelloReply(m); });
  ParseAndValidate<StatusReport>(data, size,
                                 [](const StatusReport& m) { return ValidateStatusReport(m); });
  ParseAndValidate<TakeCommand>(data, size,
                                [](const TakeCommand& m) { return ValidateTakeCommand(m); });
  ParseAndValidate<TakeAck>(data, size, [](const TakeAck& m) { return ValidateTakeAck(m); });
  ParseAndValidate<PreviewRequest>(data, size,
                                   [](const PreviewRequest& m) { return ValidatePreviewRequest(m); });
  ParseAndValidate<PreviewReply>(data, size,
                                 [](const PreviewReply& m) { return ValidatePreviewReply(m); });
  ParseAndValidate<SignedPayload>(data, size,
                                  [](const SignedPayload& m) { return ValidateSignedPayload(m); });
  return 0;
}
