#include "client/node_config.h"

#include "capture/recording/take_recorder.h"
#include "common/config.h"

namespace swimcap::client {

namespace {

using capture::FieldOrder;
using capture::PixelFormat;
using capture::recording::VideoCodec;

/// [recording] keys, valid at node level and per camera ([cameras.recording]).
void ReadRecording(config::ConfigTable table, capture::recording::CameraRecorderOptions& r) {
  if (!table.present()) return;
  r.media.codec = table.GetEnum("codec", r.media.codec,
                                {{"ffv1", VideoCodec::kFfv1}, {"rawvideo", VideoCodec::kRawvideo}});
  r.media.ffv1_threads = table.Get<int>("ffv1_threads", r.media.ffv1_threads, {1, 64});
  r.media.ffv1_slices = table.Get<int>("ffv1_slices", r.media.ffv1_slices, {1, 1024});
  r.sync_interval = table.Get<Duration>("sync_interval", r.sync_interval, {Milliseconds(10), Seconds(60)});
  r.split_every = table.Get<Duration>("split_every", r.split_every, {Duration(0), {}});
  r.split_bytes = table.Get<std::uint64_t>("split_mib", r.split_bytes >> 20, {0, 1u << 30}) << 20;
  r.queue.max_frames = table.Get<std::size_t>("queue_frames", r.queue.max_frames, {1, 100000});
  r.queue.max_bytes = table.Get<std::size_t>("queue_mib", r.queue.max_bytes >> 20, {1, 1u << 20}) << 20;
}

Result<NodeConfig> Read(config::ConfigReader reader) {
  NodeConfig node;
  config::ConfigTable n = reader.Table("node");
  node.name = n.Require<std::string>("name");
  if (n.Has("name")) {
    if (auto st = capture::recording::CheckFolderName("node", node.name); !st) n.Fail("name", st.error().message);
  }
  node.output_root = n.Require<std::string>("output_root");
  node.reserve_mib = n.Get<std::uint64_t>("reserve_mib", node.reserve_mib, {0, 1u << 30});

  capture::recording::CameraRecorderOptions defaults;
  ReadRecording(reader.Table("recording"), defaults);
  defaults.low_space_bytes = node.reserve_mib << 19;  // stop at half the reserve

  for (config::ConfigTable c : reader.Tables("cameras")) {
    CameraConfig& cam = node.cameras.emplace_back();
    cam.name = c.Require<std::string>("name");
    if (c.Has("name")) {
      if (auto st = capture::recording::CheckFolderName("camera", cam.name); !st) c.Fail("name", st.error().message);
    }
    cam.backend = c.Require<std::string>("backend");
    cam.device = c.Get<std::string>("device", "");
    const std::string pf = c.Get<std::string>("pixel_format", "yuv420p");
    if (auto parsed = capture::ParsePixelFormat(pf)) {
      cam.format.pixel_format = *parsed;
    } else {
      c.Fail("pixel_format", parsed.error().message);
    }
    cam.format.width = c.Get<int>("width", 720, {1, 16384});
    cam.format.height = c.Get<int>("height", 576, {1, 16384});
    cam.format.rate_num = c.Get<int>("fps", 25, {1, 100000});
    cam.format.rate_den = c.Get<int>("fps_den", 1, {1, 100000});
    const std::string fo = c.Get<std::string>("field_order", "progressive");
    if (auto parsed = capture::ParseFieldOrder(fo)) {
      cam.format.field_order = *parsed;
    } else {
      c.Fail("field_order", parsed.error().message);
    }
    cam.options = c.GetStringMap("options");
    cam.recording = defaults;
    ReadRecording(c.Table("recording"), cam.recording);
    for (std::size_t i = 0; i + 1 < node.cameras.size(); ++i) {
      if (node.cameras[i].name == cam.name) c.Fail("name", "another camera has the same name");
    }
  }
  if (config::ConfigTable t = reader.Table("session"); t.present()) {
    SessionConfig& sc = node.session;
    sc.server = t.Get<std::string>("server", sc.server);
    sc.discovery_broadcast = t.Get<std::string>("discovery_broadcast", sc.discovery_broadcast);
    sc.server_port = t.Get<std::uint16_t>("server_port", sc.server_port, {1, {}});
    sc.clock_port = t.Get<std::uint16_t>("clock_port", sc.clock_port, {1, {}});
    sc.trigger_bind = t.Get<std::string>("trigger_bind", sc.trigger_bind);
    sc.trigger_port = t.Get<std::uint16_t>("trigger_port", sc.trigger_port, {1, {}});
    sc.key = t.Get<std::string>("key", sc.key);
    sc.key_file = t.Get<std::string>("key_file", sc.key_file);
    if (t.Has("key") && t.Has("key_file")) t.Fail("key_file", "give either key or key_file, not both");
    sc.key_id = t.Get<std::uint32_t>("key_id", sc.key_id);
    sc.orphan_timeout = t.Get<Duration>("orphan_timeout", sc.orphan_timeout, {Milliseconds(100), {}});
    sc.clock_offset = t.Get<Duration>("clock_offset", sc.clock_offset, {-Seconds(86400), Seconds(86400)});
    sc.clock_drift_ppm = t.Get<double>("clock_drift_ppm", sc.clock_drift_ppm, {-1000.0, 1000.0});
    sc.truth_dir = t.Get<std::string>("truth_dir", sc.truth_dir);
    sc.clock_step_file = t.Get<std::string>("clock_step_file", sc.clock_step_file);
    sc.trigger_key = t.Get<std::string>("trigger_key", sc.trigger_key);
    sc.no_trigger = t.Get<bool>("no_trigger", sc.no_trigger);
  }
  SWIMCAP_RETURN_IF_ERROR(reader.Finish());
  if (node.cameras.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: no [[cameras]] configured", reader.source_name());
  }
  return node;
}

}  // namespace

Result<NodeConfig> LoadNodeConfig(const std::string& path) {
  SWIMCAP_ASSIGN_OR_RETURN(config::ConfigReader reader, config::ConfigReader::FromFile(path));
  return Read(std::move(reader));
}

Result<NodeConfig> ParseNodeConfig(std::string_view text, const std::string& source) {
  SWIMCAP_ASSIGN_OR_RETURN(config::ConfigReader reader, config::ConfigReader::FromString(text, source));
  return Read(std::move(reader));
}

}  // namespace swimcap::client
