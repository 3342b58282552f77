// Stage "timing": every camera's frames.csv and the nodes' clock-sync samples -> frame
// sets (the nearest field of every camera at each output instant) and the timing report.
//
// Outputs in processed/timing/:
//   frame_sets.csv  set,instant_ns,<cam>_frame,<cam>_field,<cam>_residual_ns,... (rig names)
//   cameras.csv     camera,node,fields,dropped_frames,phase_ms,mean_abs_residual_ms,
//                   max_abs_residual_ms,missing_sets,displaced_sets,clock
//   field_times.csv camera,frame,field,session_ns   every field's refitted session time
//   report.txt      the table `swimcap-process timing` prints
#include <filesystem>
#include <fstream>
#include <map>

#include <fmt/format.h>

#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline_internal.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out.flush()) throw InputError(path.string(), "", "write failed");
}

timing::TimingOptions Options(const StageContext& ctx) {
  timing::TimingOptions o;
  o.field_interval = ctx.options->timing.field_interval;
  o.max_residual = ctx.options->timing.max_residual;
  o.refit_clocks = ctx.options->timing.refit_clocks;
  o.Check();
  return o;
}

}  // namespace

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
  }
  return in;
}

nlohmann::json RunTiming(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kTiming);
  const timing::TimingOptions options = Options(ctx);
  ctx.progress->StageStart("timing", static_cast<std::int64_t>(ctx.cameras.size()), "cameras");
  // Per node, then renamed to rig names and put in rig order.
  std::map<std::string, std::vector<timing::CameraTimeline>> by_node;
  for (const TakeCamera& c : ctx.cameras)
    if (!by_node.count(c.node_dir)) by_node[c.node_dir] = timing::ReadTakeTimelines(c.node_dir);
  std::vector<timing::CameraTimeline> timelines;
  std::vector<std::string> nodes;
  for (const TakeCamera& c : ctx.cameras) {
    bool found = false;
    for (const timing::CameraTimeline& t : by_node[c.node_dir]) {
      if (t.name != c.camera) continue;
      timelines.push_back(t);
      timelines.back().name = c.rig_name;
      found = true;
      break;
    }
    if (!found) throw StageFailure("timing", c.rig_name, -1, "camera " + c.camera + " has no timeline in " + c.manifest);
    nodes.push_back(c.node);
    ctx.progress->Advance();
  }
  timing::TimingResult result = timing::BuildFrameSets(timelines, options);
  // The window ([timing] start, duration), renumbered from 0.
  const TimingStageOptions& window = ctx.options->timing;
  if ((window.start.count() > 0 || window.duration.count() > 0) && !result.sets.empty()) {
    const SessionTime from = result.sets.front().instant + window.start;
    std::vector<timing::FrameSet> kept;
    for (const timing::FrameSet& s : result.sets) {
      if (s.instant < from) continue;
      if (window.duration.count() > 0 && !(s.instant < from + window.duration)) break;
      kept.push_back(s);
      kept.back().index = static_cast<std::int64_t>(kept.size()) - 1;
    }
    if (kept.empty())
      throw StageFailure("timing", "", -1,
                         fmt::format("[timing] start {} ms is beyond the take's {} frame sets", ToMilliseconds(window.start),
                                     result.sets.size()));
    result.sets = std::move(kept);
  }

  WriteText(dir / "frame_sets.csv", timing::FrameSetsCsv(timelines, result));
  WriteText(dir / "report.txt", timing::FormatReport(result));
  std::string cams =
      "camera,node,fields,dropped_frames,phase_ms,mean_abs_residual_ms,max_abs_residual_ms,missing_sets,displaced_sets,"
      "clock\n";
  nlohmann::json summary;
  summary["sets"] = result.sets.size();
  summary["first_instant_ns"] = result.sets.empty() ? 0 : result.sets.front().instant.ns();
  summary["cameras"] = nlohmann::json::array();
  for (std::size_t i = 0; i < result.cameras.size(); ++i) {
    const timing::CameraTimingReport& r = result.cameras[i];
    std::string clock = r.clock;
    for (char& ch : clock)
      if (ch == ',') ch = ';';
    cams += fmt::format("{},{},{},{},{:.4f},{:.4f},{:.4f},{},{},{}\n", r.name, nodes[i], r.fields, r.dropped_frames,
                        ToMilliseconds(r.phase), ToMilliseconds(r.mean_abs_residual),
                        ToMilliseconds(r.max_abs_residual), r.missing_sets, r.displaced_sets, clock);
    summary["cameras"].push_back({{"camera", r.name},
                                  {"node", nodes[i]},
                                  {"fields", r.fields},
                                  {"dropped_frames", r.dropped_frames},
                                  {"phase_ms", ToMilliseconds(r.phase)},
                                  {"mean_abs_residual_ms", ToMilliseconds(r.mean_abs_residual)},
                                  {"max_abs_residual_ms", ToMilliseconds(r.max_abs_residual)},
                                  {"missing_sets", r.missing_sets},
                                  {"displaced_sets", r.displaced_sets},
                                  {"clock", r.clock}});
  }
  WriteText(dir / "cameras.csv", cams);
  std::string fields = "camera,frame,field,session_ns\n";
  for (const timing::CameraTimeline& t : timelines)
    for (const timing::FieldTime& f : timing::FieldTimes(t, options))
      fields += fmt::format("{},{},{},{}\n", t.name, f.frame, f.field, f.time.ns());
  WriteText(dir / "field_times.csv", fields);
  ctx.progress->Log(fmt::format("{} frame sets every {} ms over {} cameras", result.sets.size(),
                                ToMilliseconds(options.field_interval), timelines.size()));
  return summary;
}

}  // namespace swimcap::processing::pipeline
