#include "proto/messages.h"

#include <cmath>
#include <set>

namespace swimcap::proto {
namespace {

// Limits on sizes a sane peer never reaches; they keep a hostile one from making us
// store or log megabytes of "name".
constexpr std::size_t kMaxTextBytes = 4096;
constexpr std::uint32_t kMaxImageDimension = 65535;

swimcap::Error Invalid(std::string_view field, std::string_view what) {
  return MakeError(swimcap::ErrorCode::kProtocol, "{}: {}", field, what);
}

std::string Sub(std::string_view parent, std::string_view child) {
  return fmt::format("{}.{}", parent, child);
}

std::string Indexed(std::string_view parent, std::string_view child, int index) {
  return fmt::format("{}.{}[{}]", parent, child, index);
}

Status CheckText(const std::string& text, std::string_view field, bool required) {
  if (required && text.empty()) return Invalid(field, "required but empty");
  if (text.size() > kMaxTextBytes)
    return Invalid(field, fmt::format("{} bytes, at most {} allowed", text.size(), kMaxTextBytes));
  return OkStatus();
}

Status CheckId(const std::string& id, std::string_view field) {
  if (id.empty()) return Invalid(field, "required but empty");
  if (!IsValidNodeId(id))
    return Invalid(field, "must be 1..64 characters of [A-Za-z0-9._-]");
  return OkStatus();
}

// A path below the output root: relative, no empty or ".." component.
Status CheckRelativePath(const std::string& path, std::string_view field) {
  SWIMCAP_RETURN_IF_ERROR(CheckText(path, field, true));
  if (path.front() == '/') return Invalid(field, "must be relative to the output root");
  if (path.find('\0') != std::string::npos) return Invalid(field, "contains a NUL byte");
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t end = std::min(path.find('/', start), path.size());
    const std::string_view component(path.data() + start, end - start);
    if (component.empty() || component == "..")
      return Invalid(field, "must not contain empty or '..' components");
    start = end + 1;
  }
  return OkStatus();
}

}  // namespace

