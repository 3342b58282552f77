#include "proto/messages.h"

#include <cmath>
#include <limits>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "proto/testing/samples.h"

namespace swimcap::proto {
namespace {

using ::testing::HasSubstr;
using testing::SampleEnvelopes;
using testing::SampleHello;

// The message of a failed Status (fails the test if it did not fail).
std::string ErrorOf(const Status& status) {
  EXPECT_FALSE(status.ok());
  return status.ok() ? std::string() : status.error().message;
}

TEST(ProtocolVersion, MismatchNamesBothVersions) {
  Hello hello = SampleHello();
  EXPECT_TRUE(CheckHelloVersion(hello).ok());
  hello.set_protocol_version(2);
  const Status status = CheckHelloVersion(hello);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.error().code, swimcap::ErrorCode::kProtocol);
  EXPECT_EQ(status.error().message, "node speaks protocol 2, server speaks 1");
  EXPECT_EQ(ErrorOf(CheckHelloVersion(SampleHello(), 3)), "node speaks protocol 1, server speaks 3");
}

TEST(HelloReply, AcceptsValidHelloWithConfig) {
  const HelloReply reply = MakeHelloReply(SampleHello(), testing::SampleNodeConfig());
  EXPECT_TRUE(reply.accepted());
  EXPECT_EQ(reply.config().session_name(), "pool-2026-12-14");
  EXPECT_EQ(reply.protocol_version(), kProtocolVersion);
  EXPECT_FALSE(reply.has_error());
  EXPECT_TRUE(ValidateHelloReply(reply).ok());
}

TEST(HelloReply, RejectsVersionMismatchWithVersionMismatchCode) {
  Hello hello = SampleHello();
  hello.set_protocol_version(2);
  hello.clear_node_id();  // the version is reported even when the rest is unreadable
  const HelloReply reply = MakeHelloReply(hello, testing::SampleNodeConfig());
  EXPECT_FALSE(reply.accepted());
  EXPECT_FALSE(reply.has_config());
  EXPECT_EQ(reply.error().code(), ERROR_CODE_VERSION_MISMATCH);
  EXPECT_EQ(reply.error().message(), "node speaks protocol 2, server speaks 1");
  EXPECT_TRUE(ValidateHelloReply(reply).ok());
}

TEST(HelloReply, RejectsMalformedHelloNamingTheField) {
  Hello hello = SampleHello();
  hello.set_node_id("");
  const HelloReply reply = MakeHelloReply(hello, testing::SampleNodeConfig());
  EXPECT_FALSE(reply.accepted());
  EXPECT_EQ(reply.error().code(), ERROR_CODE_PROTOCOL);
  EXPECT_THAT(reply.error().message(), HasSubstr("Hello.node_id"));
}

TEST(Validate, EverySampleMessageIsValid) {
  for (const Envelope& envelope : SampleEnvelopes()) {
    const Status status = ValidateEnvelope(envelope);
    EXPECT_TRUE(status.ok()) << EnvelopeMessageName(envelope) << ": "
                             << (status.ok() ? "" : status.error().message);
  }
}

TEST(Validate, SamplesCoverEveryEnvelopeMessage) {
  std::set<int> seen;
  for (const Envelope& envelope : SampleEnvelopes()) seen.insert(envelope.message_case());
  EXPECT_EQ(seen.size(), static_cast<std::size_t>(Envelope::GetDescriptor()->oneof_decl(0)->field_count()));
}

TEST(Validate, EmptyEnvelope) {
  EXPECT_THAT(ErrorOf(ValidateEnvelope(Envelope())), HasSubstr("Envelope.message"));
  EXPECT_STREQ(EnvelopeMessageName(Envelope()), "empty");
}

TEST(Validate, HelloFields) {
  Hello hello = SampleHello();
  hello.set_node_id("");
  EXPECT_EQ(ErrorOf(ValidateHello(hello)), "Hello.node_id: required but empty");
  hello.set_node_id("node 1");
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("Hello.node_id: must be 1..64"));
  hello.set_node_id(std::string(65, 'a'));
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("Hello.node_id"));
  hello.set_node_id(std::string(64, 'a'));
  EXPECT_TRUE(ValidateHello(hello).ok());

  hello = SampleHello();
  hello.set_protocol_version(0);
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("Hello.protocol_version"));

  hello = SampleHello();
  hello.mutable_devices(1)->mutable_formats(0)->set_rate_num(0);
  EXPECT_EQ(ErrorOf(ValidateHello(hello)),
            "Hello.devices[1].formats[0].rate_num: frame rate must be > 0");

  hello = SampleHello();
  hello.mutable_devices(0)->mutable_formats(0)->set_rate_den(0);
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("Hello.devices[0].formats[0].rate_den"));

  hello = SampleHello();
  hello.mutable_devices(0)->mutable_formats(0)->set_width(0);
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("formats[0].width"));

  hello = SampleHello();
  hello.mutable_devices(0)->mutable_formats(0)->set_height(70000);
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("formats[0].height"));

  hello = SampleHello();
  hello.mutable_devices(0)->mutable_formats(0)->set_pixel_format(static_cast<PixelFormat>(99));
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("pixel_format: unknown pixel format 99"));

  hello = SampleHello();
  hello.mutable_devices(0)->mutable_formats(0)->set_field_order(FIELD_ORDER_UNSPECIFIED);
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("field_order"));

  hello = SampleHello();
  hello.mutable_devices(1)->set_id(hello.devices(0).id());
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("Hello.devices[1].id: duplicate device id"));

  hello = SampleHello();
  hello.mutable_devices(0)->set_backend("");
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("Hello.devices[0].backend"));

  hello = SampleHello();
  hello.set_hostname(std::string(5000, 'h'));
  EXPECT_THAT(ErrorOf(ValidateHello(hello)), HasSubstr("Hello.hostname: 5000 bytes"));
}

