#include "proto/datagram.h"

#include <cstring>

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include "proto/messages.h"

namespace swimcap::proto {
namespace {

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

Result<std::vector<std::uint8_t>> ParseHex(std::string_view hex) {
  if (hex.size() % 2 != 0)
    return MakeError(swimcap::ErrorCode::kInvalidArgument,
                     "key: hex value has an odd number of digits ({})", hex.size());
  std::vector<std::uint8_t> out(hex.size() / 2);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const int hi = HexValue(hex[2 * i]);
    const int lo = HexValue(hex[2 * i + 1]);
    if (hi < 0 || lo < 0)
      return MakeError(swimcap::ErrorCode::kInvalidArgument,
                       "key: hex value has a non-hex character at position {}",
                       2 * i + (hi < 0 ? 0 : 1));
    out[i] = static_cast<std::uint8_t>(hi * 16 + lo);
  }
  return out;
}

bool IsBase64Char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '+' ||
         c == '/';
}

Result<std::vector<std::uint8_t>> ParseBase64(std::string_view text) {
  if (text.empty() || text.size() % 4 != 0)
    return MakeError(swimcap::ErrorCode::kInvalidArgument,
                     "key: base64 value must be a non-empty multiple of 4 characters, got {}",
                     text.size());
  std::size_t padding = 0;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '=' && i + 2 >= text.size()) {
      ++padding;
      continue;
    }
    if (padding > 0 || !IsBase64Char(c))
      return MakeError(swimcap::ErrorCode::kInvalidArgument,
                       "key: base64 value has an invalid character at position {}", i);
  }
  std::vector<std::uint8_t> out(text.size() / 4 * 3);
  const int n = EVP_DecodeBlock(out.data(), reinterpret_cast<const unsigned char*>(text.data()),
                                static_cast<int>(text.size()));
  if (n < 0 || static_cast<std::size_t>(n) < padding)
    return MakeError(swimcap::ErrorCode::kInvalidArgument, "key: base64 value does not decode");
  out.resize(static_cast<std::size_t>(n) - padding);  // EVP_DecodeBlock counts padding as 0s
  return out;
}

void WriteBigEndian(std::uint64_t value, std::size_t bytes, std::uint8_t* p) {
  for (std::size_t i = 0; i < bytes; ++i) p[i] = static_cast<std::uint8_t>(value >> (8 * (bytes - 1 - i)));
}

std::uint64_t ReadBigEndian(const std::uint8_t* p, std::size_t bytes) {
  std::uint64_t value = 0;
  for (std::size_t i = 0; i < bytes; ++i) value = (value << 8) | p[i];
  return value;
}

bool ComputeMac(std::span<const std::uint8_t> key, std::span<const std::uint8_t> data,
                std::uint8_t* mac) {
  unsigned int mac_size = 0;
  const unsigned char* ok = HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()),
                                 data.data(), data.size(), mac, &mac_size);
  return ok != nullptr && mac_size == kDatagramMacBytes;
}

// |a - b| without signed overflow for any pair of int64 values.
std::uint64_t AbsDifference(std::int64_t a, std::int64_t b) {
  const auto ua = static_cast<std::uint64_t>(a);
  const auto ub = static_cast<std::uint64_t>(b);
  return a >= b ? ua - ub : ub - ua;
}

}  // namespace

Result<std::vector<std::uint8_t>> ParseKey(std::string_view text) {
  Result<std::vector<std::uint8_t>> key = std::vector<std::uint8_t>{};
  if (text.starts_with("hex:")) {
    key = ParseHex(text.substr(4));
  } else if (text.starts_with("base64:")) {
    key = ParseBase64(text.substr(7));
  } else {
    key = ParseHex(text);
    if (!key)
      return MakeError(swimcap::ErrorCode::kInvalidArgument,
                       "key: expected 'hex:<digits>', 'base64:<text>' or bare hex digits ({})",
                       key.error().message);
  }
  return key;
}

