// CLI of the whole pipeline: `swimcap-process run`, `merge` and `report`.
#include <unistd.h>

#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline.h"

namespace swimcap::processing {
namespace pipeline {
namespace {

struct RunCli {
  std::string take, config, frames, until, progress = "text";
  bool quiet = false, force = false, keep_going = false;
  int workers = 0;
};

void ParseFrames(const std::string& text, RunRequest& request) {
  long long a = -1, b = -1;
  char colon = 0, extra = 0;
  const int n = std::sscanf(text.c_str(), "%lld%c%lld%c", &a, &colon, &b, &extra);
  if (n == 2 && colon == ':' && a >= 0) {
    request.first_set = a;  // "A:" = from A to the end
    return;
  }
  if (n != 3 || colon != ':' || a < 0 || b < a)
    throw OptionsError("--frames", "expected FIRST:LAST frame sets (0 <= FIRST <= LAST) or FIRST:, got '" + text + "'");
  request.first_set = a;
  request.last_set = b;
}

ProgressMode Mode(const RunCli& cli) {
  if (cli.quiet) return ProgressMode::kQuiet;
  if (cli.progress == "json") return ProgressMode::kJson;
  if (cli.progress == "text") return ProgressMode::kText;
  throw OptionsError("--progress", "expected text or json, got '" + cli.progress + "'");
}

int Run(const RunCli& cli, bool report_only) {
  RunRequest request;
  request.take_dir = cli.take;
  request.options = ReadPipelineConfig(cli.config);
  if (!cli.frames.empty()) ParseFrames(cli.frames, request);
  if (!cli.until.empty()) {
    request.until = ParseStage(cli.until);
    if (!request.until) throw OptionsError("--until", "unknown stage '" + cli.until + "'");
  }
  if (cli.workers > 0) {
    request.options.fields.workers = request.options.segment.workers = cli.workers;
    request.options.hull.threads = request.options.track.threads = cli.workers;
  }
  request.force = cli.force;
  request.keep_going = cli.keep_going;
  request.report_only = report_only;
  // JSON lines go to stdout (for the console and scripts); text progress to stderr.
  const ProgressMode mode = Mode(cli);
  std::FILE* out = mode == ProgressMode::kJson ? stdout : stderr;
  ProgressReporter progress(mode, out, mode == ProgressMode::kText && ::isatty(::fileno(stderr)));
  const RunResult result = RunPipeline(request, progress);
  if (mode != ProgressMode::kJson) {
    std::printf("processed: %s\n", result.processed_dir.c_str());
    for (const StageRun& s : result.stages)
      std::printf("  %-10s %s (%.1f s)\n", s.stage.c_str(),
                  s.skipped && s.reason == "unchanged" ? "unchanged, skipped" : s.reason.c_str(), s.wall_seconds);
    if (!result.report_html.empty()) std::printf("report: %s\n", result.report_html.c_str());
  }
  for (const std::string& f : result.failures) std::fprintf(stderr, "swimcap-process: error: %s\n", f.c_str());
  if (!result.failures.empty()) throw CLI::RuntimeError(1);
  return 0;
}

void AddRunOptions(CLI::App* cmd, RunCli& cli, bool with_range) {
  cmd->add_option("take", cli.take, "Take folder (node folders with manifest.json, or one node folder)")->required();
  cmd->add_option("--pipeline,-p", cli.config, "Pipeline config (deploy/config/pipeline.example.toml)")->required();
  cmd->add_flag("--quiet,-q", cli.quiet, "No progress output");
  cmd->add_option("--progress", cli.progress, "text (bars on stderr) or json (JSON lines on stdout)")
      ->capture_default_str();
  if (!with_range) return;
  cmd->add_option("--frames", cli.frames,
                  "Only frame sets FIRST:LAST (into processed/parts/FIRST-LAST; join with `merge`)");
  cmd->add_option("--until", cli.until, "Stop after this stage (timing, truth, fields, segment, hull, track, "
                                        "kinematics, evaluate, report)");
  cmd->add_option("--workers,-j", cli.workers, "Workers of every stage (overrides the config's per-stage counts)");
  cmd->add_flag("--force", cli.force, "Rerun every stage even when its record says it is up to date");
  cmd->add_flag("--keep-going,-k", cli.keep_going,
                "After a failure go on with the stages that do not need the failed one; the report lists it "
                "(exit code 1)");
}

}  // namespace
}  // namespace pipeline

void RegisterRunCommands(CLI::App& app) {
  auto cli = std::make_shared<pipeline::RunCli>();
  CLI::App* cmd = app.add_subcommand(
      "run", "The whole pipeline over a take: timing, fields, segment, hull, track, kinematics, report "
             "(outputs in TAKE/processed/<stage>/; unchanged stages are skipped)");
  pipeline::AddRunOptions(cmd, *cli, true);
  cmd->callback([cli] { pipeline::Run(*cli, false); });
}

void RegisterReportCommands(CLI::App& app) {
  auto cli = std::make_shared<pipeline::RunCli>();
  CLI::App* cmd = app.add_subcommand(
      "report", "Rewrite TAKE/processed/report/ (HTML, PNG plots, CSV tables) from the stages already run");
  pipeline::AddRunOptions(cmd, *cli, false);
  cmd->callback([cli] { pipeline::Run(*cli, true); });
}

void RegisterMergeCommands(CLI::App& app) {
  auto take = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "merge", "Join the parts of a split run (TAKE/processed/parts/*, from run --frames) into TAKE/processed/");
  cmd->add_option("take", *take, "Take folder")->required();
  cmd->callback([take] {
    for (const std::string& line : pipeline::MergeParts(*take)) std::printf("%s\n", line.c_str());
  });
}

}  // namespace swimcap::processing
