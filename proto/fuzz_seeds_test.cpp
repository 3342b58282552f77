// The checked-in fuzz seed corpora (tests/fuzz/corpus/{frame_decoder,datagram,envelope}/)
// are generated from the sample messages by this test. It checks that every seed is
// exactly what the generator makes today and still passes the parsers, so the seeds
// cannot silently rot when swimcap.proto changes. To regenerate after a change:
//   SWIMCAP_WRITE_FUZZ_SEEDS=1 ctest --test-dir <build> -R proto/fuzz_seeds
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>

#include <gtest/gtest.h>

#include "proto/datagram.h"
#include "proto/framing.h"
#include "proto/messages.h"
#include "proto/testing/samples.h"

namespace swimcap::proto {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;
using Corpus = std::map<std::string, Bytes>;  // file name -> contents

// Mode byte of the datagram fuzz target: bit 0 = seal the rest as payload, bits 1..2 =
// receiver clock (1: session time 5000 s, near the samples' send time).
constexpr std::uint8_t kRaw = 0, kSealed = 1, kClockNear = 2;
constexpr std::int64_t kSampleSendTimeNs = 5'000'000'000'000;

Bytes ToBytes(const std::string& s) { return Bytes(s.begin(), s.end()); }

Corpus FrameDecoderSeeds() {
  Corpus corpus;
  Bytes all = {0x12, 0x34};  // chunk-size seed
  for (const Envelope& envelope : testing::SampleEnvelopes()) {
    auto frame = EncodeFrame(envelope);
    EXPECT_TRUE(frame.ok());
    Bytes seed = {0x00, 0x01};
    seed.insert(seed.end(), frame->begin(), frame->end());
    std::string name = EnvelopeMessageName(envelope);
    if (envelope.has_take_command())
      name += "-" + TakeCommand::Action_Name(envelope.take_command().action());
    corpus[name + ".bin"] = seed;
    all.insert(all.end(), frame->begin(), frame->end());
  }
  corpus["all.bin"] = all;
  corpus["length-4gib.bin"] = {0x00, 0x00, 0xFF, 0xFF, 0xFF, 0xFF};
  corpus["length-zero.bin"] = {0x00, 0x00, 0x00, 0x00, 0x00, 0x00};
  return corpus;
}

Corpus EnvelopeSeeds() {
  Corpus corpus;
  for (const Envelope& envelope : testing::SampleEnvelopes()) {
    std::string name = EnvelopeMessageName(envelope);
    if (envelope.has_take_command())
      name += "-" + TakeCommand::Action_Name(envelope.take_command().action());
    corpus[name + ".bin"] = ToBytes(envelope.SerializeAsString());
  }
  return corpus;
}

Corpus DatagramSeeds() {
  Corpus corpus;
  DatagramSigner signer(testing::kFuzzKeyId, testing::FuzzKey(), "server", 1);
  const char* names[] = {"trigger", "clock-sync-request", "clock-sync-reply"};
  int i = 0;
  for (const SignedPayload& body : testing::SamplePayloadBodies()) {
    const std::string name = names[i++];
    for (std::uint8_t mode : {kRaw, kClockNear}) {
      auto datagram = signer.Sign(body, SessionTime::FromNs(kSampleSendTimeNs));
      EXPECT_TRUE(datagram.ok());
      Bytes seed = {mode};
      seed.insert(seed.end(), datagram->begin(), datagram->end());
      corpus[fmt::format("signed-{}{}.bin", name, mode == kClockNear ? "-clock" : "")] = seed;
    }
    SignedPayload payload = body;
    payload.set_sender_id("pool-node-1");
    payload.set_sequence(1);
    payload.set_send_time_ns(kSampleSendTimeNs);
    Bytes seed = {kSealed | kClockNear};
    const Bytes bytes = ToBytes(payload.SerializeAsString());
    seed.insert(seed.end(), bytes.begin(), bytes.end());
    corpus[fmt::format("payload-{}.bin", name)] = seed;
  }
  return corpus;
}

fs::path CorpusDir(const std::string& target) {
  const char* source = std::getenv("SWIMCAP_SOURCE_DIR");
  return fs::path(source ? source : ".") / "tests" / "fuzz" / "corpus" / target;
}

Bytes ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void CheckOrWrite(const std::string& target, const Corpus& corpus) {
  const fs::path dir = CorpusDir(target);
  if (std::getenv("SWIMCAP_WRITE_FUZZ_SEEDS") != nullptr) {
    fs::create_directories(dir);
    for (const auto& [name, bytes] : corpus) {
      std::ofstream out(dir / name, std::ios::binary | std::ios::trunc);
      out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
      ASSERT_TRUE(out.good()) << (dir / name);
    }
  }
  ASSERT_TRUE(fs::is_directory(dir)) << dir << " missing (set SWIMCAP_SOURCE_DIR)";
  for (const auto& [name, bytes] : corpus) {
    ASSERT_TRUE(fs::exists(dir / name)) << dir / name << " missing; regenerate the seeds";
    EXPECT_EQ(ReadFile(dir / name), bytes)
        << dir / name << " is stale; regenerate with SWIMCAP_WRITE_FUZZ_SEEDS=1";
  }
}

TEST(FuzzSeeds, FrameDecoderSeedsDecodeToValidEnvelopes) {
  const Corpus corpus = FrameDecoderSeeds();
  for (const auto& [name, seed] : corpus) {
    FrameDecoder decoder;
    const Status status = decoder.Feed(std::span(seed).subspan(2));
    if (name.starts_with("length-")) {
      EXPECT_FALSE(status.ok()) << name;
      continue;
    }
    ASSERT_TRUE(status.ok()) << name;
    EXPECT_GE(decoder.pending(), 1u) << name;
    while (auto envelope = decoder.Next()) EXPECT_TRUE(ValidateEnvelope(*envelope).ok()) << name;
  }
  CheckOrWrite("frame_decoder", corpus);
}

TEST(FuzzSeeds, EnvelopeSeedsParseAndValidate) {
  const Corpus corpus = EnvelopeSeeds();
  for (const auto& [name, seed] : corpus) {
    Envelope envelope;
    ASSERT_TRUE(envelope.ParseFromArray(seed.data(), static_cast<int>(seed.size()))) << name;
    EXPECT_TRUE(ValidateEnvelope(envelope).ok()) << name;
  }
  CheckOrWrite("envelope", corpus);
}

TEST(FuzzSeeds, DatagramSeedsVerifyWithTheFuzzKey) {
  const Corpus corpus = DatagramSeeds();
  for (const auto& [name, seed] : corpus) {
    Bytes datagram(seed.begin() + 1, seed.end());
    if (seed[0] & kSealed) {
      auto sealed = SealDatagram(testing::kFuzzKeyId, testing::FuzzKey(), datagram);
      ASSERT_TRUE(sealed.ok());
      datagram = *sealed;
    }
    DatagramVerifier verifier(testing::FuzzKeyring());
    std::optional<SessionTime> now;
    if (seed[0] & kClockNear) now = SessionTime::FromNs(kSampleSendTimeNs);
    auto verified = verifier.Verify(datagram, now);
    EXPECT_TRUE(verified.ok()) << name << ": " << (verified.ok() ? "" : verified.error().message);
  }
  CheckOrWrite("datagram", corpus);
}

}  // namespace
}  // namespace swimcap::proto