Status Keyring::Add(std::uint32_t key_id, std::vector<std::uint8_t> key) {
  if (key.size() < kMinKeyBytes)
    return MakeError(swimcap::ErrorCode::kInvalidArgument,
                     "key id {}: key has {} bytes, at least {} required", key_id, key.size(),
                     kMinKeyBytes);
  if (keys_.contains(key_id))
    return MakeError(swimcap::ErrorCode::kAlreadyExists, "key id {}: already in the keyring",
                     key_id);
  keys_.emplace(key_id, std::move(key));
  return OkStatus();
}

Status Keyring::AddFromString(std::uint32_t key_id, std::string_view text) {
  auto key = ParseKey(text);
  if (!key) return key.error().Context(fmt::format("key id {}", key_id));
  return Add(key_id, std::move(*key));
}

const std::vector<std::uint8_t>* Keyring::Find(std::uint32_t key_id) const {
  auto it = keys_.find(key_id);
  return it == keys_.end() ? nullptr : &it->second;
}

Result<std::vector<std::uint8_t>> SealDatagram(std::uint32_t key_id,
                                               std::span<const std::uint8_t> key,
                                               std::span<const std::uint8_t> payload) {
  if (key.empty()) return MakeError(swimcap::ErrorCode::kInvalidArgument, "datagram: empty key");
  if (payload.size() > 0xFFFF)
    return MakeError(swimcap::ErrorCode::kResourceExhausted,
                     "datagram: payload of {} bytes does not fit the 16-bit length field",
                     payload.size());
  std::vector<std::uint8_t> out(kDatagramOverheadBytes + payload.size());
  std::memcpy(out.data(), kDatagramMagic.data(), kDatagramMagic.size());
  out[4] = kDatagramVersion;
  WriteBigEndian(key_id, 4, out.data() + 5);
  WriteBigEndian(payload.size(), 2, out.data() + 9);
  if (!payload.empty()) std::memcpy(out.data() + kDatagramHeaderBytes, payload.data(), payload.size());
  const std::size_t signed_bytes = kDatagramHeaderBytes + payload.size();
  if (!ComputeMac(key, std::span(out.data(), signed_bytes), out.data() + signed_bytes))
    return MakeError(swimcap::ErrorCode::kInternal, "datagram: HMAC-SHA256 failed");
  return out;
}

const char* DatagramRejectionName(DatagramRejection reason) {
  switch (reason) {
    case DatagramRejection::kTruncated: return "truncated";
    case DatagramRejection::kOversized: return "oversized";
    case DatagramRejection::kBadMagic: return "bad-magic";
    case DatagramRejection::kBadVersion: return "bad-version";
    case DatagramRejection::kUnknownKey: return "unknown-key";
    case DatagramRejection::kTrailingBytes: return "trailing-bytes";
    case DatagramRejection::kBadMac: return "bad-mac";
    case DatagramRejection::kUnparseable: return "unparseable";
    case DatagramRejection::kInvalidPayload: return "invalid-payload";
    case DatagramRejection::kReplayed: return "replayed";
    case DatagramRejection::kTooOld: return "too-old";
    case DatagramRejection::kStale: return "stale";
    case DatagramRejection::kTooManySenders: return "too-many-senders";
  }
  return "unknown";
}

std::uint64_t DatagramCounters::total_rejected() const {
  std::uint64_t total = 0;
  for (std::uint64_t n : rejected) total += n;
  return total;
}

std::string DatagramCounters::ToString() const {
  std::string out = fmt::format("accepted={}", accepted);
  for (std::size_t i = 0; i < kDatagramRejectionCount; ++i) {
    if (rejected[i] != 0)
      out += fmt::format(" {}={}", DatagramRejectionName(static_cast<DatagramRejection>(i)),
                         rejected[i]);
  }
  return out;
}

ReplayWindow::Verdict ReplayWindow::Check(std::uint64_t sequence) const {
  if (sequence > highest_) return Verdict::kAccept;
  const std::uint64_t age = highest_ - sequence;
  if (age >= kWindowSize) return Verdict::kTooOld;
  return (bitmap_ >> age) & 1u ? Verdict::kReplayed : Verdict::kAccept;
}

