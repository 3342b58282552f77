// Hello authentication (proto/hello_auth.h): the MAC binds the key, the connection's nonce
// and the node id; everything else is refused with a message naming the field.
#include "proto/hello_auth.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <set>

#include "proto/messages.h"
#include "proto/testing/samples.h"

namespace swimcap::proto {
namespace {

using ::testing::HasSubstr;

std::vector<std::uint8_t> Key(char c) { return std::vector<std::uint8_t>(32, static_cast<std::uint8_t>(c)); }

Keyring Ring() {
  Keyring ring;
  EXPECT_TRUE(ring.Add(1, Key('k')).ok());
  return ring;
}

std::string ErrorOf(const Status& st) { return st.ok() ? "" : st.error().message; }

TEST(HelloAuth, SignedHelloVerifiesAndIsValid) {
  auto challenge = MakeHelloChallenge(1);
  ASSERT_TRUE(challenge.ok());
  EXPECT_EQ(challenge->nonce().size(), kHelloNonceBytes);
  EXPECT_TRUE(ValidateHelloChallenge(*challenge).ok());
  Hello hello = testing::SampleHello();
  SignHello(hello, 1, Key('k'), *challenge);
  EXPECT_EQ(hello.auth_mac().size(), 32u);
  EXPECT_TRUE(ValidateHello(hello).ok());
  EXPECT_TRUE(VerifyHello(hello, *challenge, Ring()).ok());
}

TEST(HelloAuth, NoncesAreFreshPerChallenge) {
  std::set<std::string> nonces;
  for (int i = 0; i < 64; ++i) nonces.insert(MakeHelloChallenge(1)->nonce());
  EXPECT_EQ(nonces.size(), 64u);
}

TEST(HelloAuth, RefusesWhatDoesNotVerify) {
  const HelloChallenge challenge = *MakeHelloChallenge(1);
  const Keyring ring = Ring();
  Hello hello = testing::SampleHello();
  // Unsigned (what a LAN host without the key sends).
  EXPECT_THAT(ErrorOf(VerifyHello(hello, challenge, ring)), HasSubstr("Hello.auth_mac: missing"));
  EXPECT_EQ(VerifyHello(hello, challenge, ring).error().code, swimcap::ErrorCode::kAuthentication);
  // Wrong key.
  SignHello(hello, 1, Key('x'), challenge);
  EXPECT_THAT(ErrorOf(VerifyHello(hello, challenge, ring)), HasSubstr("does not verify"));
  // Replayed on another connection (another nonce).
  SignHello(hello, 1, Key('k'), challenge);
  const HelloChallenge other = *MakeHelloChallenge(1);
  EXPECT_THAT(ErrorOf(VerifyHello(hello, other, ring)), HasSubstr("does not verify"));
  // Signed for another node id, then renamed (taking over "n1" with n2's MAC).
  Hello renamed = hello;
  renamed.set_node_id("another-node");
  EXPECT_THAT(ErrorOf(VerifyHello(renamed, challenge, ring)), HasSubstr("does not verify"));
  // A key id the server did not ask for / does not know.
  Hello k2 = testing::SampleHello();
  SignHello(k2, 2, Key('k'), challenge);
  EXPECT_THAT(ErrorOf(VerifyHello(k2, challenge, ring)), HasSubstr("the server asked for key 1"));
  HelloChallenge c2 = challenge;
  c2.set_key_id(2);
  EXPECT_THAT(ErrorOf(VerifyHello(k2, c2, ring)), HasSubstr("unknown key"));
  // A truncated MAC is malformed before it is wrong.
  Hello shortmac = hello;
  shortmac.set_auth_mac(hello.auth_mac().substr(0, 31));
  EXPECT_THAT(ErrorOf(ValidateHello(shortmac)), HasSubstr("Hello.auth_mac"));
  EXPECT_FALSE(VerifyHello(shortmac, challenge, ring).ok());
}

TEST(HelloAuth, ChallengeValidation) {
  HelloChallenge c;
  EXPECT_THAT(ErrorOf(ValidateHelloChallenge(c)), HasSubstr("HelloChallenge.nonce"));
  c.set_nonce(std::string(16, 'n'));
  EXPECT_THAT(ErrorOf(ValidateHelloChallenge(c)), HasSubstr("HelloChallenge.key_id"));
  c.set_key_id(1);
  EXPECT_TRUE(ValidateHelloChallenge(c).ok());
  c.set_nonce(std::string(65, 'n'));
  EXPECT_FALSE(ValidateHelloChallenge(c).ok());
}

}  // namespace
}  // namespace swimcap::proto
