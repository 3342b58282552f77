// ConsoleBackend over swimcap-server's control channel (server/control_channel.h): the
// console asks the daemon exactly what swimcapctl can ask, with the control token, over a
// fresh loopback TCP connection per call. This keeps the console out of the daemon's io
// thread and state: it sees only the daemon's public control protocol.
#pragma once

#include <cstdint>
#include <string>

#include "server/console/console_backend.h"

namespace swimcap::console {

class ControlChannelBackend final : public ConsoleBackend {
 public:
  ControlChannelBackend(std::string host, std::uint16_t port, std::string control_token);

  Result<nlohmann::json> Snapshot() override;
  Result<nlohmann::json> Takes() override;
  Result<nlohmann::json> Start(const std::string& take_name) override;
  Result<nlohmann::json> Stop() override;
  Result<nlohmann::json> Abort() override;
  Result<Preview> GetPreview(const std::string& camera, std::uint32_t max_width) override;

 private:
  Result<nlohmann::json> Call(nlohmann::json request, Duration timeout);

  const std::string host_;
  const std::uint16_t port_;
  const std::string token_;
};

/// Standard base64 (RFC 4648) decoding; kInvalidArgument on a character outside the alphabet.
Result<std::string> DecodeBase64(std::string_view in);

}  // namespace swimcap::console
