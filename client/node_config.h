// The capture node's TOML config (deploy/config/node.example.toml documents every key),
// read with common/config.h: unknown keys and bad values are errors naming file, line, key.
#pragma once

#include <string>
#include <vector>

#include "capture/camera.h"
#include "capture/recording/camera_recorder.h"
#include "common/result.h"

namespace swimcap::client {

struct CameraConfig {
  std::string name;      ///< file names in the take folder start with it
  std::string backend;   ///< registry name: testpattern, sim, aravis, v4l2, dv1394
  std::string device;    ///< backend device id ("" = the first device the backend lists)
  capture::Format format;
  capture::DeviceOptions options;  ///< backend-specific, checked by the backend
  capture::recording::CameraRecorderOptions recording;  ///< node defaults + camera overrides
};

struct NodeConfig {
  std::string name;         ///< node folder name under every take
  std::string output_root;  ///< takes go to <output_root>/<take>/<name>/
  std::uint64_t reserve_mib = 512;  ///< free space a take must leave (pre-take check and low-space stop)
  std::vector<CameraConfig> cameras;
};

Result<NodeConfig> LoadNodeConfig(const std::string& path);
Result<NodeConfig> ParseNodeConfig(std::string_view text, const std::string& source);

}  // namespace swimcap::client