TEST(Validate, HelloReplyConsistency) {
  HelloReply reply;
  reply.set_protocol_version(1);
  reply.set_accepted(true);
  EXPECT_THAT(ErrorOf(ValidateHelloReply(reply)), HasSubstr("HelloReply.config: required"));
  *reply.mutable_config() = testing::SampleNodeConfig();
  reply.mutable_config()->set_output_root("takes");
  EXPECT_THAT(ErrorOf(ValidateHelloReply(reply)),
              HasSubstr("HelloReply.config.output_root: must be an absolute path"));
  reply.set_accepted(false);
  EXPECT_THAT(ErrorOf(ValidateHelloReply(reply)), HasSubstr("HelloReply.error: required"));
  reply.mutable_error()->set_code(ERROR_CODE_UNSPECIFIED);
  reply.mutable_error()->set_message("x");
  EXPECT_THAT(ErrorOf(ValidateHelloReply(reply)), HasSubstr("HelloReply.error.code"));
  reply.mutable_error()->set_code(ERROR_CODE_PROTOCOL);
  reply.mutable_error()->set_message("");
  EXPECT_THAT(ErrorOf(ValidateHelloReply(reply)), HasSubstr("HelloReply.error.message"));
}

TEST(Validate, StatusReportFields) {
  StatusReport report = testing::SampleStatusReport();
  report.mutable_cameras(0)->set_fps(std::numeric_limits<double>::quiet_NaN());
  EXPECT_THAT(ErrorOf(ValidateStatusReport(report)), HasSubstr("StatusReport.cameras[0].fps"));
  report.mutable_cameras(0)->set_fps(-1);
  EXPECT_THAT(ErrorOf(ValidateStatusReport(report)), HasSubstr("StatusReport.cameras[0].fps"));
  report = testing::SampleStatusReport();
  report.mutable_cameras(0)->set_queue_depth(65);
  EXPECT_THAT(ErrorOf(ValidateStatusReport(report)),
              HasSubstr("queue_depth: 65 exceeds queue_capacity 64"));
  report = testing::SampleStatusReport();
  report.set_state(NODE_STATE_UNSPECIFIED);
  EXPECT_THAT(ErrorOf(ValidateStatusReport(report)), HasSubstr("StatusReport.state"));
  report = testing::SampleStatusReport();
  report.set_clock_uncertainty_ns(-1);
  EXPECT_THAT(ErrorOf(ValidateStatusReport(report)), HasSubstr("clock_uncertainty_ns"));
  report = testing::SampleStatusReport();
  *report.add_cameras() = report.cameras(0);
  EXPECT_THAT(ErrorOf(ValidateStatusReport(report)), HasSubstr("cameras[1].camera_id: duplicate"));
}