bool IsValidNodeId(std::string_view id) {
  if (id.empty() || id.size() > 64) return false;
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

Status CheckHelloVersion(const Hello& hello, std::uint32_t server_version) {
  if (hello.protocol_version() != server_version) {
    return MakeError(swimcap::ErrorCode::kProtocol, "node speaks protocol {}, server speaks {}",
                     hello.protocol_version(), server_version);
  }
  return OkStatus();
}

HelloReply MakeHelloReply(const Hello& hello, const NodeConfig& config) {
  HelloReply reply;
  reply.set_protocol_version(kProtocolVersion);
  // The version goes first: a newer node's Hello may legitimately fail our field rules.
  if (auto version = CheckHelloVersion(hello); !version) {
    reply.set_accepted(false);
    reply.mutable_error()->set_code(ERROR_CODE_VERSION_MISMATCH);
    reply.mutable_error()->set_message(version.error().message);
    return reply;
  }
  if (auto valid = ValidateHello(hello); !valid) {
    reply.set_accepted(false);
    *reply.mutable_error() = ToProtoError(valid.error());
    return reply;
  }
  reply.set_accepted(true);
  *reply.mutable_config() = config;
  return reply;
}

ErrorCode ToProtoErrorCode(swimcap::ErrorCode code) {
  using C = swimcap::ErrorCode;
  switch (code) {
    case C::kInvalidArgument: return ERROR_CODE_INVALID_ARGUMENT;
    case C::kNotFound: return ERROR_CODE_NOT_FOUND;
    case C::kAlreadyExists: return ERROR_CODE_ALREADY_EXISTS;
    case C::kIo: return ERROR_CODE_IO;
    case C::kNoSpace: return ERROR_CODE_NO_SPACE;
    case C::kProtocol: return ERROR_CODE_PROTOCOL;
    case C::kAuthentication: return ERROR_CODE_AUTHENTICATION;
    case C::kState: return ERROR_CODE_STATE;
    case C::kTimeout: return ERROR_CODE_TIMEOUT;
    case C::kUnavailable: return ERROR_CODE_UNAVAILABLE;
    case C::kResourceExhausted: return ERROR_CODE_RESOURCE_EXHAUSTED;
    case C::kUnsupported: return ERROR_CODE_UNSUPPORTED;
    case C::kInternal: return ERROR_CODE_INTERNAL;
  }
  return ERROR_CODE_INTERNAL;
}

swimcap::ErrorCode FromProtoErrorCode(ErrorCode code) {
  using C = swimcap::ErrorCode;
  switch (code) {
    case ERROR_CODE_INVALID_ARGUMENT: return C::kInvalidArgument;
    case ERROR_CODE_NOT_FOUND: return C::kNotFound;
    case ERROR_CODE_ALREADY_EXISTS: return C::kAlreadyExists;
    case ERROR_CODE_IO: return C::kIo;
    case ERROR_CODE_NO_SPACE: return C::kNoSpace;
    case ERROR_CODE_PROTOCOL: return C::kProtocol;
    case ERROR_CODE_AUTHENTICATION: return C::kAuthentication;
    case ERROR_CODE_STATE: return C::kState;
    case ERROR_CODE_TIMEOUT: return C::kTimeout;
    case ERROR_CODE_UNAVAILABLE: return C::kUnavailable;
    case ERROR_CODE_RESOURCE_EXHAUSTED: return C::kResourceExhausted;
    case ERROR_CODE_UNSUPPORTED: return C::kUnsupported;
    case ERROR_CODE_INTERNAL: return C::kInternal;
    case ERROR_CODE_VERSION_MISMATCH: return C::kProtocol;
    default: return C::kProtocol;
  }
}

proto::Error ToProtoError(const swimcap::Error& error) {
  proto::Error out;
  out.set_code(ToProtoErrorCode(error.code));
  out.set_message(error.message.empty() ? std::string(ErrorCodeName(error.code))
                                        : error.message.substr(0, kMaxTextBytes));
  return out;
}

swimcap::Error FromProtoError(const proto::Error& error) {
  return swimcap::Error{FromProtoErrorCode(error.code()), error.message()};
}

const char* EnvelopeMessageName(const Envelope& envelope) {
  switch (envelope.message_case()) {
    case Envelope::kHello: return "hello";
    case Envelope::kHelloReply: return "hello_reply";
    case Envelope::kError: return "error";
    case Envelope::kStatusReport: return "status_report";
    case Envelope::kTakeCommand: return "take_command";
    case Envelope::kTakeAck: return "take_ack";
    case Envelope::kPreviewRequest: return "preview_request";
    case Envelope::kPreviewReply: return "preview_reply";
    case Envelope::kClockSyncRequest: return "clock_sync_request";
    case Envelope::kClockSyncReply: return "clock_sync_reply";
    case Envelope::kTrigger: return "trigger";
    case Envelope::kHelloChallenge: return "hello_challenge";
    case Envelope::MESSAGE_NOT_SET: return "empty";
  }
  return "unknown";
}

Status ValidateError(const proto::Error& error, std::string_view field) {
  if (error.code() == ERROR_CODE_UNSPECIFIED || !ErrorCode_IsValid(error.code()))
    return Invalid(Sub(field, "code"), fmt::format("unknown error code {}", error.code()));
  return CheckText(error.message(), Sub(field, "message"), true);
}

Status ValidateVideoFormat(const VideoFormat& format, std::string_view field) {
  if (format.pixel_format() == PIXEL_FORMAT_UNSPECIFIED || !PixelFormat_IsValid(format.pixel_format()))
    return Invalid(Sub(field, "pixel_format"),
                   fmt::format("unknown pixel format {}", format.pixel_format()));
  if (format.width() == 0 || format.width() > kMaxImageDimension)
    return Invalid(Sub(field, "width"), fmt::format("{} is not in 1..{}", format.width(),
                                                    kMaxImageDimension));
  if (format.height() == 0 || format.height() > kMaxImageDimension)
    return Invalid(Sub(field, "height"), fmt::format("{} is not in 1..{}", format.height(),
                                                     kMaxImageDimension));
  if (format.rate_num() == 0) return Invalid(Sub(field, "rate_num"), "frame rate must be > 0");
  if (format.rate_den() == 0) return Invalid(Sub(field, "rate_den"), "must be > 0");
  if (format.field_order() == FIELD_ORDER_UNSPECIFIED || !FieldOrder_IsValid(format.field_order()))
    return Invalid(Sub(field, "field_order"),
                   fmt::format("unknown field order {}", format.field_order()));
  return OkStatus();
}

Status ValidateDevice(const Device& device, std::string_view field) {
  SWIMCAP_RETURN_IF_ERROR(CheckText(device.backend(), Sub(field, "backend"), true));
  SWIMCAP_RETURN_IF_ERROR(CheckText(device.id(), Sub(field, "id"), true));
  SWIMCAP_RETURN_IF_ERROR(CheckText(device.model(), Sub(field, "model"), false));
  SWIMCAP_RETURN_IF_ERROR(CheckText(device.vendor(), Sub(field, "vendor"), false));
  SWIMCAP_RETURN_IF_ERROR(CheckText(device.serial(), Sub(field, "serial"), false));
  for (int i = 0; i < device.formats_size(); ++i)
    SWIMCAP_RETURN_IF_ERROR(ValidateVideoFormat(device.formats(i), Indexed(field, "formats", i)));
  return OkStatus();
}

Status ValidateHelloChallenge(const HelloChallenge& challenge) {
  if (challenge.nonce().size() < 16 || challenge.nonce().size() > 64) {
    return Invalid("HelloChallenge.nonce", "must be 16..64 bytes");
  }
  if (challenge.key_id() == 0) return Invalid("HelloChallenge.key_id", "required (> 0)");
  return OkStatus();
}

Status ValidateHello(const Hello& hello) {
  if (hello.protocol_version() == 0) return Invalid("Hello.protocol_version", "required (> 0)");
  if (!hello.auth_mac().empty() && hello.auth_mac().size() != 32) {
    return Invalid("Hello.auth_mac", "must be empty or 32 bytes (HMAC-SHA256)");
  }
  SWIMCAP_RETURN_IF_ERROR(CheckId(hello.node_id(), "Hello.node_id"));
  SWIMCAP_RETURN_IF_ERROR(CheckText(hello.hostname(), "Hello.hostname", false));
  SWIMCAP_RETURN_IF_ERROR(CheckText(hello.software_version(), "Hello.software_version", false));
  std::set<std::string> ids;
  for (int i = 0; i < hello.devices_size(); ++i) {
    const std::string field = Indexed("Hello", "devices", i);
    SWIMCAP_RETURN_IF_ERROR(ValidateDevice(hello.devices(i), field));
    if (!ids.insert(hello.devices(i).id()).second)
      return Invalid(Sub(field, "id"), fmt::format("duplicate device id '{}'", hello.devices(i).id()));
  }
  return OkStatus();
}

Status ValidateNodeConfig(const NodeConfig& config, std::string_view field) {
  SWIMCAP_RETURN_IF_ERROR(CheckText(config.session_name(), Sub(field, "session_name"), true));
  SWIMCAP_RETURN_IF_ERROR(CheckText(config.output_root(), Sub(field, "output_root"), true));
  if (config.output_root().front() != '/')
    return Invalid(Sub(field, "output_root"), "must be an absolute path");
  return CheckText(config.take_naming(), Sub(field, "take_naming"), false);
}

Status ValidateHelloReply(const HelloReply& reply) {
  if (reply.protocol_version() == 0)
    return Invalid("HelloReply.protocol_version", "required (> 0)");
  if (reply.accepted()) {
    if (!reply.has_config()) return Invalid("HelloReply.config", "required when accepted");
    if (reply.has_error()) return Invalid("HelloReply.error", "must be absent when accepted");
    return ValidateNodeConfig(reply.config(), "HelloReply.config");
  }
  if (!reply.has_error()) return Invalid("HelloReply.error", "required when not accepted");
  return ValidateError(reply.error(), "HelloReply.error");
}

static Status ValidateCameraStatuses(const google::protobuf::RepeatedPtrField<CameraStatus>& cameras,
                              std::string_view message) {
  std::set<std::string> ids;
  for (int i = 0; i < cameras.size(); ++i) {
    const CameraStatus& camera = cameras.Get(i);
    const std::string field = Indexed(message, "cameras", i);
    SWIMCAP_RETURN_IF_ERROR(CheckText(camera.camera_id(), Sub(field, "camera_id"), true));
    if (!ids.insert(camera.camera_id()).second)
      return Invalid(Sub(field, "camera_id"),
                     fmt::format("duplicate camera id '{}'", camera.camera_id()));
    if (!std::isfinite(camera.fps()) || camera.fps() < 0)
      return Invalid(Sub(field, "fps"), fmt::format("{} is not a finite rate >= 0", camera.fps()));
    if (camera.queue_capacity() != 0 && camera.queue_depth() > camera.queue_capacity())
      return Invalid(Sub(field, "queue_depth"),
                     fmt::format("{} exceeds queue_capacity {}", camera.queue_depth(),
                                 camera.queue_capacity()));
    SWIMCAP_RETURN_IF_ERROR(CheckText(camera.last_error(), Sub(field, "last_error"), false));
  }
  return OkStatus();
}

Status ValidateStatusReport(const StatusReport& report) {
  SWIMCAP_RETURN_IF_ERROR(CheckId(report.node_id(), "StatusReport.node_id"));
  if (report.state() == NODE_STATE_UNSPECIFIED || !NodeState_IsValid(report.state()))
    return Invalid("StatusReport.state", fmt::format("unknown node state {}", report.state()));
  if (report.clock_uncertainty_ns() < 0)
    return Invalid("StatusReport.clock_uncertainty_ns", "must be >= 0");
  if (!report.take_id().empty())
    SWIMCAP_RETURN_IF_ERROR(CheckId(report.take_id(), "StatusReport.take_id"));
  return ValidateCameraStatuses(report.cameras(), "StatusReport");
}

Status ValidateTakeCommand(const TakeCommand& command) {
  if (command.command_id() == 0) return Invalid("TakeCommand.command_id", "required (> 0)");
  if (command.action() == TakeCommand::ACTION_UNSPECIFIED ||
      !TakeCommand::Action_IsValid(command.action()))
    return Invalid("TakeCommand.action", fmt::format("unknown action {}", command.action()));
  SWIMCAP_RETURN_IF_ERROR(CheckId(command.take_id(), "TakeCommand.take_id"));
  const std::string action = TakeCommand::Action_Name(command.action());
  switch (command.action()) {
    case TakeCommand::ACTION_ARM:
      SWIMCAP_RETURN_IF_ERROR(CheckText(command.take_name(), "TakeCommand.take_name", true));
      SWIMCAP_RETURN_IF_ERROR(CheckRelativePath(command.output_dir(), "TakeCommand.output_dir"));
      if (command.has_session_time_ns())
        return Invalid("TakeCommand.session_time_ns", "not allowed for ACTION_ARM");
      break;
    case TakeCommand::ACTION_START:
    case TakeCommand::ACTION_STOP:
      if (!command.has_session_time_ns())
        return Invalid("TakeCommand.session_time_ns", fmt::format("required for {}", action));
      if (command.session_time_ns() < 0)
        return Invalid("TakeCommand.session_time_ns", "must be >= 0 (session time)");
      break;
    default:  // ABORT: take id only
      break;
  }
  return OkStatus();
}

Status ValidateTakeAck(const TakeAck& ack) {
  if (ack.command_id() == 0) return Invalid("TakeAck.command_id", "required (> 0)");
  SWIMCAP_RETURN_IF_ERROR(CheckId(ack.node_id(), "TakeAck.node_id"));
  if (ack.ok() && ack.has_error()) return Invalid("TakeAck.error", "must be absent when ok");
  if (!ack.ok()) {
    if (!ack.has_error()) return Invalid("TakeAck.error", "required when not ok");
    SWIMCAP_RETURN_IF_ERROR(ValidateError(ack.error(), "TakeAck.error"));
  }
  if (ack.has_first_kept_frame_ns() && ack.has_last_kept_frame_ns() &&
      ack.last_kept_frame_ns() < ack.first_kept_frame_ns())
    return Invalid("TakeAck.last_kept_frame_ns", "earlier than first_kept_frame_ns");
  return ValidateCameraStatuses(ack.cameras(), "TakeAck");
}

Status ValidatePreviewRequest(const PreviewRequest& request) {
  SWIMCAP_RETURN_IF_ERROR(CheckText(request.camera_id(), "PreviewRequest.camera_id", true));
  if (request.max_width() > kMaxImageDimension)
    return Invalid("PreviewRequest.max_width",
                   fmt::format("{} is more than {}", request.max_width(), kMaxImageDimension));
  return OkStatus();
}

Status ValidatePreviewReply(const PreviewReply& reply) {
  SWIMCAP_RETURN_IF_ERROR(CheckText(reply.camera_id(), "PreviewReply.camera_id", true));
  if (reply.has_error()) {
    if (!reply.jpeg().empty()) return Invalid("PreviewReply.jpeg", "must be empty with an error");
    return ValidateError(reply.error(), "PreviewReply.error");
  }
  const std::string& jpeg = reply.jpeg();
  if (jpeg.size() < 4 || static_cast<unsigned char>(jpeg[0]) != 0xFF ||
      static_cast<unsigned char>(jpeg[1]) != 0xD8)
    return Invalid("PreviewReply.jpeg", "not a JPEG (no FF D8 start-of-image marker)");
  if (reply.width() == 0 || reply.width() > kMaxImageDimension)
    return Invalid("PreviewReply.width", fmt::format("{} is not in 1..{}", reply.width(),
                                                     kMaxImageDimension));
  if (reply.height() == 0 || reply.height() > kMaxImageDimension)
    return Invalid("PreviewReply.height", fmt::format("{} is not in 1..{}", reply.height(),
                                                      kMaxImageDimension));
  return OkStatus();
}

Status ValidateClockSyncRequest(const ClockSyncRequest& request, std::string_view field) {
  if (request.sequence() == 0) return Invalid(Sub(field, "sequence"), "required (> 0)");
  return OkStatus();
}

Status ValidateClockSyncReply(const ClockSyncReply& reply, std::string_view field) {
  if (reply.sequence() == 0) return Invalid(Sub(field, "sequence"), "required (> 0)");
  if (reply.t3_ns() < reply.t2_ns())
    return Invalid(Sub(field, "t3_ns"),
                   fmt::format("server send time {} is before its receive time {}", reply.t3_ns(),
                               reply.t2_ns()));
  return OkStatus();
}

Status ValidateTrigger(const Trigger& trigger, std::string_view field) {
  if (trigger.action() == Trigger::ACTION_UNSPECIFIED || !Trigger::Action_IsValid(trigger.action()))
    return Invalid(Sub(field, "action"), fmt::format("unknown action {}", trigger.action()));
  SWIMCAP_RETURN_IF_ERROR(CheckId(trigger.take_id(), Sub(field, "take_id")));
  if (trigger.session_time_ns() < 0)
    return Invalid(Sub(field, "session_time_ns"), "must be >= 0 (session time)");
  if (trigger.sequence() == 0) return Invalid(Sub(field, "sequence"), "required (> 0)");
  return OkStatus();
}

Status ValidateSignedPayload(const SignedPayload& payload) {
  SWIMCAP_RETURN_IF_ERROR(CheckId(payload.sender_id(), "SignedPayload.sender_id"));
  if (payload.sequence() == 0) return Invalid("SignedPayload.sequence", "required (> 0)");
  switch (payload.body_case()) {
    case SignedPayload::kTrigger:
      return ValidateTrigger(payload.trigger(), "SignedPayload.trigger");
    case SignedPayload::kClockSyncRequest:
      return ValidateClockSyncRequest(payload.clock_sync_request(),
                                      "SignedPayload.clock_sync_request");
    case SignedPayload::kClockSyncReply:
      return ValidateClockSyncReply(payload.clock_sync_reply(), "SignedPayload.clock_sync_reply");
    case SignedPayload::BODY_NOT_SET:
      break;
  }
  return Invalid("SignedPayload.body", "no trigger, clock_sync_request or clock_sync_reply");
}

Status ValidateEnvelope(const Envelope& envelope) {
  switch (envelope.message_case()) {
    case Envelope::kHello: return ValidateHello(envelope.hello());
    case Envelope::kHelloReply: return ValidateHelloReply(envelope.hello_reply());
    case Envelope::kError: return ValidateError(envelope.error());
    case Envelope::kStatusReport: return ValidateStatusReport(envelope.status_report());
    case Envelope::kTakeCommand: return ValidateTakeCommand(envelope.take_command());
    case Envelope::kTakeAck: return ValidateTakeAck(envelope.take_ack());
    case Envelope::kPreviewRequest: return ValidatePreviewRequest(envelope.preview_request());
    case Envelope::kPreviewReply: return ValidatePreviewReply(envelope.preview_reply());
    case Envelope::kClockSyncRequest:
      return ValidateClockSyncRequest(envelope.clock_sync_request());
    case Envelope::kClockSyncReply: return ValidateClockSyncReply(envelope.clock_sync_reply());
    case Envelope::kTrigger: return ValidateTrigger(envelope.trigger());
    case Envelope::kHelloChallenge: return ValidateHelloChallenge(envelope.hello_challenge());
    case Envelope::MESSAGE_NOT_SET: break;
  }
  return Invalid("Envelope.message", "no message set (empty or unknown message type)");
}

}  // namespace swimcap::proto
