// CLI of the deinterlace stage:
//   swimcap-process deinterlace --input NODE_DIR|FILE --output DIR [--mode field-native]
// NODE_DIR is a recorded take's node folder (every camera, or --cameras a,b); FILE a video
// file (one camera). See deinterlace_stage.h for the outputs.
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "processing/deinterlace/deinterlace_stage.h"
#include "processing/io/input_error.h"

namespace swimcap::processing {
namespace deinterlace {
namespace {

struct DeinterlaceCli {
  std::string mode = "field-native", field_order, frames;
  double timestamp_delay_ms = 0;
  bool no_frame_clock_fit = false;
  DeinterlaceStageOptions stage;
};

std::int64_t FrameNumber(const std::string& part) {
  if (part.empty()) return -1;
  std::size_t used = 0;
  long long v = -1;
  try {
    v = std::stoll(part, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != part.size() || v < 0) throw OptionsError("frames", fmt::format("expected a frame number >= 0, got '{}'", part));
  return v;
}

void Run(DeinterlaceCli& cli) {
  DeinterlaceStageOptions& o = cli.stage;
  o.mode = ParseFieldMode(cli.mode);
  if (!cli.field_order.empty()) {
    auto order = capture::ParseFieldOrder(cli.field_order);
    if (!order || *order == capture::FieldOrder::kUnknown)
      throw OptionsError("field-order", fmt::format("expected bottom-first, top-first or progressive, got '{}'",
                                                    cli.field_order));
    o.field_order = *order;
  }
  if (!cli.frames.empty()) {
    const auto colon = cli.frames.find(':');
    if (colon == std::string::npos) throw OptionsError("frames", fmt::format("expected FIRST:LAST, got '{}'", cli.frames));
    o.first_frame = FrameNumber(cli.frames.substr(0, colon));
    o.last_frame = FrameNumber(cli.frames.substr(colon + 1));
  }
  o.timing.timestamp_delay = Duration(std::llround(cli.timestamp_delay_ms * 1e6));
  o.timing.fit_frame_clock = !cli.no_frame_clock_fit;
  const DeinterlaceStageSummary s = RunDeinterlaceStage(o, stderr);
  for (const DeinterlaceCameraSummary& c : s.cameras)
    std::printf("%s (%s): %lld frames -> %lld pictures %dx%d (%s)\n", c.camera.c_str(),
                capture::FieldOrderName(c.field_order), static_cast<long long>(c.frames),
                static_cast<long long>(c.pictures), c.width, c.height, FieldModeName(s.mode));
  std::printf("deinterlace: %zu camera(s) in %.1f s -> %s\n", s.cameras.size(), s.seconds, o.out_dir.c_str());
}

}  // namespace
}  // namespace deinterlace

void RegisterDeinterlaceCommands(CLI::App& app) {
  auto cli = std::make_shared<deinterlace::DeinterlaceCli>();
  deinterlace::DeinterlaceStageOptions& o = cli->stage;
  CLI::App* cmd = app.add_subcommand("deinterlace", "Every field of interlaced recordings as its own picture and time");
  cmd->add_option("--input,-i", o.input, "Node folder of a take (manifest.json) or a video file")->required();
  cmd->add_option("--output,-o", o.out_dir, "Folder for <camera>/field_NNNNNN.png and fields.csv")->required();
  cmd->add_option("--mode", cli->mode, "field-native (half-height fields), yadif, bwdif (bob) or weave")
      ->capture_default_str();
  cmd->add_option("--cameras", o.cameras, "Cameras of the node folder (default: all)")->delimiter(',');
  cmd->add_option("--frames", cli->frames, "Media frames FIRST:LAST only (either may be empty)");
  cmd->add_option("--field-order", cli->field_order, "Override the stream's field order (bottom-first, top-first)");
  cmd->add_flag("--gray", o.gray, "Write 8-bit luma pictures instead of BGR");
  cmd->add_option("--rig", o.rig_path, "Rig file: also write rig_top.yaml and rig_bottom.yaml (field geometry)");
  cmd->add_option("--timestamp-delay-ms", cli->timestamp_delay_ms, "Field times: as `timing --timestamp-delay-ms`")
      ->capture_default_str();
  cmd->add_flag("--no-frame-clock-fit", cli->no_frame_clock_fit, "Field times: as `timing --no-frame-clock-fit`");
  cmd->callback([cli] { deinterlace::Run(*cli); });
}

}  // namespace swimcap::processing
