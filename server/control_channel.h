// The operator control channel of swimcap-server (swimcapctl, and later the console):
// the same 4-byte big-endian length framing as the node channel (proto/framing.h), with a
// JSON object as the body, because proto/swimcap.proto has no control messages. Every
// request carries the pre-shared control token; the server compares it in constant time
// and refuses everything (status included) without it, so an unauthenticated TCP client
// can never arm, start or stop a take. The control port binds to 127.0.0.1 by default.
//
// Requests:  {"token": "...", "command": "status" | "start" | "stop" | "takes" | "preview",
//             "name": "crawl1", "immediate": false, "lead_ms": 250, "camera": "n1/cam0"}
// Replies:   {"ok": true, ...} or {"ok": false, "error": {"code": "state", "message": "..."}}
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::server {

inline constexpr std::size_t kMaxControlMessageBytes = std::size_t{16} << 20;

/// Length header + JSON text.
std::vector<std::uint8_t> EncodeControlFrame(const nlohmann::json& message);

/// Incremental decoder (same rules as proto::FrameDecoder: bounded length, sticky error).
class ControlDecoder {
 public:
  Status Feed(std::span<const std::uint8_t> bytes);
  std::optional<nlohmann::json> Next();
  bool failed() const { return !status_.ok(); }

 private:
  std::vector<std::uint8_t> buffer_;
  std::vector<nlohmann::json> ready_;
  std::size_t ready_pos_ = 0;
  Status status_;
};

/// Constant-time token comparison (CRYPTO_memcmp over equal lengths).
bool TokenMatches(std::string_view expected, std::string_view given);

/// {"ok": false, "error": {"code": <ErrorCodeName>, "message": ...}}
nlohmann::json ErrorReply(const Error& error);

/// Blocking client side (swimcapctl): connect, send one request, read one reply.
Result<nlohmann::json> ControlRequest(const std::string& host, std::uint16_t port,
                                      const nlohmann::json& request, Duration timeout);

}  // namespace swimcap::server
