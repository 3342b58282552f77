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

#include "capture/recording/sidecar/manifest.h"
#include "processing/io/input_error.h"
#include "processing/timing/frame_sets.h"

namespace swimcap::processing {
namespace timing {
namespace {

namespace fs = std::filesystem;
namespace rec = capture::recording;

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "", "cannot read");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void AddNode(const fs::path& folder, std::vector<CameraTimeline>& out) {
  const fs::path manifest_path = folder / "manifest.json";
  Result<rec::Manifest> manifest = rec::ReadManifest(manifest_path.string());
  if (!manifest) throw InputError(manifest_path.string(), "", manifest.error().message);
  std::vector<clock::SyncSample> samples;
  fs::path samples_path;
  if (!manifest->clock.samples_file.empty())
    samples_path = folder / manifest->clock.samples_file;
  else if (fs::exists(folder / "clock_samples.csv"))
    samples_path = folder / "clock_samples.csv";
  if (!samples_path.empty()) samples = ParseClockSamplesCsv(ReadText(samples_path), samples_path.string());
  for (const rec::ManifestCamera& cam : manifest->cameras) {
    CameraTimeline t;
    t.name = cam.name;
    const fs::path csv = folder / cam.frames_csv;
    Result<rec::FramesCsv> frames = rec::ReadFramesCsv(csv.string());
    if (!frames) throw InputError(csv.string(), "", frames.error().message);
    t.frames = std::move(frames->records);
    t.interlaced = cam.format.field_order != "progressive";
    if (cam.format.rate_num <= 0 || cam.format.rate_den <= 0)
      throw InputError(manifest_path.string(), fmt::format("cameras[{}].format.rate", cam.name),
                       fmt::format("frame rate {}/{} is not positive", cam.format.rate_num, cam.format.rate_den));
    t.frame_period = FramePeriod(cam.format.rate_num, cam.format.rate_den);
    t.clock_samples = samples;
    out.push_back(std::move(t));
  }
}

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
  std::vector<CameraTimeline> cameras;
  const fs::path take(cli.take);
  if (fs::exists(take / "manifest.json")) {
    AddNode(take, cameras);
  } else {
    std::error_code ec;
    if (!fs::is_directory(take, ec)) throw InputError(cli.take, "", "not a folder");
    std::vector<fs::path> nodes;
    for (const auto& e : fs::directory_iterator(take))
      if (e.is_directory() && fs::exists(e.path() / "manifest.json")) nodes.push_back(e.path());
    std::sort(nodes.begin(), nodes.end());
    if (nodes.empty()) throw InputError(cli.take, "", "no manifest.json in it or in its subfolders");
    for (const fs::path& n : nodes) AddNode(n, cameras);
  }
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
