// Authentication of a node's Hello on the TCP node channel (docs/protocol.md, docs/security.md).
//
// The server opens every node connection with a HelloChallenge: a fresh random nonce and
// the id of the session key. The node answers with its Hello carrying
//   auth_key_id = that key id
//   auth_mac    = HMAC-SHA256(key, "swimcap-hello-v1" 0x00 || nonce || node_id)
// The server checks it in constant time against its keyring. A missing, malformed or
// wrong MAC (or an unknown key id) refuses the Hello with ERROR_CODE_AUTHENTICATION, and
// such a connection never replaces the live connection of the node it names. The nonce is
// per connection, so a Hello recorded off the LAN cannot be replayed on another one.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "proto/datagram.h"
#include "proto/swimcap.pb.h"

namespace swimcap::proto {

inline constexpr std::size_t kHelloNonceBytes = 16;

/// A HelloChallenge with kHelloNonceBytes from the OS's CSPRNG (OpenSSL RAND_bytes).
Result<HelloChallenge> MakeHelloChallenge(std::uint32_t key_id);
/// HMAC-SHA256(key, "swimcap-hello-v1" 0x00 || nonce || node_id): 32 bytes.
std::string HelloMac(std::span<const std::uint8_t> key, std::string_view nonce, std::string_view node_id);
/// Sets hello.auth_key_id / auth_mac for `challenge` (hello.node_id must be set).
void SignHello(Hello& hello, std::uint32_t key_id, std::span<const std::uint8_t> key,
               const HelloChallenge& challenge);
/// kAuthentication naming what is wrong: no MAC, a key id the server does not expect or
/// know, or a MAC that does not verify.
Status VerifyHello(const Hello& hello, const HelloChallenge& challenge, const Keyring& keyring);

}  // namespace swimcap::proto
