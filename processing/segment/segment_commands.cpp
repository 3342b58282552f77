// CLI of the segment stage: `swimcap-process segment --empty E --input I --output DIR`.
// E and I are a recorded take's node folder (manifest.json; the camera named by --camera),
// a video file (anything FFmpeg reads through OpenCV: .mkv, .dv, .avi) or a folder of
// images (sorted by name). Runs RunSegmentStage (segment_stage.h): node-folder input writes
// DIR/<camera>/frame_NNNNNN.png (the hull stage's layout), plain files write
// DIR/<camera>_NNNNNN.png (--layout overrides); DIR/<camera>.area.csv holds the areas.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "processing/deinterlace/media_source.h"
#include "processing/io/input_error.h"
#include "processing/segment/segment_stage.h"

namespace swimcap::processing {
namespace segment {
namespace {

struct SegmentCli {
  std::string mode, pictures = "frames", layout, frames;
  std::vector<double> foam_rgb;
  SegmentStageOptions stage;
};

/// "FIRST:LAST" (either may be empty) -> the stage's frame range.
void ParseFrames(const std::string& text, std::int64_t& first, std::int64_t& last) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) throw OptionsError("frames", fmt::format("expected FIRST:LAST, got '{}'", text));
  auto number = [&](const std::string& part) -> std::int64_t {
    if (part.empty()) return -1;
    std::size_t used = 0;
    long long v = -1;
    try {
      v = std::stoll(part, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != part.size() || v < 0)
      throw OptionsError("frames", fmt::format("expected a frame number >= 0, got '{}'", part));
    return v;
  };
  first = number(text.substr(0, colon));
  last = number(text.substr(colon + 1));
}

void Run(SegmentCli& cli) {
  SegmentStageOptions& o = cli.stage;
  o.mode_from_name = cli.mode.empty();
  if (!cli.mode.empty()) o.segment.mode = ParseCameraMode(cli.mode);
  if (!cli.foam_rgb.empty()) {
    if (cli.foam_rgb.size() != 3) throw OptionsError("foam-rgb", "expected three values R G B");
    o.segment.foam_rgb = {cli.foam_rgb[0], cli.foam_rgb[1], cli.foam_rgb[2]};
  }
  o.pictures = ParsePictures(cli.pictures);
  if (cli.layout.empty())
    o.layout = deinterlace::MediaSource::IsNodeFolder(o.input) ? Layout::kCameraFolders : Layout::kFlat;
  else if (cli.layout == "folders")
    o.layout = Layout::kCameraFolders;
  else if (cli.layout == "flat")
    o.layout = Layout::kFlat;
  else
    throw OptionsError("layout", fmt::format("expected folders or flat, got '{}'", cli.layout));
  if (!cli.frames.empty()) ParseFrames(cli.frames, o.first_frame, o.last_frame);
  const SegmentStageSummary s = RunSegmentStage(o, stderr);
  std::printf("%s (%s, %s): learned %d pictures, wrote %lld masks (%lld empty, mean area %.0f px) -> %s in %.1f s\n",
              s.camera.c_str(), CameraModeName(s.mode), PicturesName(o.pictures), s.learned,
              static_cast<long long>(s.masks), static_cast<long long>(s.empty_masks), s.mean_area_px,
              o.out_dir.c_str(), s.seconds);
}

}  // namespace
}  // namespace segment

void RegisterSegmentCommands(CLI::App& app) {
  auto cli = std::make_shared<segment::SegmentCli>();
  segment::SegmentStageOptions& st = cli->stage;
  segment::SegmentOptions& o = st.segment;
  CLI::App* cmd = app.add_subcommand("segment", "Silhouettes from a background learned on an empty sequence");
  cmd->add_option("--empty", st.background, "Empty-scene node folder, video file or image folder to learn from")
      ->required();
  cmd->add_option("--input,-i", st.input, "Node folder (manifest.json), video file or image folder to segment")
      ->required();
  cmd->add_option("--output,-o", st.out_dir, "Folder for the masks and <camera>.area.csv")->required();
  cmd->add_option("--camera", st.camera, "Camera name (of a node folder; file names; mode from it unless --mode)")
      ->capture_default_str();
  cmd->add_option("--mode", cli->mode, "lateral, bottom or ir (default: from the camera name)");
  cmd->add_option("--pictures", cli->pictures, "frames, fields (field-native, half height) or bob")
      ->capture_default_str();
  cmd->add_option("--bob-filter", st.bob_filter, "--pictures bob: yadif or bwdif")->capture_default_str();
  cmd->add_option("--frames", cli->frames, "Media frames FIRST:LAST of the input only (either may be empty)");
  cmd->add_option("--layout", cli->layout,
                  "folders (DIR/<camera>/frame_NNNNNN.png) or flat (DIR/<camera>_NNNNNN.png); default: folders for "
                  "a node folder, flat otherwise");
  cmd->add_option("--max-learn", st.max_learn, "Empty pictures learned at most, spread evenly (0: all)")
      ->capture_default_str();
  cmd->add_option("--history", o.history, "MOG2 history while learning (frames)")->capture_default_str();
  cmd->add_option("--var-threshold", o.var_threshold, "MOG2 squared Mahalanobis threshold")->capture_default_str();
  cmd->add_option("--mixtures", o.mixtures, "Gaussians per pixel")->capture_default_str();
  cmd->add_option("--foam-rgb", cli->foam_rgb, "Sampled foam colour R G B (0..255)")->expected(3);
  cmd->add_option("--foam-tolerance", o.foam_tolerance, "Distance from the background-foam line, levels (0: off)")
      ->capture_default_str();
  cmd->add_option("--bottom-brightness", o.bottom_brightness, "Bottom mode: luma at or above which is background")
      ->capture_default_str();
  cmd->add_option("--ir-threshold", o.ir_threshold, "IR mode: luma difference that is foreground")->capture_default_str();
  cmd->add_option("--closing-radius", o.closing_radius, "Morphological closing radius, px (0: off)")->capture_default_str();
  cmd->add_option("--min-blob-area", o.min_blob_area, "Drop foreground blobs smaller than this, px")->capture_default_str();
  cmd->add_flag("!--no-edge-refine", o.edge_refine, "Keep the silhouette rim as MOG2 gives it");
  cmd->callback([cli] { segment::Run(*cli); });
}

}  // namespace swimcap::processing
