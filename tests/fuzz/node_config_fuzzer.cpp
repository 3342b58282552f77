// libFuzzer target `node_config`: the capture node's node.toml schema
// (client/node_config.cpp ParseNodeConfig) on arbitrary bytes. Nothing may throw or crash,
// every outcome is a Result, and a config that loads satisfies every rule the reader
// promises (names usable as folder names and unique, at least one camera, sizes and
// rates in range, key and key_file not both).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <set>
#include <string>

#include "capture/recording/take_recorder.h"
#include "client/node_config.h"

namespace {

void Require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "node_config: a loaded config breaks its own rule: %s\n", what);
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap;
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto node = client::ParseNodeConfig(text, "fuzz/node.toml");
  if (!node.ok()) {
    Require(!node.error().message.empty(), "an error without a message");
    return 0;
  }
  Require(capture::recording::CheckFolderName("node", node->name).ok(), "node.name is a folder name");
  Require(!node->output_root.empty(), "node.output_root is set");
  Require(!node->cameras.empty(), "at least one camera");
  std::set<std::string> names;
  for (const client::CameraConfig& c : node->cameras) {
    Require(capture::recording::CheckFolderName("camera", c.name).ok(), "cameras.name is a folder name");
    Require(names.insert(c.name).second, "camera names are unique");
    Require(!c.backend.empty(), "cameras.backend is set");
    Require(c.format.width >= 1 && c.format.width <= 16384, "cameras.width in 1..16384");
    Require(c.format.height >= 1 && c.format.height <= 16384, "cameras.height in 1..16384");
    Require(c.format.rate_num >= 1 && c.format.rate_den >= 1, "cameras.fps and fps_den >= 1");
    Require(c.recording.queue.max_frames >= 1, "recording.queue_frames >= 1");
    Require(c.recording.sync_interval >= Milliseconds(10), "recording.sync_interval >= 10 ms");
  }
  Require(node->session.key.empty() || node->session.key_file.empty(), "not both key and key_file");
  Require(node->session.server_port >= 1 && node->session.clock_port >= 1 && node->session.trigger_port >= 1,
          "session ports >= 1");
  return 0;
}
