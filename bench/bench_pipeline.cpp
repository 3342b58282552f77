// bench_pipeline: `swimcap-process run` end to end on a simulated 6-camera pool take:
// processing time per second of take and the split per stage, against the goal of the
// whole take processed in at most 3x its duration on 2 cores.
//
// Baselines measured in the same run: the take's own duration (the goal is a ratio to it)
// and the time to only decode every camera's frames once (the floor any pipeline pays).
// The pipeline runs three times; the figures are the median run's.
//
//   bench_pipeline [TAKE_ROOT]   a folder written by deploy/demo/record_sim_take.sh;
//                                default <build>/bench-pipeline (recorded on first use:
//                                6 cameras, 2 s)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "processing/deinterlace/media_source.h"
#include "processing/pipeline/pipeline.h"
#include "processing/pipeline/pipeline_internal.h"

namespace fs = std::filesystem;
using namespace swimcap;
using namespace swimcap::processing::pipeline;

namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int Run(int argc, char** argv) {
  const fs::path bench_dir = fs::absolute(fs::path(argv[0])).parent_path();
  const fs::path root = argc > 1 ? fs::path(argv[1]) : bench_dir.parent_path() / "bench-pipeline";
  const fs::path take = root / "takes" / "swim";
  if (!fs::exists(take / "sim-node" / "manifest.json")) {
    std::printf("bench_pipeline: recording a 6-camera, 2 s sim take into %s (once) ...\n", root.c_str());
    std::fflush(stdout);
    const std::string cmd = std::string("'") + SWIMCAP_SOURCE_DIR + "/deploy/demo/record_sim_take.sh' '" +
                            bench_dir.parent_path().string() + "' '" + root.string() + "' --seconds 2 >/dev/null";
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "bench_pipeline: recording failed (%s)\n", cmd.c_str());
      return 1;
    }
  }
  const fs::path config = root / "bench_pipeline.toml";
  {
    std::ofstream out(config);
    out << "[take]\nrig = \"rig.yaml\"\nempty = \"takes/empty\"\n[timing]\nduration = \"2s\"\n"
        << "[track]\ninit = \"truth\"\n[truth]\ndir = \"truth\"\niou_every = 10\n";
  }
  RunRequest request;
  request.take_dir = take.string();
  request.options = ReadPipelineConfig(config.string());
  request.force = true;
  request.keep_going = true;  // a failing stage still leaves the other stages' times

  // Baseline: decode every picture of every camera once.
  double decode_s = 0;
  std::int64_t pictures = 0;
  {
    const double t = Now();
    for (const TakeCamera& c : ListTakeCameras(take.string(), request.options.take, nullptr)) {
      processing::deinterlace::MediaSource source(c.node_dir, c.camera);
      processing::deinterlace::MediaFrame frame;
      while (source.Next(frame)) ++pictures;
    }
    decode_s = Now() - t;
  }

  // Three whole runs (every stage forced): this VM's run-to-run scatter is about 10 %, so
  // the figures are the median run's, with the spread printed.
  auto counted = [](const RunResult& r) {
    double product = 0;
    for (const StageRun& s : r.stages)
      if (s.stage != "truth" && s.stage != "evaluate") product += s.wall_seconds;
    return product;
  };
  constexpr int kRuns = 3;
  std::vector<RunResult> runs;
  for (int i = 0; i < kRuns; ++i) {
    ProgressReporter quiet(ProgressMode::kQuiet, nullptr, false);
    runs.push_back(RunPipeline(request, quiet));
  }
  std::sort(runs.begin(), runs.end(), [&](const RunResult& a, const RunResult& b) { return counted(a) < counted(b); });
  const RunResult& result = runs[kRuns / 2];
  const std::optional<StageRecord> timing = ReadStageRecord((take / "processed" / "timing").string());
  const double sets = timing ? timing->summary.value("sets", 0.0) : 0.0;
  const double take_s = sets * 0.040;  // [timing] field_interval 40 ms
  std::printf("take: 6 cameras, %.0f frame sets = %.2f s of take; decode-only baseline %.2f s (%lld pictures)\n",
              sets, take_s, decode_s, static_cast<long long>(pictures));
  std::printf("%-11s %9s %14s %12s\n", "stage", "wall s", "s per take s", "x decode");
  double product = 0;
  for (const StageRun& s : result.stages) {
    const bool instrumentation = s.stage == "truth" || s.stage == "evaluate";
    if (!instrumentation) product += s.wall_seconds;
    std::printf("%-11s %9.2f %14.2f %12.2f%s\n", s.stage.c_str(), s.wall_seconds, s.wall_seconds / take_s,
                s.wall_seconds / decode_s, instrumentation ? "   (ground-truth check, not counted)" : "");
  }
  for (const std::string& f : result.failures) std::printf("FAILED: %s\n", f.c_str());
  std::printf("pipeline (median of %d runs; fastest %.2f x, slowest %.2f x): %.1f s for %.2f s of take = %.2f x the take's "
              "duration (goal <= 3x: %s); %.2f x decode-only\n",
              kRuns, counted(runs.front()) / take_s, counted(runs.back()) / take_s, product, take_s, product / take_s,
              product / take_s <= 3 ? "met" : "NOT met", product / decode_s);
  return 0;
}

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_pipeline: %s\n", e.what());
    return 1;
  }
}
