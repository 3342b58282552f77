// Protocol version and message validation.
//
// Parsing a protobuf only proves the bytes are well-formed; these validators check what
// the protocol requires (required fields, ranges, action-specific fields) and return an
// Error naming the field, e.g. "Hello.devices[1].formats[0].rate_num: must be > 0".
// Daemons validate every message they receive before acting on it; the envelope fuzz
// target runs all of them.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "common/result.h"
#include "proto/swimcap.pb.h"

namespace swimcap::proto {

/// Version of the protocol this build speaks (Hello.protocol_version). Bumped on any
/// change a peer of the previous version would misread; see docs/protocol.md.
inline constexpr std::uint32_t kProtocolVersion = 1;

/// Server side: checks a Hello's version against ours. Mismatch is kProtocol with
/// "node speaks protocol 2, server speaks 1".
Status CheckHelloVersion(const Hello& hello, std::uint32_t server_version = kProtocolVersion);

/// Server side: the HelloReply for a Hello: validates it (fields, version) and either
/// accepts with `config` or rejects with the error (VERSION_MISMATCH for a version
/// mismatch, INVALID_ARGUMENT for a malformed Hello).
HelloReply MakeHelloReply(const Hello& hello, const NodeConfig& config);

/// Node ids and sender ids: 1..64 characters of [A-Za-z0-9._-].
bool IsValidNodeId(std::string_view id);

/// Conversions between the common error model and the wire enum.
ErrorCode ToProtoErrorCode(swimcap::ErrorCode code);
/// UNSPECIFIED and unknown values map to kProtocol; VERSION_MISMATCH to kProtocol.
swimcap::ErrorCode FromProtoErrorCode(ErrorCode code);
/// The wire Error for a swimcap::Error, and back.
proto::Error ToProtoError(const swimcap::Error& error);
swimcap::Error FromProtoError(const proto::Error& error);

/// Name of the Envelope's message ("hello", "take_command", ...; "empty" if unset).
const char* EnvelopeMessageName(const Envelope& envelope);

Status ValidateError(const proto::Error& error, std::string_view field = "Error");
Status ValidateVideoFormat(const VideoFormat& format, std::string_view field);
Status ValidateDevice(const Device& device, std::string_view field);
Status ValidateHelloChallenge(const HelloChallenge& challenge);
Status ValidateHello(const Hello& hello);
Status ValidateNodeConfig(const NodeConfig& config, std::string_view field = "NodeConfig");
Status ValidateHelloReply(const HelloReply& reply);
Status ValidateStatusReport(const StatusReport& report);
Status ValidateTakeCommand(const TakeCommand& command);
Status ValidateTakeAck(const TakeAck& ack);
Status ValidatePreviewRequest(const PreviewRequest& request);
Status ValidatePreviewReply(const PreviewReply& reply);
Status ValidateClockSyncRequest(const ClockSyncRequest& request,
                                std::string_view field = "ClockSyncRequest");
Status ValidateClockSyncReply(const ClockSyncReply& reply,
                              std::string_view field = "ClockSyncReply");
Status ValidateTrigger(const Trigger& trigger, std::string_view field = "Trigger");
/// Sender id, sequence > 0, exactly one body, and the body's own rules.
Status ValidateSignedPayload(const SignedPayload& payload);
/// An Envelope with no message set is an error; otherwise the message's validator.
Status ValidateEnvelope(const Envelope& envelope);

}  // namespace swimcap::proto
