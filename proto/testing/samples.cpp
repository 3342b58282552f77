#include "proto/testing/samples.h"

#include "proto/messages.h"

namespace swimcap::proto::testing {

Hello SampleHello() {
  Hello hello;
  hello.set_protocol_version(kProtocolVersion);
  hello.set_node_id("pool-node-1");
  hello.set_hostname("laptop-1.local");
  hello.set_software_version("0.1.0");
  Device* dv = hello.add_devices();
  dv->set_backend("dv1394");
  dv->set_id("guid-0x0800460104a1b2c3");
  dv->set_model("ADVC-110");
  dv->set_vendor("Canopus");
  dv->set_serial("A1B2C3");
  VideoFormat* pal = dv->add_formats();
  pal->set_pixel_format(PIXEL_FORMAT_DV);
  pal->set_width(720);
  pal->set_height(576);
  pal->set_rate_num(25);
  pal->set_rate_den(1);
  pal->set_field_order(FIELD_ORDER_BOTTOM_FIRST);
  Device* gige = hello.add_devices();
  gige->set_backend("aravis");
  gige->set_id("Aravis-Fake-GV01");
  VideoFormat* mono = gige->add_formats();
  mono->set_pixel_format(PIXEL_FORMAT_MONO8);
  mono->set_width(512);
  mono->set_height(512);
  mono->set_rate_num(50);
  mono->set_rate_den(1);
  mono->set_field_order(FIELD_ORDER_PROGRESSIVE);
  return hello;
}

NodeConfig SampleNodeConfig() {
  NodeConfig config;
  config.set_session_name("pool-2026-12-14");
  config.set_output_root("/srv/swimcap/takes");
  config.set_take_naming("{session}/{take_id}_{name}");
  return config;
}

StatusReport SampleStatusReport() {
  StatusReport report;
  report.set_node_id("pool-node-1");
  report.set_state(NODE_STATE_RECORDING);
  report.set_disk_free_bytes(std::uint64_t{250} << 30);
  report.set_clock_synced(true);
  report.set_clock_offset_ns(-1'234'567);
  report.set_clock_uncertainty_ns(85'000);
  report.set_take_id("take-0007");
  CameraStatus* camera = report.add_cameras();
  camera->set_camera_id("guid-0x0800460104a1b2c3");
  camera->set_fps(25.0);
  camera->set_frames_captured(1500);
  camera->set_frames_written(1498);
  camera->mutable_drops()->set_queue_overflow(2);
  camera->set_queue_depth(3);
  camera->set_queue_capacity(64);
  return report;
}

TakeCommand SampleTakeCommand(TakeCommand::Action action) {
  TakeCommand command;
  command.set_command_id(41 + static_cast<int>(action));
  command.set_action(action);
  command.set_take_id("take-0007");
  if (action == TakeCommand::ACTION_ARM) {
    command.set_take_name("front crawl, swimmer 3");
    command.set_output_dir("pool-2026-12-14/take-0007");
  }
  if (action == TakeCommand::ACTION_START) command.set_session_time_ns(5'000'250'000'000);
  if (action == TakeCommand::ACTION_STOP) command.set_session_time_ns(5'030'000'000'000);
  return command;
}

TakeAck SampleTakeAck() {
  TakeAck ack;
  ack.set_command_id(44);
  ack.set_node_id("pool-node-1");
  ack.set_ok(true);
  ack.set_first_kept_frame_ns(5'000'250'012'000);
  ack.set_last_kept_frame_ns(5'029'990'012'000);
  return ack;
}

PreviewReply SamplePreviewReply() {
  PreviewReply reply;
  reply.set_request_id(9);
  reply.set_camera_id("Aravis-Fake-GV01");
  // The smallest structure a JPEG decoder looks at: SOI, APP0 marker, EOI.
  static constexpr char kJpeg[] =
      "\xFF\xD8\xFF\xE0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00\xFF\xD9";
  reply.set_jpeg(std::string(kJpeg, sizeof kJpeg - 1));
  reply.set_capture_time_ns(5'000'100'000'000);
  reply.set_width(320);
  reply.set_height(320);
  return reply;
}

Trigger SampleTrigger() {
  Trigger trigger;
  trigger.set_action(Trigger::ACTION_START);
  trigger.set_take_id("take-0007");
  trigger.set_session_time_ns(5'000'250'000'000);
  trigger.set_sequence(43);
  return trigger;
}

std::vector<Envelope> SampleEnvelopes() {
  std::vector<Envelope> out;
  auto add = [&out]() -> Envelope& { return out.emplace_back(); };
  *add().mutable_hello() = SampleHello();
  {
    HelloReply reply;
    reply.set_accepted(true);
    reply.set_protocol_version(kProtocolVersion);
    *reply.mutable_config() = SampleNodeConfig();
    *add().mutable_hello_reply() = reply;
  }
  {
    Envelope& e = add();
    e.mutable_error()->set_code(ERROR_CODE_STATE);
    e.mutable_error()->set_message("START refused: take take-0007 is not armed");
  }
  *add().mutable_status_report() = SampleStatusReport();
  for (auto action : {TakeCommand::ACTION_ARM, TakeCommand::ACTION_START, TakeCommand::ACTION_STOP,
                      TakeCommand::ACTION_ABORT})
    *add().mutable_take_command() = SampleTakeCommand(action);
  *add().mutable_take_ack() = SampleTakeAck();
  {
    Envelope& e = add();
    e.mutable_preview_request()->set_request_id(9);
    e.mutable_preview_request()->set_camera_id("Aravis-Fake-GV01");
    e.mutable_preview_request()->set_max_width(320);
  }
  *add().mutable_preview_reply() = SamplePreviewReply();
  {
    Envelope& e = add();
    e.mutable_clock_sync_request()->set_sequence(3);
    e.mutable_clock_sync_request()->set_t1_ns(1'000'000'000);
  }
  {
    Envelope& e = add();
    ClockSyncReply* reply = e.mutable_clock_sync_reply();
    reply->set_sequence(3);
    reply->set_t1_ns(1'000'000'000);
    reply->set_t2_ns(5'000'000'100'000);
    reply->set_t3_ns(5'000'000'120'000);
  }
  *add().mutable_trigger() = SampleTrigger();
  {
    HelloChallenge& c = *add().mutable_hello_challenge();
    c.set_nonce(std::string("0123456789abcdef"));
    c.set_key_id(1);
  }
  return out;
}

std::vector<SignedPayload> SamplePayloadBodies() {
  std::vector<SignedPayload> out(3);
  *out[0].mutable_trigger() = SampleTrigger();
  out[1].mutable_clock_sync_request()->set_sequence(3);
  out[1].mutable_clock_sync_request()->set_t1_ns(1'000'000'000);
  ClockSyncReply* reply = out[2].mutable_clock_sync_reply();
  reply->set_sequence(3);
  reply->set_t1_ns(1'000'000'000);
  reply->set_t2_ns(5'000'000'100'000);
  reply->set_t3_ns(5'000'000'120'000);
  return out;
}

std::vector<std::uint8_t> FuzzKey() {
  std::vector<std::uint8_t> key(32);
  for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<std::uint8_t>(0xA0 ^ (i * 7));
  return key;
}

Keyring FuzzKeyring() {
  Keyring keyring;
  // Cannot fail: the key is long enough and the ring is empty.
  (void)keyring.Add(kFuzzKeyId, FuzzKey());
  return keyring;
}

}  // namespace swimcap::proto::testing
