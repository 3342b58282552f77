// Stage "timing": processing/timing RunTimingStage over every camera's frames.csv and the
// nodes' clock-sync samples -> frame sets (the nearest field of every camera at each output
// instant) and the timing report, cameras under their rig names in rig order.
//
// Outputs in processed/timing/ (processing/timing/timing_stage.h):
//   frame_sets.csv  set,instant_ns,<cam>_frame,<cam>_field,<cam>_residual_ns,... (rig names)
//   cameras.csv     camera,fields,dropped_frames,phase_ns,...,clock
//   field_times.csv camera,frame,field,session_ns   every field's refitted session time
//   report.txt      the table `swimcap-process timing` prints
#include <filesystem>
#include <map>

#include <fmt/format.h>

#include "processing/io/input_error.h"
#include "processing/pipeline/stage_options.h"
#include "processing/timing/timing_stage.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

}  // namespace

timing::TimingOptions TimingOptionsFor(const StageContext& ctx) {
  timing::TimingOptions o;
  o.field_interval = ctx.options->timing.field_interval;
  o.max_residual = ctx.options->timing.max_residual;
  o.refit_clocks = ctx.options->timing.refit_clocks;
  o.Check();
  return o;
}

nlohmann::json TimingOptionsJson(const StageContext& ctx) {
  const TimingStageOptions& t = ctx.options->timing;
  nlohmann::json cams = nlohmann::json::object();
  for (const TakeCamera& c : ctx.cameras) cams[c.node + "/" + c.camera] = c.rig_name;
  return {{"field_interval_ns", t.field_interval.count()},
          {"max_residual_ns", t.max_residual.count()},
          {"refit_clocks", t.refit_clocks},
          {"start_ns", t.start.count()},
          {"duration_ns", t.duration.count()},
          {"cameras", cams}};
}

std::vector<std::string> TimingInputs(const StageContext& ctx) {
  std::vector<std::string> in;
  std::map<std::string, bool> manifests;
  for (const TakeCamera& c : ctx.cameras) {
    if (!manifests[c.manifest]) {
      manifests[c.manifest] = true;
      in.push_back(c.manifest);
      const fs::path samples = fs::path(c.node_dir) / "clock_samples.csv";
      if (fs::exists(samples)) in.push_back(samples.string());
    }
    in.push_back(c.frames_csv);
    in.insert(in.end(), c.part_files.begin(), c.part_files.end());
  }
  return in;
}

timing::TimingStageOptions TimingStageOptionsFor(const StageContext& ctx) {
  timing::TimingStageOptions o;
  o.take_dir = ctx.take_dir;
  o.out_dir = ctx.StageDir(Stage::kTiming);
  o.timing = TimingOptionsFor(ctx);
  o.start = ctx.options->timing.start;
  o.duration = ctx.options->timing.duration;
  // Per node, then renamed to rig names and put in rig order.
  std::map<std::string, std::vector<timing::CameraTimeline>> by_node;
  for (const TakeCamera& c : ctx.cameras)
    if (!by_node.count(c.node_dir)) by_node[c.node_dir] = timing::ReadTakeTimelines(c.node_dir);
  for (const TakeCamera& c : ctx.cameras) {
    bool found = false;
    for (const timing::CameraTimeline& t : by_node[c.node_dir]) {
      if (t.name != c.camera) continue;
      o.timelines.push_back(t);
      o.timelines.back().name = c.rig_name;
      found = true;
      break;
    }
    if (!found) throw StageFailure("timing", c.rig_name, -1, "camera " + c.camera + " has no timeline in " + c.manifest);
  }
  o.Check();
  return o;
}

nlohmann::json RunTiming(StageContext& ctx) {
  ctx.progress->StageStart("timing", 1, "steps");
  const timing::TimingStageOptions o = TimingStageOptionsFor(ctx);
  timing::TimingStageSummary s;
  try {
    s = timing::RunTimingStage(o, nullptr);
  } catch (const OptionsError& e) {
    // The window is [timing] start/duration of pipeline.toml.
    throw StageFailure("timing", "", -1, std::string("[timing] ") + e.what());
  }
  ctx.progress->Advance();
  const timing::TimingResult& result = s.result;
  nlohmann::json summary;
  summary["sets"] = result.sets.size();
  summary["first_instant_ns"] = result.sets.empty() ? 0 : result.sets.front().instant.ns();
  summary["cameras"] = nlohmann::json::array();
  for (std::size_t i = 0; i < result.cameras.size(); ++i) {
    const timing::CameraTimingReport& r = result.cameras[i];
    summary["cameras"].push_back({{"camera", r.name},
                                  {"node", i < ctx.cameras.size() ? ctx.cameras[i].node : ""},
                                  {"fields", r.fields},
                                  {"dropped_frames", r.dropped_frames},
                                  {"phase_ms", ToMilliseconds(r.phase)},
                                  {"mean_abs_residual_ms", ToMilliseconds(r.mean_abs_residual)},
                                  {"max_abs_residual_ms", ToMilliseconds(r.max_abs_residual)},
                                  {"missing_sets", r.missing_sets},
                                  {"displaced_sets", r.displaced_sets},
                                  {"clock", r.clock}});
  }
  ctx.progress->Log(fmt::format("{} frame sets every {} ms over {} cameras", result.sets.size(),
                                ToMilliseconds(o.timing.field_interval), s.cameras.size()));
  return summary;
}

}  // namespace swimcap::processing::pipeline