void ReplayWindow::Commit(std::uint64_t sequence) {
  if (sequence > highest_) {
    const std::uint64_t shift = sequence - highest_;
    bitmap_ = shift >= kWindowSize ? 0 : bitmap_ << shift;
    bitmap_ |= 1u;
    highest_ = sequence;
  } else {
    bitmap_ |= std::uint64_t{1} << (highest_ - sequence);
  }
}

DatagramVerifier::DatagramVerifier(Keyring keyring, VerifierOptions options)
    : keyring_(std::move(keyring)), options_(options) {}

swimcap::Error DatagramVerifier::Reject(DatagramRejection reason, swimcap::ErrorCode code,
                               std::string detail) {
  ++counters_.rejected[static_cast<std::size_t>(reason)];
  return swimcap::Error{code, fmt::format("datagram rejected ({}): {}", DatagramRejectionName(reason), detail)};
}

Result<VerifiedDatagram> DatagramVerifier::Verify(std::span<const std::uint8_t> datagram,
                                                  std::optional<SessionTime> now) {
  using R = DatagramRejection;
  constexpr auto kProtocol = swimcap::ErrorCode::kProtocol;
  constexpr auto kAuth = swimcap::ErrorCode::kAuthentication;
  const std::size_t size = datagram.size();
  if (size > options_.max_datagram_bytes)
    return Reject(R::kOversized, kProtocol,
                  fmt::format("{} bytes, at most {} allowed", size, options_.max_datagram_bytes));
  if (size < kDatagramOverheadBytes)
    return Reject(R::kTruncated, kProtocol,
                  fmt::format("{} bytes, a datagram has at least {}", size, kDatagramOverheadBytes));
  const std::uint8_t* p = datagram.data();
  if (std::memcmp(p, kDatagramMagic.data(), kDatagramMagic.size()) != 0)
    return Reject(R::kBadMagic, kProtocol, "first 4 bytes are not \"SWC1\"");
  if (p[4] != kDatagramVersion)
    return Reject(R::kBadVersion, kProtocol,
                  fmt::format("version {}, this build speaks {}", p[4], kDatagramVersion));
  const auto key_id = static_cast<std::uint32_t>(ReadBigEndian(p + 5, 4));
  const std::vector<std::uint8_t>* key = keyring_.Find(key_id);
  if (key == nullptr) return Reject(R::kUnknownKey, kAuth, fmt::format("key id {} is not in the keyring", key_id));
  const std::size_t payload_size = ReadBigEndian(p + 9, 2);
  const std::size_t expected = kDatagramOverheadBytes + payload_size;
  if (size < expected)
    return Reject(R::kTruncated, kProtocol,
                  fmt::format("{} bytes, the length field says {}", size, expected));
  if (size > expected)
    return Reject(R::kTrailingBytes, kProtocol,
                  fmt::format("{} bytes, the length field says {}", size, expected));

  const std::size_t signed_bytes = kDatagramHeaderBytes + payload_size;
  std::uint8_t mac[kDatagramMacBytes];
  if (!ComputeMac(*key, datagram.first(signed_bytes), mac))
    return Reject(R::kBadMac, kAuth, "HMAC-SHA256 computation failed");
  if (CRYPTO_memcmp(mac, p + signed_bytes, kDatagramMacBytes) != 0)
    return Reject(R::kBadMac, kAuth, fmt::format("HMAC does not match key id {}", key_id));

  VerifiedDatagram out;
  out.key_id = key_id;
  if (!out.payload.ParseFromArray(p + kDatagramHeaderBytes, static_cast<int>(payload_size)))
    return Reject(R::kUnparseable, kProtocol,
                  fmt::format("{} payload bytes are not a SignedPayload", payload_size));
  if (auto valid = ValidateSignedPayload(out.payload); !valid)
    return Reject(R::kInvalidPayload, kProtocol, valid.error().message);

  const SignedPayload& payload = out.payload;
  auto window = windows_.find(payload.sender_id());
  if (window == windows_.end() && windows_.size() >= options_.max_senders)
    return Reject(R::kTooManySenders, kProtocol,
                  fmt::format("new sender '{}' but {} senders are tracked already",
                              payload.sender_id(), windows_.size()));
  if (window != windows_.end()) {
    switch (window->second.Check(payload.sequence())) {
      case ReplayWindow::Verdict::kAccept: break;
      case ReplayWindow::Verdict::kReplayed:
        return Reject(R::kReplayed, kProtocol,
                      fmt::format("sequence {} from '{}' was already accepted", payload.sequence(),
                                  payload.sender_id()));
      case ReplayWindow::Verdict::kTooOld:
        return Reject(R::kTooOld, kProtocol,
                      fmt::format("sequence {} from '{}' is more than {} below the highest {}",
                                  payload.sequence(), payload.sender_id(),
                                  ReplayWindow::kWindowSize - 1, window->second.highest()));
    }
  }
  if (now.has_value()) {
    if (!payload.has_send_time_ns())
      return Reject(R::kStale, kProtocol,
                    fmt::format("no send time from '{}' but the receiver requires one",
                                payload.sender_id()));
    const std::uint64_t age = AbsDifference(now->ns(), payload.send_time_ns());
    if (age > static_cast<std::uint64_t>(options_.max_age.count()))
      return Reject(R::kStale, kProtocol,
                    fmt::format("send time {} ns from '{}' is {} ns from now {} (max age {})",
                                payload.send_time_ns(), payload.sender_id(), age, now->ns(),
                                FormatDuration(options_.max_age)));
  }
  if (window == windows_.end()) window = windows_.emplace(payload.sender_id(), ReplayWindow{}).first;
  window->second.Commit(payload.sequence());
  ++counters_.accepted;
  return out;
}

