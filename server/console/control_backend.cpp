#include "server/console/control_backend.h"

#include "server/control_channel.h"

namespace swimcap::console {

using nlohmann::json;

Result<std::string> DecodeBase64(std::string_view in) {
  std::string out;
  std::uint32_t val = 0;
  int bits = -8;
  std::size_t pad = 0;
  for (char ch : in) {
    const auto c = static_cast<unsigned char>(ch);
    int d;
    if (c >= 'A' && c <= 'Z') d = c - 'A';
    else if (c >= 'a' && c <= 'z') d = c - 'a' + 26;
    else if (c >= '0' && c <= '9') d = c - '0' + 52;
    else if (c == '+') d = 62;
    else if (c == '/') d = 63;
    else if (c == '=') { ++pad; continue; }
    else return MakeError(ErrorCode::kInvalidArgument, "base64: bad character 0x{:02x}", c);
    if (pad) return MakeError(ErrorCode::kInvalidArgument, "base64: data after padding");
    val = ((val << 6) | static_cast<std::uint32_t>(d)) & 0xFFFFFF;
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<char>((val >> bits) & 0xFF));
      bits -= 8;
    }
  }
  return out;
}

ControlChannelBackend::ControlChannelBackend(std::string host, std::uint16_t port, std::string control_token)
    : host_(std::move(host)), port_(port), token_(std::move(control_token)) {}

Result<json> ControlChannelBackend::Call(json request, Duration timeout) {
  request["token"] = token_;
  auto reply = server::ControlRequest(host_, port_, request, timeout);
  if (!reply) return reply.error().Context("session server control channel");
  if (!reply->is_object() || !reply->value("ok", false)) {
    const json err = reply->is_object() && reply->contains("error") && (*reply)["error"].is_object()
                         ? (*reply)["error"] : json::object();
    const std::string code = err.value("code", "internal");
    ErrorCode ec = ErrorCode::kInternal;
    for (ErrorCode c : {ErrorCode::kInvalidArgument, ErrorCode::kNotFound, ErrorCode::kAlreadyExists, ErrorCode::kIo,
                        ErrorCode::kNoSpace, ErrorCode::kProtocol, ErrorCode::kAuthentication, ErrorCode::kState,
                        ErrorCode::kTimeout, ErrorCode::kUnavailable, ErrorCode::kResourceExhausted,
                        ErrorCode::kUnsupported}) {
      if (code == ErrorCodeName(c)) ec = c;
    }
    return Error{ec, err.value("message", "session server refused the request")};
  }
  return std::move(reply).value();
}

Result<json> ControlChannelBackend::Snapshot() { return Call({{"command", "status"}}, Seconds(3)); }
Result<json> ControlChannelBackend::Takes() { return Call({{"command", "takes"}}, Seconds(3)); }
Result<json> ControlChannelBackend::Start(const std::string& take_name) {
  return Call({{"command", "start"}, {"name", take_name}, {"immediate", false}}, Seconds(15));
}
Result<json> ControlChannelBackend::Stop() { return Call({{"command", "stop"}}, Seconds(30)); }
Result<json> ControlChannelBackend::Abort() { return Call({{"command", "abort"}}, Seconds(10)); }

Result<Preview> ControlChannelBackend::GetPreview(const std::string& camera, std::uint32_t max_width) {
  SWIMCAP_ASSIGN_OR_RETURN(json reply, Call({{"command", "preview"}, {"camera", camera}, {"max_width", max_width}},
                                            Seconds(4)));
  Preview p;
  p.camera = camera;
  p.width = reply.value("width", 0u);
  p.height = reply.value("height", 0u);
  SWIMCAP_ASSIGN_OR_RETURN(p.jpeg, DecodeBase64(reply.value("jpeg_base64", std::string())));
  if (p.jpeg.size() < 4 || static_cast<unsigned char>(p.jpeg[0]) != 0xFF || static_cast<unsigned char>(p.jpeg[1]) != 0xD8) {
    return MakeError(ErrorCode::kProtocol, "preview of {} is not a JPEG", camera);
  }
  return p;
}

}  // namespace swimcap::console
