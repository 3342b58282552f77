// CLI of the timing stage: `swimcap-process timing --take DIR --output sets.csv` (or
// --out-dir D for every file of RunTimingStage, timing_stage.h).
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
#include "processing/timing/timing_stage.h"

namespace swimcap::processing {
namespace timing {
namespace {

namespace fs = std::filesystem;

struct TimingCli {
  std::string take, output, out_dir;
  double field_interval_ms = 20, max_residual_ms = 20, timestamp_delay_ms = 0;
  bool no_refit = false, no_frame_clock_fit = false;
  std::vector<std::string> cameras, delays;
};

Duration FromMs(double ms) { return Duration(std::llround(ms * 1e6)); }

void Run(const TimingCli& cli) {
  TimingStageOptions o;
  o.take_dir = cli.take;
  o.out_dir = cli.out_dir;
  o.cameras = cli.cameras;
  o.timing.field_interval = FromMs(cli.field_interval_ms);
  o.timing.max_residual = FromMs(cli.max_residual_ms);
  o.timing.refit_clocks = !cli.no_refit;
  o.timing.fit_frame_clock = !cli.no_frame_clock_fit;
  o.timing.timestamp_delay = FromMs(cli.timestamp_delay_ms);
  for (const std::string& d : cli.delays) {
    const auto eq = d.find('=');
    double ms = 0;
    std::size_t used = 0;
    if (eq != std::string::npos && eq > 0) {
      try {
        ms = std::stod(d.substr(eq + 1), &used);
      } catch (const std::exception&) {
        used = 0;
      }
    }
    if (eq == std::string::npos || eq == 0 || used == 0 || used != d.size() - eq - 1 || !std::isfinite(ms))
      throw OptionsError("delay", fmt::format("expected CAMERA=MILLISECONDS, got '{}'", d));
    o.delays[d.substr(0, eq)] = FromMs(ms);
  }
  if (cli.output.empty() && cli.out_dir.empty()) throw OptionsError("output", "give --output FILE or --out-dir DIR");
  const TimingStageSummary summary = RunTimingStage(o, nullptr);
  if (!cli.output.empty()) {
    std::ofstream out(cli.output);
    if (!out) throw InputError(cli.output, "", "cannot write");
    out << FrameSetsCsv(summary.cameras, summary.result);
    if (!out.flush()) throw InputError(cli.output, "", "write failed");
  }
  std::printf("%s", summary.report.c_str());
}

}  // namespace
}  // namespace timing

void RegisterTimingCommands(CLI::App& app) {
  auto cli = std::make_shared<timing::TimingCli>();
  CLI::App* cmd = app.add_subcommand("timing", "Frame sets: the nearest field of every camera at each output instant");
  cmd->add_option("--take", cli->take, "Node folder (manifest.json) or take folder of node folders")->required();
  cmd->add_option("--output,-o", cli->output, "Frame-set CSV to write");
  cmd->add_option("--out-dir", cli->out_dir, "Folder for frame_sets.csv, cameras.csv, field_times.csv, report.txt");
  cmd->add_option("--cameras", cli->cameras, "Only these cameras, in this order (default: all)")->delimiter(',');
  cmd->add_option("--delay", cli->delays, "CAMERA=MS: constant delay subtracted from that camera's times (repeatable)");
  cmd->add_option("--field-interval-ms", cli->field_interval_ms, "Output instants every ... ms (20: PAL fields)")
      ->capture_default_str();
  cmd->add_option("--max-residual-ms", cli->max_residual_ms, "Farther fields count as missing")->capture_default_str();
  cmd->add_flag("--no-refit", cli->no_refit, "Use the recorded session times even with clock samples");
  cmd->add_flag("--no-frame-clock-fit", cli->no_frame_clock_fit,
                "Keep every frame's own timestamp (no lower-envelope fit over the device sequence)");
  cmd->add_option("--timestamp-delay-ms", cli->timestamp_delay_ms,
                  "Time from a frame's start to its timestamp, all cameras (sim and DV: 42 = period + latency)")
      ->capture_default_str();
  cmd->callback([cli] { timing::Run(*cli); });
}

}  // namespace swimcap::processing
