#include "processing/pipeline/pipeline.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>

#include <fmt/format.h>

#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline_internal.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

std::string FailureText(const std::string& stage, const std::string& camera, std::int64_t frame,
                        const std::string& message) {
  std::string out = "stage " + stage;
  if (!camera.empty()) out += ": camera " + camera;
  if (frame >= 0) out += fmt::format(": frame set {}", frame);
  return out + ": " + message;
}

const std::vector<StageStep>& Steps() {
  static const std::vector<StageStep> steps = {
      {Stage::kTiming, false, &TimingOptionsJson, &TimingInputs, {}, &RunTiming},
      {Stage::kTruth, false, &TruthOptionsJson, &TruthInputs, {Stage::kTiming}, &RunTruth},
      {Stage::kFields, true, &FieldsOptionsJson, &FieldsInputs, {Stage::kTiming}, &RunFields},
      // Segment decodes the recordings itself (one pass, no intermediate pictures): the
      // fields stage's pictures are for the report only.
      {Stage::kSegment, true, &SegmentOptionsJson, &SegmentInputs, {Stage::kTiming}, &RunSegment},
      {Stage::kHull, true, &HullOptionsJson, &HullInputs, {Stage::kSegment}, &RunHull},
      {Stage::kTrack, false, &TrackOptionsJson, &TrackInputs, {Stage::kHull, Stage::kTruth}, &RunTrack},
      {Stage::kKinematics, false, &KinematicsOptionsJson, &KinematicsInputs,
       {Stage::kTiming, Stage::kTruth, Stage::kTrack}, &RunKinematics},
      {Stage::kEvaluate, false, &EvaluateOptionsJson, &EvaluateInputs,
       {Stage::kTiming, Stage::kTruth, Stage::kSegment, Stage::kHull}, &RunEvaluate},
      {Stage::kReport, false, &ReportOptionsJson, &ReportInputs,
       {Stage::kTiming, Stage::kTruth, Stage::kFields, Stage::kSegment, Stage::kHull, Stage::kTrack,
        Stage::kKinematics, Stage::kEvaluate},
       &RunReport},
  };
  return steps;
}

}  // namespace

const std::vector<Stage>& UpstreamOf(Stage stage) {
  for (const StageStep& s : Steps())
    if (s.stage == stage) return s.upstream;
  static const std::vector<Stage> none;
  return none;
}