DatagramSigner::DatagramSigner(std::uint32_t key_id, std::vector<std::uint8_t> key,
                               std::string sender_id, std::uint64_t first_sequence)
    : key_id_(key_id),
      key_(std::move(key)),
      sender_id_(std::move(sender_id)),
      next_sequence_(first_sequence == 0 ? 1 : first_sequence) {}

std::uint64_t DatagramSigner::InitialSequenceFromClock() {
  const std::int64_t ns = NowRealtime().ns();
  return ns > 0 ? static_cast<std::uint64_t>(ns) : 1;
}

Result<std::vector<std::uint8_t>> DatagramSigner::Sign(const SignedPayload& payload,
                                                       std::optional<SessionTime> send_time) {
  SignedPayload filled = payload;
  filled.set_sender_id(sender_id_);
  filled.set_sequence(next_sequence_.fetch_add(1));
  if (send_time.has_value())
    filled.set_send_time_ns(send_time->ns());
  else
    filled.clear_send_time_ns();
  if (auto valid = ValidateSignedPayload(filled); !valid)
    return valid.error().Context("signing datagram");
  const std::string bytes = filled.SerializeAsString();
  return SealDatagram(key_id_, key_,
                      std::span(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
}

Result<std::vector<std::uint8_t>> DatagramSigner::SignTrigger(const Trigger& trigger,
                                                              std::optional<SessionTime> send_time) {
  SignedPayload payload;
  *payload.mutable_trigger() = trigger;
  return Sign(payload, send_time);
}

Result<std::vector<std::uint8_t>> DatagramSigner::SignClockSyncRequest(
    const ClockSyncRequest& request, std::optional<SessionTime> send_time) {
  SignedPayload payload;
  *payload.mutable_clock_sync_request() = request;
  return Sign(payload, send_time);
}

Result<std::vector<std::uint8_t>> DatagramSigner::SignClockSyncReply(
    const ClockSyncReply& reply, std::optional<SessionTime> send_time) {
  SignedPayload payload;
  *payload.mutable_clock_sync_reply() = reply;
  return Sign(payload, send_time);
}

}  // namespace swimcap::proto
