#include "proto/hello_auth.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <openssl/rand.h>

namespace swimcap::proto {

namespace {
constexpr std::string_view kHelloMacContext{"swimcap-hello-v1\0", 17};
}  // namespace

Result<HelloChallenge> MakeHelloChallenge(std::uint32_t key_id) {
  std::uint8_t nonce[kHelloNonceBytes];
  if (RAND_bytes(nonce, static_cast<int>(sizeof nonce)) != 1) {
    return MakeError(swimcap::ErrorCode::kInternal, "hello challenge: no random bytes from OpenSSL");
  }
  HelloChallenge c;
  c.set_nonce(std::string(reinterpret_cast<const char*>(nonce), sizeof nonce));
  c.set_key_id(key_id);
  return c;
}

std::string HelloMac(std::span<const std::uint8_t> key, std::string_view nonce, std::string_view node_id) {
  std::string data;
  data.reserve(kHelloMacContext.size() + nonce.size() + node_id.size());
  data.append(kHelloMacContext);
  data.append(nonce);
  data.append(node_id);
  unsigned char mac[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  if (!HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()), reinterpret_cast<const unsigned char*>(data.data()),
            data.size(), mac, &size)) {
    return {};
  }
  return std::string(reinterpret_cast<const char*>(mac), size);
}

void SignHello(Hello& hello, std::uint32_t key_id, std::span<const std::uint8_t> key,
               const HelloChallenge& challenge) {
  hello.set_auth_key_id(key_id);
  hello.set_auth_mac(HelloMac(key, challenge.nonce(), hello.node_id()));
}

Status VerifyHello(const Hello& hello, const HelloChallenge& challenge, const Keyring& keyring) {
  if (hello.auth_mac().empty()) {
    return MakeError(swimcap::ErrorCode::kAuthentication, "Hello.auth_mac: missing (node '{}' did not sign its hello)",
                     hello.node_id());
  }
  if (hello.auth_key_id() != challenge.key_id()) {
    return MakeError(swimcap::ErrorCode::kAuthentication, "Hello.auth_key_id {}: the server asked for key {}",
                     hello.auth_key_id(), challenge.key_id());
  }
  const std::vector<std::uint8_t>* key = keyring.Find(hello.auth_key_id());
  if (!key) return MakeError(swimcap::ErrorCode::kAuthentication, "Hello.auth_key_id {}: unknown key", hello.auth_key_id());
  const std::string expected = HelloMac(*key, challenge.nonce(), hello.node_id());
  if (expected.size() != hello.auth_mac().size() ||
      CRYPTO_memcmp(expected.data(), hello.auth_mac().data(), expected.size()) != 0) {
    return MakeError(swimcap::ErrorCode::kAuthentication, "Hello.auth_mac: does not verify for node '{}' (wrong key?)",
                     hello.node_id());
  }
  return OkStatus();
}

}  // namespace swimcap::proto
