// Signed UDP datagrams: the fast path for clock sync and triggers.
//
// Layout (all integers big-endian):
//   offset  size  field
//        0     4  magic "SWC1"
//        4     1  version (kDatagramVersion)
//        5     4  key id (selects the pre-shared key in the Keyring)
//        9     2  payload length P
//       11     P  payload: serialized SignedPayload (proto/swimcap.proto)
//     11+P    32  HMAC-SHA256(key, bytes [0, 11+P))
// The whole datagram is exactly 43 + P bytes; anything else is rejected.
//
// DatagramVerifier checks, in this order, and counts every rejection by reason:
// size, magic, version, key id, length, MAC (constant-time compare), payload parse,
// payload rules (proto/messages.h), the per-sender replay window, and (when the caller
// knows the session time) the send-time age. The replay window is only advanced by a
// datagram that passed every check, so a forged or stale datagram cannot burn a
// sequence number. docs/protocol.md explains the rules.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "common/time.h"
#include "proto/swimcap.pb.h"

namespace swimcap::proto {

inline constexpr std::array<std::uint8_t, 4> kDatagramMagic = {'S', 'W', 'C', '1'};
inline constexpr std::uint8_t kDatagramVersion = 1;
inline constexpr std::size_t kDatagramHeaderBytes = 11;
inline constexpr std::size_t kDatagramMacBytes = 32;
inline constexpr std::size_t kDatagramOverheadBytes = kDatagramHeaderBytes + kDatagramMacBytes;
/// One Ethernet frame without IP fragmentation (1500 - IPv4 20 - UDP 8, with margin).
inline constexpr std::size_t kDefaultMaxDatagramBytes = 1400;
/// Shorter keys are refused: HMAC-SHA256 wants at least 128 bits of secret.
inline constexpr std::size_t kMinKeyBytes = 16;

/// Decodes a key given as "hex:<hex digits>", "base64:<base64>", or bare hex digits.
/// Errors never repeat the key material.
Result<std::vector<std::uint8_t>> ParseKey(std::string_view text);

/// Pre-shared keys by key id. Key rotation: add the new id on every node, switch signers,
/// then remove the old id.
class Keyring {
 public:
  /// Fails for keys shorter than kMinKeyBytes and for an id already present.
  Status Add(std::uint32_t key_id, std::vector<std::uint8_t> key);
  /// ParseKey + Add; the error names the key id.
  Status AddFromString(std::uint32_t key_id, std::string_view text);
  void Remove(std::uint32_t key_id) { keys_.erase(key_id); }
  /// nullptr for an unknown id.
  const std::vector<std::uint8_t>* Find(std::uint32_t key_id) const;
  std::size_t size() const { return keys_.size(); }

 private:
  std::map<std::uint32_t, std::vector<std::uint8_t>> keys_;
};

/// Builds a datagram around already-serialized payload bytes (no checks on the payload:
/// tests and the fuzzer use it to sign arbitrary bytes). Fails only if the payload does
/// not fit the 16-bit length field or the key is empty.
Result<std::vector<std::uint8_t>> SealDatagram(std::uint32_t key_id,
                                               std::span<const std::uint8_t> key,
                                               std::span<const std::uint8_t> payload);

/// Why a datagram was rejected. Names (DatagramRejectionName) are stable; status reports
/// and logs use them.
enum class DatagramRejection : std::uint8_t {
  kTruncated,       ///< "truncated": shorter than header + MAC, or than the length field says
  kOversized,       ///< "oversized": larger than max_datagram_bytes
  kBadMagic,        ///< "bad-magic"
  kBadVersion,      ///< "bad-version"
  kUnknownKey,      ///< "unknown-key": key id not in the keyring
  kTrailingBytes,   ///< "trailing-bytes": longer than the length field says
  kBadMac,          ///< "bad-mac"
  kUnparseable,     ///< "unparseable": MAC ok but not a SignedPayload
  kInvalidPayload,  ///< "invalid-payload": parsed but breaks a field rule
  kReplayed,        ///< "replayed": sequence already accepted from this sender
  kTooOld,          ///< "too-old": sequence below the replay window
  kStale,           ///< "stale": send time missing or further than max_age from now
  kTooManySenders,  ///< "too-many-senders": sender table full (max_senders)
};
inline constexpr std::size_t kDatagramRejectionCount = 13;
const char* DatagramRejectionName(DatagramRejection reason);

struct DatagramCounters {
  std::uint64_t accepted = 0;
  std::array<std::uint64_t, kDatagramRejectionCount> rejected = {};

