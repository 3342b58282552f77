// CLI of the timing stage: `swimcap-process timing --take DIR --output sets.csv`.
// DIR is a node folder (manifest.json) or a take folder whose subfolders are node folders.
// Each node's clock-sync samples come from the manifest's clock.samples_file, else from
// clock_samples.csv beside it if present; without them the recorded session times are used.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "processing/io/input_error.h"
#include "processing/timing/frame_sets.h"

namespace swimcap::processing {
namespace timing {
namespace {

namespace fs = std::filesystem;

struct TimingCli {
  std::string take, output;
  double field_interval_ms = 20, max_residual_ms = 20;
  bool no_refit = false;
};

void Run(const TimingCli& cli) {
  TimingOptions options;
  options.field_interval = Duration(std::llround(cli.field_interval_ms * 1e6));
  options.max_residual = Duration(std::llround(cli.max_residual_ms * 1e6));
  options.refit_clocks = !cli.no_refit;
  options.Check();
  const std::vector<CameraTimeline> cameras = ReadTakeTimelines(cli.take);
  const TimingResult result = BuildFrameSets(cameras, options);
  std::ofstream out(cli.output);
  if (!out) throw InputError(cli.output, "", "cannot write");
  out << FrameSetsCsv(cameras, result);
  if (!out.flush()) throw InputError(cli.output, "", "write failed");
  std::printf("%s", FormatReport(result).c_str());
}

}  // namespace
}  // namespace timing

void RegisterTimingCommands(CLI::App& app) {
  auto cli = std::make_shared<timing::TimingCli>();
  CLI::App* cmd = app.add_subcommand("timing", "Frame sets: the nearest field of every camera at each output instant");
  cmd->add_option("--take", cli->take, "Node folder (manifest.json) or take folder of node folders")->required();
  cmd->add_option("--output,-o", cli->output, "Frame-set CSV to write")->required();
  cmd->add_option("--field-interval-ms", cli->field_interval_ms, "Output instants every ... ms (20: PAL fields)")
      ->capture_default_str();
  cmd->add_option("--max-residual-ms", cli->max_residual_ms, "Farther fields count as missing")->capture_default_str();
  cmd->add_flag("--no-refit", cli->no_refit, "Use the recorded session times even with clock samples");
  cmd->callback([cli] { timing::Run(*cli); });
}

}  // namespace swimcap::processing