namespace {

bool StageActive(Stage s, const StageContext& ctx) {
  if (s == Stage::kTruth || s == Stage::kEvaluate) return ctx.has_truth;
  return true;
}

double SecondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

StageFailure::StageFailure(std::string stage, std::string camera, std::int64_t frame, const std::string& message)
    : std::runtime_error(FailureText(stage, camera, frame, message)),
      stage_(std::move(stage)),
      camera_(std::move(camera)),
      message_(message),
      frame_(frame) {}

RunResult RunPipeline(const RunRequest& request, ProgressReporter& progress) {
  const auto start = std::chrono::steady_clock::now();
  StageContext ctx;
  ctx.take_dir = fs::absolute(request.take_dir).lexically_normal().string();
  ctx.options = &request.options;
  ctx.progress = &progress;
  ctx.has_truth = !request.options.truth.dir.empty();
  ctx.main_processed_dir = (fs::path(ctx.take_dir) / "processed").string();
  auto rig = ReadRigFile(request.options.take.rig);
  if (!rig) throw InputError("", "", rig.error().message);
  ctx.rig = std::move(*rig);
  ctx.cameras = ListTakeCameras(ctx.take_dir, request.options.take, &ctx.rig);
  if (ctx.cameras.empty()) throw InputError(ctx.take_dir, "", "the take has no cameras");

  const bool ranged = request.first_set.has_value() || request.last_set.has_value();
  // A part has a folder of its own, timing and truth included (merge checks that every
  // part's timing is the same), so parts can run at the same time without sharing files.
  ctx.processed_dir = ranged ? (fs::path(ctx.main_processed_dir) / "parts" /
                                fmt::format("{}-{}", request.first_set.value_or(0),
                                            request.last_set ? std::to_string(*request.last_set) : "end"))
                                   .string()
                             : ctx.main_processed_dir;
  RunResult result;

  // Which stages: all active ones up to `until` (a range stops after hull).
  Stage until = request.until.value_or(ranged ? Stage::kHull : Stage::kReport);
  if (ranged && static_cast<int>(until) > static_cast<int>(Stage::kHull))
    throw OptionsError("--until", "with --frames only timing .. hull run (track and later need the whole take: merge "
                                  "the parts, then run without --frames)");
  std::vector<const StageStep*> plan;
  for (const StageStep& step : Steps()) {
    if (static_cast<int>(step.stage) > static_cast<int>(until)) break;
    if (StageActive(step.stage, ctx)) plan.push_back(&step);
  }
  std::vector<std::string> names;
  for (const StageStep* s : plan) names.push_back(StageName(s->stage));
  progress.Plan(names);

  std::map<Stage, StageRecord> records;  // of this run (done or skipped)
  std::map<Stage, std::string> failed;   // keep_going: stage -> why it has no outputs
  for (const StageStep* step : plan) {
    const std::string name = StageName(step->stage);
    if (request.keep_going && step->stage != Stage::kReport) {
      std::string missing;
      for (Stage up : step->upstream)
        if (failed.count(up)) missing = StageName(up);
      if (!missing.empty()) {
        failed[step->stage] = "needs " + missing;
        progress.StageSkip(name, "not run: stage " + missing + " failed");
        result.stages.push_back({name, true, "not run: stage " + missing + " failed", 0});
        continue;
      }
    }
    // The range: clamp to the frame sets once timing has run.
    if (step->stage != Stage::kTiming && ctx.last_set < ctx.first_set) {
      const FrameSetTable sets = ReadFrameSets((fs::path(ctx.StageDir(Stage::kTiming)) / "frame_sets.csv").string());
      if (sets.sets.empty()) throw StageFailure("timing", "", -1, "no frame sets");
      const std::int64_t lo = sets.sets.front().index, hi = sets.sets.back().index;
      ctx.first_set = std::max(lo, request.first_set.value_or(lo));
      ctx.last_set = std::min(hi, request.last_set.value_or(hi));
      if (ctx.first_set > ctx.last_set)
        throw OptionsError("--frames", fmt::format("no frame set in the range (the take has sets {}..{})", lo, hi));
    }
    StageRecord wanted;
    wanted.stage = name;
    wanted.status = "done";
    wanted.software_version = SoftwareVersion();
    std::vector<std::string> input_paths;
    try {
      wanted.options = step->options(ctx);
      input_paths = step->inputs(ctx);
    } catch (const StageFailure&) {
      throw;
    } catch (const std::exception& e) {
      progress.StageFail(name, "", -1, e.what());
      throw StageFailure(name, "", -1, e.what());
    }
    for (const std::string& p : input_paths) wanted.inputs.push_back(StampFile(p, ctx.take_dir));
    if (step->per_frame) {
      wanted.first_set = ctx.first_set;
      wanted.last_set = ctx.last_set;
    }
    for (Stage up : step->upstream) {
      auto it = records.find(up);
      if (it != records.end()) wanted.upstream.emplace_back(StageName(up), it->second.OutputsDigest());
    }
    std::sort(wanted.upstream.begin(), wanted.upstream.end());  // the record keeps them by name
    const std::string dir = ctx.StageDir(step->stage);
    if (request.report_only && step->stage != Stage::kReport) {
      std::optional<StageRecord> done = ReadStageRecord(dir);
      if (!done || done->status != "done") {
        // Reported, not fatal: the report shows what there is and says what is missing.
        const std::string why = "stage " + name + ": has not run to the end (see `swimcap-process run`)";
        progress.StageSkip(name, "has not run to the end");
        ctx.failures.push_back(why);
        result.stages.push_back({name, true, "has not run to the end", 0});
        continue;
      }
      progress.StageSkip(name, "report only");
      result.stages.push_back({name, true, "report only", done->wall_seconds});
      records[step->stage] = *done;
      continue;
    }
    std::optional<StageRecord> previous;
    try {
      previous = ReadStageRecord(dir);
    } catch (const InputError& e) {
      progress.Log(std::string("ignoring an unreadable stage record: ") + e.what());
    }
    std::string reason = previous ? WhyRerun(*previous, wanted, ctx.take_dir) : "no earlier run";
    if ((request.force || request.report_only) && reason.empty()) reason = request.force ? "--force" : "report";
    if (reason.empty()) {
      progress.StageSkip(name, "unchanged since the last run");
      result.stages.push_back({name, true, "unchanged", previous->wall_seconds});
      records[step->stage] = *previous;
      continue;
    }
    // Run: clear the old outputs first (a stale frame must never survive a rerun).
    std::error_code ec;
    fs::remove_all(dir, ec);
    fs::create_directories(dir);
    StageRecord running = wanted;
    running.status = "running";
    WriteStageRecord(running, dir);
    const auto stage_start = std::chrono::steady_clock::now();
    nlohmann::json summary;
    // A failed stage leaves no "done" record after it: later stages' records from an
    // earlier run would describe outputs this run did not make.
    const auto forget_later = [&] {
      bool later = false;
      for (const StageStep* other : plan) {
        if (other == step) later = true;
        if (later && other != step) fs::remove(fs::path(ctx.StageDir(other->stage)) / "stage.json", ec);
      }
    };
    try {
      try {
        summary = step->run(ctx);
      } catch (const StageFailure& e) {
        forget_later();
        progress.StageFail(e.stage(), e.camera(), e.frame(), e.message());
        throw;
      } catch (const std::exception& e) {
        forget_later();
        progress.StageFail(name, "", -1, e.what());
        throw StageFailure(name, "", -1, e.what());
      }
    } catch (const StageFailure& e) {
      if (!request.keep_going || step->stage == Stage::kReport) throw;
      failed[step->stage] = e.what();
      ctx.failures.push_back(e.what());
      result.failures.push_back(e.what());
      result.stages.push_back({name, false, std::string("FAILED: ") + e.what(), SecondsSince(stage_start)});
      continue;
    }
    wanted.wall_seconds = SecondsSince(stage_start);
    wanted.summary = summary;
    for (const std::string& f : FilesUnder(dir)) wanted.outputs.push_back(StampFile(f, ctx.take_dir));
    WriteStageRecord(wanted, dir);
    progress.StageDone(name, wanted.wall_seconds);
    result.stages.push_back({name, false, reason, wanted.wall_seconds});
    records[step->stage] = wanted;
    if (step->stage == Stage::kReport) result.report_html = (fs::path(dir) / "report.html").string();
  }
  result.processed_dir = ctx.processed_dir;
  result.wall_seconds = SecondsSince(start);
  progress.Done(result.wall_seconds);
  return result;
}

}  // namespace swimcap::processing::pipeline