  std::uint64_t count(DatagramRejection reason) const {
    return rejected[static_cast<std::size_t>(reason)];
  }
  std::uint64_t total_rejected() const;
  /// "accepted=10 bad-mac=2 replayed=1" (reasons with a zero count left out).
  std::string ToString() const;
};

/// Anti-replay sliding window over 64-bit sequence numbers (RFC 4303 section 3.4.3 /
/// WireGuard style): remembers the highest accepted sequence and a bitmap of the
/// kWindowSize sequences at and below it.
class ReplayWindow {
 public:
  static constexpr std::uint64_t kWindowSize = 64;
  enum class Verdict { kAccept, kReplayed, kTooOld };

  /// Does not change the window.
  Verdict Check(std::uint64_t sequence) const;
  /// Records `sequence` as seen; call only after Check() said kAccept.
  void Commit(std::uint64_t sequence);
  std::uint64_t highest() const { return highest_; }

 private:
  std::uint64_t highest_ = 0;  // 0 = nothing seen yet (sequence 0 is never valid)
  std::uint64_t bitmap_ = 0;   // bit i set: sequence highest_ - i was accepted
};

struct VerifierOptions {
  /// Datagrams larger than this are rejected before any other work.
  std::size_t max_datagram_bytes = kDefaultMaxDatagramBytes;
  /// Stale rule, applied when Verify() is given the current session time:
  /// |now - send_time| must be <= max_age. 2 s covers clock-sync error and scheduling
  /// lead with a wide margin while a captured trigger cannot be replayed later.
  Duration max_age = Seconds(2);
  /// Replay windows kept (one per sender id). Senders hold the pre-shared key, so this
  /// only bounds memory against a misbehaving node.
  std::size_t max_senders = 1024;
};

struct VerifiedDatagram {
  std::uint32_t key_id = 0;
  SignedPayload payload;
};

/// Not thread-safe: one receive thread owns a verifier.
class DatagramVerifier {
 public:
  explicit DatagramVerifier(Keyring keyring, VerifierOptions options = {});

  /// Checks one received datagram. `now` is the receiver's current session time, or
  /// nullopt when it has none yet (a client before clock sync): then the stale rule is
  /// skipped. Errors are kAuthentication (unknown key, bad MAC) or kProtocol, with the
  /// reason name first: "datagram rejected (replayed): sequence 17 from node-2 ...".
  Result<VerifiedDatagram> Verify(std::span<const std::uint8_t> datagram,
                                  std::optional<SessionTime> now = std::nullopt);

  const DatagramCounters& counters() const { return counters_; }
  const Keyring& keyring() const { return keyring_; }
  Keyring& keyring() { return keyring_; }
  /// Drops the replay window of a sender (e.g. a node that re-registered after restart
  /// and whose sequence therefore starts again).
  void ForgetSender(const std::string& sender_id) { windows_.erase(sender_id); }
  std::size_t sender_count() const { return windows_.size(); }

 private:
  swimcap::Error Reject(DatagramRejection reason, swimcap::ErrorCode code, std::string detail);

  Keyring keyring_;
  VerifierOptions options_;
  std::map<std::string, ReplayWindow, std::less<>> windows_;
  DatagramCounters counters_;
};

/// Signs payloads of one sender. The sequence is strictly increasing (atomic: several
/// threads may sign). Starting it at the CLOCK_REALTIME nanosecond count
/// (InitialSequenceFromClock) keeps it increasing across restarts of the sender, so the
/// receivers' replay windows need no reset.
class DatagramSigner {
 public:
  DatagramSigner(std::uint32_t key_id, std::vector<std::uint8_t> key, std::string sender_id,
                 std::uint64_t first_sequence);
  static std::uint64_t InitialSequenceFromClock();

  /// Fills sender_id, sequence and send_time_ns (absent if `send_time` is nullopt) into a
  /// copy of `payload` (whose body must be set), and returns the signed datagram.
  Result<std::vector<std::uint8_t>> Sign(const SignedPayload& payload,
                                         std::optional<SessionTime> send_time);
  Result<std::vector<std::uint8_t>> SignTrigger(const Trigger& trigger,
                                                std::optional<SessionTime> send_time);
  Result<std::vector<std::uint8_t>> SignClockSyncRequest(const ClockSyncRequest& request,
                                                         std::optional<SessionTime> send_time);
  Result<std::vector<std::uint8_t>> SignClockSyncReply(const ClockSyncReply& reply,
                                                       std::optional<SessionTime> send_time);

  /// The sequence the next Sign() will use.
  std::uint64_t next_sequence() const { return next_sequence_.load(); }
  const std::string& sender_id() const { return sender_id_; }

 private:
  std::uint32_t key_id_;
  std::vector<std::uint8_t> key_;
  std::string sender_id_;
  std::atomic<std::uint64_t> next_sequence_;
};

}  // namespace swimcap::proto
