// A camera of a node folder read across the node's part folders: a node restarted during a
// take records the rest of it in <node>/part2/, then part3/, ... (docs/protocol.md "A node
// restarted during a take", docs/file-formats.md), each a complete take folder. Every
// reader of a take (timing, the media of deinterlace/segment) sees such a camera as one
// continuous camera through this: frames.csv lines of every part in order, media indices
// continuing from part to part and media segments numbered over all parts' files.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "capture/recording/sidecar/frames_csv.h"
#include "capture/recording/sidecar/manifest.h"

namespace swimcap::processing::timing {

/// The node folder itself, then <node>/part2, part3, ... while they hold manifest.json
/// (absolute or as given, in order).
std::vector<std::string> NodeParts(const std::string& node_dir);

struct CameraParts {
  /// Media files over all parts in segment order, relative to the node folder ("lat-1.mkv",
  /// "part2/lat-1.mkv").
  std::vector<std::string> files;
  /// Every part's frames.csv lines in order: a part's media index is shifted to follow the
  /// previous parts' highest index, its segment by the previous parts' file count (lines
  /// without a picture keep index -1).
  std::vector<capture::recording::FrameRecord> frames;
  /// Where in `frames` each part starts (0 for the first): the camera was reopened there,
  /// so its device sequence and frame phase start afresh.
  std::vector<std::size_t> part_begin;
  /// The parts' frames.csv and manifest paths (absolute), for messages and stage inputs.
  std::vector<std::string> frames_csv;
  std::vector<std::string> manifests;
  /// The first part's manifest entry of the camera (format, field order, rate).
  capture::recording::ManifestCamera camera;
};

/// Reads `camera` of the node folder and its parts. A part whose manifest lacks the camera
/// is skipped; throws InputError naming the manifest or frames.csv on bad input or when
/// the first part has no such camera.
CameraParts ReadCameraParts(const std::string& node_dir, const std::string& camera);

}  // namespace swimcap::processing::timing