TEST(Validate, TakeCommandActions) {
  using testing::SampleTakeCommand;
  TakeCommand start = SampleTakeCommand(TakeCommand::ACTION_START);
  start.clear_session_time_ns();
  EXPECT_EQ(ErrorOf(ValidateTakeCommand(start)),
            "TakeCommand.session_time_ns: required for ACTION_START");
  TakeCommand stop = SampleTakeCommand(TakeCommand::ACTION_STOP);
  stop.clear_session_time_ns();
  EXPECT_EQ(ErrorOf(ValidateTakeCommand(stop)), "TakeCommand.session_time_ns: required for ACTION_STOP");
  stop.set_session_time_ns(-5);
  EXPECT_THAT(ErrorOf(ValidateTakeCommand(stop)), HasSubstr("must be >= 0"));
  // Time zero is a real session time (explicit presence), not "missing".
  stop.set_session_time_ns(0);
  EXPECT_TRUE(ValidateTakeCommand(stop).ok());

  TakeCommand arm = SampleTakeCommand(TakeCommand::ACTION_ARM);
  for (const char* bad : {"../etc", "/srv/takes", "a//b", "a/../b", "a/", ""}) {
    arm.set_output_dir(bad);
    EXPECT_THAT(ErrorOf(ValidateTakeCommand(arm)), HasSubstr("TakeCommand.output_dir")) << bad;
  }
  arm.set_output_dir("session/take-1");
  EXPECT_TRUE(ValidateTakeCommand(arm).ok());
  arm.set_take_name("");
  EXPECT_THAT(ErrorOf(ValidateTakeCommand(arm)), HasSubstr("TakeCommand.take_name"));
  arm = SampleTakeCommand(TakeCommand::ACTION_ARM);
  arm.set_session_time_ns(1);
  EXPECT_THAT(ErrorOf(ValidateTakeCommand(arm)), HasSubstr("not allowed for ACTION_ARM"));

  TakeCommand abort = SampleTakeCommand(TakeCommand::ACTION_ABORT);
  EXPECT_TRUE(ValidateTakeCommand(abort).ok());
  abort.set_take_id("");
  EXPECT_THAT(ErrorOf(ValidateTakeCommand(abort)), HasSubstr("TakeCommand.take_id"));
  abort = SampleTakeCommand(TakeCommand::ACTION_ABORT);
  abort.set_command_id(0);
  EXPECT_THAT(ErrorOf(ValidateTakeCommand(abort)), HasSubstr("TakeCommand.command_id"));
  abort.set_command_id(1);
  abort.set_action(static_cast<TakeCommand::Action>(17));
  EXPECT_THAT(ErrorOf(ValidateTakeCommand(abort)), HasSubstr("unknown action 17"));
}

TEST(Validate, TakeAck) {
  TakeAck ack = testing::SampleTakeAck();
  ack.set_ok(false);
  EXPECT_THAT(ErrorOf(ValidateTakeAck(ack)), HasSubstr("TakeAck.error: required when not ok"));
  ack.mutable_error()->set_code(ERROR_CODE_NO_SPACE);
  ack.mutable_error()->set_message("12 MiB free on /srv/swimcap, 2 GiB needed");
  EXPECT_TRUE(ValidateTakeAck(ack).ok());
  ack.set_ok(true);
  EXPECT_THAT(ErrorOf(ValidateTakeAck(ack)), HasSubstr("must be absent when ok"));
  ack = testing::SampleTakeAck();
  ack.set_last_kept_frame_ns(ack.first_kept_frame_ns() - 1);
  EXPECT_THAT(ErrorOf(ValidateTakeAck(ack)), HasSubstr("earlier than first_kept_frame_ns"));
  // Per-camera counts of the take (STOP ack): the same rules as StatusReport.cameras.
  ack = testing::SampleTakeAck();
  auto* cam = ack.add_cameras();
  cam->set_camera_id("cam0");
  cam->set_frames_written(100);
  EXPECT_TRUE(ValidateTakeAck(ack).ok());
  ack.add_cameras()->set_camera_id("cam0");
  EXPECT_THAT(ErrorOf(ValidateTakeAck(ack)), HasSubstr("TakeAck.cameras[1].camera_id: duplicate camera id 'cam0'"));
  ack.mutable_cameras(1)->set_camera_id("cam1");
  ack.mutable_cameras(1)->set_fps(-1);
  EXPECT_THAT(ErrorOf(ValidateTakeAck(ack)), HasSubstr("TakeAck.cameras[1].fps"));
  ack.mutable_cameras(1)->set_fps(25);
  ack.mutable_cameras(1)->clear_camera_id();
  EXPECT_THAT(ErrorOf(ValidateTakeAck(ack)), HasSubstr("TakeAck.cameras[1].camera_id"));
}

TEST(Validate, Previews) {
  PreviewRequest request;
  EXPECT_THAT(ErrorOf(ValidatePreviewRequest(request)), HasSubstr("PreviewRequest.camera_id"));
  PreviewReply reply = testing::SamplePreviewReply();
  reply.set_jpeg("PNG....");
  EXPECT_THAT(ErrorOf(ValidatePreviewReply(reply)), HasSubstr("PreviewReply.jpeg: not a JPEG"));
  reply.clear_jpeg();
  reply.mutable_error()->set_code(ERROR_CODE_UNAVAILABLE);
  reply.mutable_error()->set_message("camera not streaming");
  EXPECT_TRUE(ValidatePreviewReply(reply).ok());
  reply = testing::SamplePreviewReply();
  reply.set_width(0);
  EXPECT_THAT(ErrorOf(ValidatePreviewReply(reply)), HasSubstr("PreviewReply.width"));
}

