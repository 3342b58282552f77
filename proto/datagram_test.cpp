#include "proto/datagram.h"

#include <set>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "proto/testing/samples.h"

namespace swimcap::proto {
namespace {

using ::testing::HasSubstr;
using R = DatagramRejection;

constexpr std::uint32_t kKeyId = 7;

std::vector<std::uint8_t> TestKey(std::uint8_t seed = 0x40) {
  std::vector<std::uint8_t> key(32);
  for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<std::uint8_t>(seed + i);
  return key;
}

Keyring TestKeyring() {
  Keyring keyring;
  EXPECT_TRUE(keyring.Add(kKeyId, TestKey()).ok());
  return keyring;
}

SessionTime At(std::int64_t ns) { return SessionTime::FromNs(ns); }

class DatagramTest : public ::testing::Test {
 protected:
  DatagramSigner signer_{kKeyId, TestKey(), "server", 1};
  DatagramVerifier verifier_{TestKeyring()};

  std::vector<std::uint8_t> SignedTrigger(std::optional<SessionTime> send_time = At(5'000'000'000)) {
    auto datagram = signer_.SignTrigger(testing::SampleTrigger(), send_time);
    EXPECT_TRUE(datagram.ok());
    return *datagram;
  }

  // Verifies and returns the rejection reason (fails the test if accepted).
  std::optional<R> RejectionOf(std::span<const std::uint8_t> datagram,
                               std::optional<SessionTime> now = std::nullopt) {
    const DatagramCounters before = verifier_.counters();
    auto result = verifier_.Verify(datagram, now);
    if (result.ok()) {
      ADD_FAILURE() << "datagram was accepted";
      return std::nullopt;
    }
    const DatagramCounters& after = verifier_.counters();
    EXPECT_EQ(after.accepted, before.accepted);
    EXPECT_EQ(after.total_rejected(), before.total_rejected() + 1);
    for (std::size_t i = 0; i < kDatagramRejectionCount; ++i) {
      if (after.rejected[i] != before.rejected[i]) {
        const auto reason = static_cast<R>(i);
        EXPECT_THAT(result.error().message,
                    HasSubstr(fmt::format("({})", DatagramRejectionName(reason))));
        return reason;
      }
    }
    return std::nullopt;
  }
};

TEST_F(DatagramTest, RoundTripCarriesSenderSequenceTimeAndBody) {
  const auto datagram = SignedTrigger();
  EXPECT_EQ(datagram.size(), kDatagramOverheadBytes + (datagram[9] << 8 | datagram[10]));
  EXPECT_TRUE(std::equal(kDatagramMagic.begin(), kDatagramMagic.end(), datagram.begin()));
  auto verified = verifier_.Verify(datagram, At(5'100'000'000));
  ASSERT_TRUE(verified.ok()) << verified.error().message;
  EXPECT_EQ(verified->key_id, kKeyId);
  EXPECT_EQ(verified->payload.sender_id(), "server");
  EXPECT_EQ(verified->payload.sequence(), 1u);
  EXPECT_EQ(verified->payload.send_time_ns(), 5'000'000'000);
  EXPECT_EQ(verified->payload.trigger().take_id(), "take-0007");
  EXPECT_EQ(verified->payload.trigger().session_time_ns(), 5'000'250'000'000);
  EXPECT_EQ(verifier_.counters().accepted, 1u);
  EXPECT_EQ(verifier_.counters().total_rejected(), 0u);
}

TEST_F(DatagramTest, ClockSyncRequestWithoutSendTime) {
  ClockSyncRequest request;
  request.set_sequence(1);
  request.set_t1_ns(123);
  auto datagram = signer_.SignClockSyncRequest(request, std::nullopt);
  ASSERT_TRUE(datagram.ok());
  // A receiver without session time accepts it; one that wants a time does not.
  DatagramVerifier strict(TestKeyring());
  EXPECT_TRUE(verifier_.Verify(*datagram).ok());
  auto rejected = strict.Verify(*datagram, At(1'000));
  ASSERT_FALSE(rejected.ok());
  EXPECT_THAT(rejected.error().message, HasSubstr("(stale): no send time"));
}

TEST_F(DatagramTest, TruncatedAtEveryLengthIsRejected) {
  const auto datagram = SignedTrigger();
  for (std::size_t n = 0; n < datagram.size(); ++n) {
    EXPECT_EQ(RejectionOf(std::span(datagram.data(), n)), R::kTruncated) << "length " << n;
  }
  EXPECT_EQ(verifier_.counters().count(R::kTruncated), datagram.size());
  // Nothing above burnt the sequence: the whole datagram is still good.
  EXPECT_TRUE(verifier_.Verify(datagram).ok());
}

TEST_F(DatagramTest, EveryBitFlipIsRejected) {
  const auto datagram = SignedTrigger();
  std::set<R> reasons;
  for (std::size_t byte = 0; byte < datagram.size(); ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      auto flipped = datagram;
      flipped[byte] ^= static_cast<std::uint8_t>(1u << bit);
      auto reason = RejectionOf(flipped);
      ASSERT_TRUE(reason.has_value()) << "byte " << byte << " bit " << bit;
      reasons.insert(*reason);
    }
  }
  EXPECT_EQ(verifier_.counters().accepted, 0u);
  // Each header field's own check fires for its bytes; payload and MAC flips hit the MAC.
  EXPECT_TRUE(reasons.contains(R::kBadMagic));
  EXPECT_TRUE(reasons.contains(R::kBadVersion));
  EXPECT_TRUE(reasons.contains(R::kUnknownKey));
  EXPECT_TRUE(reasons.contains(R::kTruncated));       // length field made larger
  EXPECT_TRUE(reasons.contains(R::kTrailingBytes));   // length field made smaller
  EXPECT_TRUE(reasons.contains(R::kBadMac));
  EXPECT_TRUE(verifier_.Verify(datagram).ok());
}

TEST_F(DatagramTest, OversizedAndTrailingBytes) {
  std::vector<std::uint8_t> big(kDefaultMaxDatagramBytes);
  auto sealed = SealDatagram(kKeyId, TestKey(), big);
  ASSERT_TRUE(sealed.ok());
  EXPECT_EQ(RejectionOf(*sealed), R::kOversized);

  auto datagram = SignedTrigger();
  datagram.push_back(0);
  EXPECT_EQ(RejectionOf(datagram), R::kTrailingBytes);

  VerifierOptions small;
  small.max_datagram_bytes = 50;
  DatagramVerifier tight(TestKeyring(), small);
  datagram.pop_back();
  ASSERT_GT(datagram.size(), 50u);
  auto result = tight.Verify(datagram);
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.error().message, HasSubstr("(oversized)"));
  EXPECT_EQ(tight.counters().count(R::kOversized), 1u);
  EXPECT_FALSE(SealDatagram(kKeyId, TestKey(), std::vector<std::uint8_t>(70000)).ok());
}

TEST_F(DatagramTest, WrongKeyIsBadMacAndUnknownKeyIdIsNamed) {
  DatagramSigner wrong_key(kKeyId, TestKey(0x90), "server", 1);
  auto datagram = wrong_key.SignTrigger(testing::SampleTrigger(), std::nullopt);
  ASSERT_TRUE(datagram.ok());
  EXPECT_EQ(RejectionOf(*datagram), R::kBadMac);

  DatagramSigner other_id(99, TestKey(), "server", 1);
  datagram = other_id.SignTrigger(testing::SampleTrigger(), std::nullopt);
  ASSERT_TRUE(datagram.ok());
  auto result = verifier_.Verify(*datagram);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.error().code, swimcap::ErrorCode::kAuthentication);
  EXPECT_THAT(result.error().message, HasSubstr("(unknown-key): key id 99"));
}

TEST_F(DatagramTest, BadMagicAndVersion) {
  auto datagram = SignedTrigger();
  auto bad = datagram;
  bad[0] = 'X';
  EXPECT_EQ(RejectionOf(bad), R::kBadMagic);
  bad = datagram;
  bad[4] = 2;
  auto result = verifier_.Verify(bad);
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.error().message, HasSubstr("(bad-version): version 2, this build speaks 1"));
}

TEST_F(DatagramTest, GarbageBehindAValidMacIsUnparseableOrInvalid) {
  const std::vector<std::uint8_t> garbage = {0xFF, 0xFF, 0xFF, 0xFF, 0x0F};
  auto sealed = SealDatagram(kKeyId, TestKey(), garbage);
  ASSERT_TRUE(sealed.ok());
  EXPECT_EQ(RejectionOf(*sealed), R::kUnparseable);

  SignedPayload no_body;
  no_body.set_sender_id("server");
  no_body.set_sequence(5);
  const std::string bytes = no_body.SerializeAsString();
  sealed = SealDatagram(kKeyId, TestKey(),
                        std::span(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
  ASSERT_TRUE(sealed.ok());
  auto result = verifier_.Verify(*sealed);
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.error().message, HasSubstr("(invalid-payload): SignedPayload.body"));

  // An empty payload parses as an empty SignedPayload and fails its rules.
  sealed = SealDatagram(kKeyId, TestKey(), {});
  ASSERT_TRUE(sealed.ok());
  EXPECT_EQ(RejectionOf(*sealed), R::kInvalidPayload);
}

TEST_F(DatagramTest, ReplayIsRejected) {
  const auto datagram = SignedTrigger();
  EXPECT_TRUE(verifier_.Verify(datagram).ok());
  EXPECT_EQ(RejectionOf(datagram), R::kReplayed);
  EXPECT_EQ(RejectionOf(datagram), R::kReplayed);
  EXPECT_EQ(verifier_.counters().count(R::kReplayed), 2u);
}

TEST_F(DatagramTest, ReorderedWithinWindowAcceptedOutsideRejected) {
  std::vector<std::vector<std::uint8_t>> sent;
  for (int i = 0; i < 100; ++i) sent.push_back(SignedTrigger());  // sequences 1..100
  EXPECT_TRUE(verifier_.Verify(sent[99]).ok());                    // 100 arrives first
  EXPECT_EQ(RejectionOf(sent[35]), R::kTooOld);                    // 36: 64 below the highest
  for (int i = 36; i < 99; ++i) EXPECT_TRUE(verifier_.Verify(sent[i]).ok()) << "sequence " << i + 1;
  EXPECT_EQ(RejectionOf(sent[50]), R::kReplayed);
  EXPECT_EQ(RejectionOf(sent[0]), R::kTooOld);
  EXPECT_EQ(verifier_.counters().accepted, 64u);
}

TEST_F(DatagramTest, SendersHaveSeparateWindows) {
  DatagramSigner node(kKeyId, TestKey(), "pool-node-1", 1);
  ClockSyncRequest request;
  request.set_sequence(1);
  auto from_node = node.SignClockSyncRequest(request, std::nullopt);
  ASSERT_TRUE(from_node.ok());
  EXPECT_TRUE(verifier_.Verify(SignedTrigger()).ok());  // server sequence 1
  EXPECT_TRUE(verifier_.Verify(*from_node).ok());       // node sequence 1
  EXPECT_EQ(verifier_.sender_count(), 2u);
  verifier_.ForgetSender("pool-node-1");
  EXPECT_TRUE(verifier_.Verify(*from_node).ok());  // window reset: accepted again
}

TEST_F(DatagramTest, StaleSendTimeRejectedWithoutBurningTheSequence) {
  const auto datagram = SignedTrigger(At(10'000'000'000));
  auto result = verifier_.Verify(datagram, At(12'000'000'001));  // 2 s + 1 ns later
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.error().message, HasSubstr("(stale)"));
  EXPECT_EQ(RejectionOf(datagram, At(7'999'999'999)), R::kStale);  // from the future
  EXPECT_TRUE(verifier_.Verify(datagram, At(12'000'000'000)).ok());   // exactly max age
  // Extreme times do not overflow the age computation.
  const auto far = SignedTrigger(At(std::numeric_limits<std::int64_t>::max()));
  EXPECT_EQ(RejectionOf(far, At(std::numeric_limits<std::int64_t>::min() + 1)), R::kStale);
}

TEST_F(DatagramTest, TooManySenders) {
  VerifierOptions options;
  options.max_senders = 2;
  DatagramVerifier verifier(TestKeyring(), options);
  for (const char* sender : {"a", "b", "c"}) {
    DatagramSigner signer(kKeyId, TestKey(), sender, 1);
    auto datagram = signer.SignTrigger(testing::SampleTrigger(), std::nullopt);
    ASSERT_TRUE(datagram.ok());
    auto result = verifier.Verify(*datagram);
    EXPECT_EQ(result.ok(), std::string(sender) != "c") << sender;
  }
  EXPECT_EQ(verifier.counters().count(R::kTooManySenders), 1u);
}

TEST(ReplayWindow, Rules) {
  ReplayWindow window;
  EXPECT_EQ(window.Check(1), ReplayWindow::Verdict::kAccept);
  window.Commit(1);
  EXPECT_EQ(window.Check(1), ReplayWindow::Verdict::kReplayed);
  window.Commit(1000);  // a jump wider than the window forgets everything below
  EXPECT_EQ(window.highest(), 1000u);
  EXPECT_EQ(window.Check(1000), ReplayWindow::Verdict::kReplayed);
  EXPECT_EQ(window.Check(999), ReplayWindow::Verdict::kAccept);
  EXPECT_EQ(window.Check(937), ReplayWindow::Verdict::kAccept);
  EXPECT_EQ(window.Check(936), ReplayWindow::Verdict::kTooOld);
  window.Commit(937);
  EXPECT_EQ(window.Check(937), ReplayWindow::Verdict::kReplayed);
  window.Commit(1001);  // shift by one keeps 937 (now 64 below: outside)
  EXPECT_EQ(window.Check(937), ReplayWindow::Verdict::kTooOld);
  EXPECT_EQ(window.Check(1000), ReplayWindow::Verdict::kReplayed);
  const std::uint64_t top = std::numeric_limits<std::uint64_t>::max();
  window.Commit(top);
  EXPECT_EQ(window.Check(top), ReplayWindow::Verdict::kReplayed);
  EXPECT_EQ(window.Check(top - 1), ReplayWindow::Verdict::kAccept);
  EXPECT_EQ(window.Check(1001), ReplayWindow::Verdict::kTooOld);
}

TEST(Signer, SequenceIncreasesAcrossThreads) {
  DatagramSigner signer(kKeyId, TestKey(), "server", 10);
  EXPECT_EQ(signer.next_sequence(), 10u);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&signer] {
      for (int i = 0; i < 50; ++i) ASSERT_TRUE(signer.SignTrigger(testing::SampleTrigger(), std::nullopt).ok());
    });
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(signer.next_sequence(), 210u);
  EXPECT_GT(DatagramSigner::InitialSequenceFromClock(), std::uint64_t{1'700'000'000} * 1'000'000'000);
  // A payload that breaks the rules is not signed.
  Trigger bad = testing::SampleTrigger();
  bad.set_take_id("");
  auto refused = signer.SignTrigger(bad, std::nullopt);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.error().message, HasSubstr("signing datagram: SignedPayload.trigger.take_id"));
}

TEST(Keys, ParseHexBase64AndBare) {
  auto hex = ParseKey("hex:000102030405060708090a0b0c0d0e0F");
  ASSERT_TRUE(hex.ok());
  EXPECT_EQ(hex->size(), 16u);
  EXPECT_EQ((*hex)[15], 15);
  auto b64 = ParseKey("base64:AAECAwQFBgcICQoLDA0ODw==");
  ASSERT_TRUE(b64.ok()) << b64.error().message;
  EXPECT_EQ(*b64, *hex);
  auto b64_one_pad = ParseKey("base64:AAECAwQFBgcICQoLDA0ODxAREhM=");
  ASSERT_TRUE(b64_one_pad.ok());
  EXPECT_EQ(b64_one_pad->size(), 20u);
  EXPECT_EQ((*b64_one_pad)[19], 19);
  auto bare = ParseKey("000102030405060708090a0b0c0d0e0f");
  ASSERT_TRUE(bare.ok());
  EXPECT_EQ(*bare, *hex);

  EXPECT_THAT(ParseKey("hex:abc").error().message, HasSubstr("odd number of digits"));
  EXPECT_THAT(ParseKey("hex:zz").error().message, HasSubstr("non-hex character at position 0"));
  EXPECT_THAT(ParseKey("base64:AAE").error().message, HasSubstr("multiple of 4"));
  EXPECT_THAT(ParseKey("base64:A=AA").error().message, HasSubstr("invalid character at position 1"));
  EXPECT_THAT(ParseKey("base64:AA=A").error().message, HasSubstr("invalid character at position 3"));
  EXPECT_THAT(ParseKey("secret!").error().message, HasSubstr("expected 'hex:<digits>'"));
  // The key material never appears in an error.
  EXPECT_THAT(ParseKey("hex:s3cr3tkey").error().message, ::testing::Not(HasSubstr("s3cr3t")));
}

TEST(Keys, KeyringRules) {
  Keyring keyring;
  auto short_key = keyring.AddFromString(3, "hex:00112233");
  ASSERT_FALSE(short_key.ok());
  EXPECT_THAT(short_key.error().message, HasSubstr("key id 3: key has 4 bytes, at least 16"));
  auto bad = keyring.AddFromString(4, "hex:xyz0");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.error().message, HasSubstr("key id 4: key: hex value"));
  EXPECT_TRUE(keyring.AddFromString(3, "base64:AAECAwQFBgcICQoLDA0ODw==").ok());
  EXPECT_EQ(keyring.Add(3, TestKey()).error().code, swimcap::ErrorCode::kAlreadyExists);
  ASSERT_NE(keyring.Find(3), nullptr);
  EXPECT_EQ(keyring.Find(4), nullptr);
  keyring.Remove(3);
  EXPECT_EQ(keyring.size(), 0u);
}

TEST(Counters, NamesAreDistinctAndToStringListsNonZero) {
  std::set<std::string> names;
  for (std::size_t i = 0; i < kDatagramRejectionCount; ++i)
    names.insert(DatagramRejectionName(static_cast<R>(i)));
  EXPECT_EQ(names.size(), kDatagramRejectionCount);
  EXPECT_FALSE(names.contains("unknown"));
  DatagramCounters counters;
  counters.accepted = 10;
  counters.rejected[static_cast<std::size_t>(R::kBadMac)] = 2;
  counters.rejected[static_cast<std::size_t>(R::kReplayed)] = 1;
  EXPECT_EQ(counters.ToString(), "accepted=10 bad-mac=2 replayed=1");
  EXPECT_EQ(counters.total_rejected(), 3u);
}

}  // namespace
}  // namespace swimcap::proto