TEST(Validate, ClockSyncAndTrigger) {
  ClockSyncReply reply;
  reply.set_sequence(1);
  reply.set_t2_ns(100);
  reply.set_t3_ns(99);
  EXPECT_THAT(ErrorOf(ValidateClockSyncReply(reply)), HasSubstr("ClockSyncReply.t3_ns"));
  reply.set_sequence(0);
  reply.set_t3_ns(100);
  EXPECT_THAT(ErrorOf(ValidateClockSyncReply(reply)), HasSubstr("ClockSyncReply.sequence"));
  EXPECT_THAT(ErrorOf(ValidateClockSyncRequest(ClockSyncRequest())),
              HasSubstr("ClockSyncRequest.sequence"));

  Trigger trigger = testing::SampleTrigger();
  trigger.set_sequence(0);
  EXPECT_THAT(ErrorOf(ValidateTrigger(trigger)), HasSubstr("Trigger.sequence"));
  trigger = testing::SampleTrigger();
  trigger.set_action(Trigger::ACTION_UNSPECIFIED);
  EXPECT_THAT(ErrorOf(ValidateTrigger(trigger)), HasSubstr("Trigger.action"));
  trigger = testing::SampleTrigger();
  trigger.set_take_id("take/../x");
  EXPECT_THAT(ErrorOf(ValidateTrigger(trigger)), HasSubstr("Trigger.take_id"));
}

TEST(Validate, SignedPayload) {
  SignedPayload payload;
  payload.set_sender_id("server");
  payload.set_sequence(1);
  EXPECT_THAT(ErrorOf(ValidateSignedPayload(payload)), HasSubstr("SignedPayload.body"));
  *payload.mutable_trigger() = testing::SampleTrigger();
  EXPECT_TRUE(ValidateSignedPayload(payload).ok());
  payload.mutable_trigger()->set_take_id("");
  EXPECT_THAT(ErrorOf(ValidateSignedPayload(payload)), HasSubstr("SignedPayload.trigger.take_id"));
  payload.mutable_trigger()->set_take_id("t1");
  payload.set_sequence(0);
  EXPECT_THAT(ErrorOf(ValidateSignedPayload(payload)), HasSubstr("SignedPayload.sequence"));
  payload.set_sequence(1);
  payload.set_sender_id("");
  EXPECT_THAT(ErrorOf(ValidateSignedPayload(payload)), HasSubstr("SignedPayload.sender_id"));
}

TEST(ErrorCodes, WireValuesAreStable) {
  // docs/protocol.md promises these numbers; renumbering breaks older peers.
  EXPECT_EQ(ERROR_CODE_INVALID_ARGUMENT, 1);
  EXPECT_EQ(ERROR_CODE_PROTOCOL, 6);
  EXPECT_EQ(ERROR_CODE_AUTHENTICATION, 7);
  EXPECT_EQ(ERROR_CODE_STATE, 8);
  EXPECT_EQ(ERROR_CODE_INTERNAL, 13);
  EXPECT_EQ(ERROR_CODE_VERSION_MISMATCH, 14);
  EXPECT_EQ(ErrorCode_descriptor()->value_count(), 15);
}

TEST(ErrorCodes, RoundTripEveryCommonCode) {
  for (int i = 0; i <= static_cast<int>(swimcap::ErrorCode::kInternal); ++i) {
    const auto code = static_cast<swimcap::ErrorCode>(i);
    const ErrorCode wire = ToProtoErrorCode(code);
    EXPECT_NE(wire, ERROR_CODE_UNSPECIFIED);
    EXPECT_EQ(FromProtoErrorCode(wire), code) << ErrorCodeName(code);
  }
  EXPECT_EQ(FromProtoErrorCode(static_cast<ErrorCode>(1234)), swimcap::ErrorCode::kProtocol);
  const proto::Error wire = ToProtoError(swimcap::Error{swimcap::ErrorCode::kNoSpace, "disk full"});
  EXPECT_TRUE(ValidateError(wire).ok());
  const swimcap::Error back = FromProtoError(wire);
  EXPECT_EQ(back.code, swimcap::ErrorCode::kNoSpace);
  EXPECT_EQ(back.message, "disk full");
  // An empty message still gives a valid wire Error.
  EXPECT_TRUE(ValidateError(ToProtoError(swimcap::Error{swimcap::ErrorCode::kIo, ""})).ok());
}

TEST(NodeId, Charset) {
  EXPECT_TRUE(IsValidNodeId("pool-node_1.local"));
  EXPECT_FALSE(IsValidNodeId(""));
  EXPECT_FALSE(IsValidNodeId("a/b"));
  EXPECT_FALSE(IsValidNodeId(std::string("a\0b", 3)));
  EXPECT_FALSE(IsValidNodeId("ü"));
}

}  // namespace
}  // namespace swimcap::proto
