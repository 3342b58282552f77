#include "processing/pipeline/pipeline_options.h"

#include <filesystem>

#include "common/config.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

std::string Resolve(const std::string& base_dir, const std::string& path) {
  if (path.empty()) return path;
  const fs::path p(path);
  if (p.is_absolute() || base_dir.empty()) return p.lexically_normal().string();
  return (fs::path(base_dir) / p).lexically_normal().string();
}

PipelineOptions Read(config::ConfigReader& reader, const std::string& base_dir) {
  PipelineOptions o;
  o.source = reader.source_name();
  using config::Range;

  config::ConfigTable take = reader.RequireTable("take");
  o.take.rig = Resolve(base_dir, take.Require<std::string>("rig"));
  o.take.empty = Resolve(base_dir, take.Require<std::string>("empty"));
  o.take.camera_names = take.GetStringMap("cameras");

  config::ConfigTable timing = reader.Table("timing");
  o.timing.field_interval = timing.Get<Duration>("field_interval", o.timing.field_interval,
                                                 {Milliseconds(1), Seconds(1)});
  o.timing.max_residual = timing.Get<Duration>("max_residual", o.timing.max_residual,
                                               {Microseconds(100), Seconds(1)});
  o.timing.refit_clocks = timing.Get<bool>("refit_clocks", o.timing.refit_clocks);
  o.timing.start = timing.Get<Duration>("start", o.timing.start, {Duration(0), {}});
  o.timing.duration = timing.Get<Duration>("duration", o.timing.duration, {Duration(0), {}});

  config::ConfigTable fields = reader.Table("fields");
  o.fields.mode = fields.GetEnum("mode", o.fields.mode, {{"bob", FieldMode::kBob}, {"weave", FieldMode::kWeave}});
  o.fields.filter = fields.GetEnum<std::string>("filter", o.fields.filter, {{"yadif", "yadif"}, {"bwdif", "bwdif"}});
  o.fields.workers = fields.Get<int>("workers", o.fields.workers, {1, 64});
  o.fields.pictures =
      fields.GetEnum<std::string>("pictures", o.fields.pictures, {{"report", "report"}, {"all", "all"}});

  config::ConfigTable segment = reader.Table("segment");
  o.segment.workers = segment.Get<int>("workers", o.segment.workers, {1, 64});
  o.segment.field_native = segment.Get<bool>("field_native", o.segment.field_native);
  o.segment.empty_frames = segment.Get<int>("empty_frames", o.segment.empty_frames, {1, 100000});
  o.segment.var_threshold = segment.Get<double>("var_threshold", o.segment.var_threshold, {1.0, 1000.0});
  o.segment.closing_radius = segment.Get<int>("closing_radius", o.segment.closing_radius, {0, 50});
  o.segment.min_blob_area = segment.Get<int>("min_blob_area", o.segment.min_blob_area, {0, 1000000});
  o.segment.edge_refine = segment.Get<bool>("edge_refine", o.segment.edge_refine);
  o.segment.modes = segment.GetStringMap("modes");
  for (const auto& [camera, mode] : o.segment.modes) {
    if (mode != "lateral" && mode != "bottom" && mode != "ir")
      segment.Fail("modes." + camera, "expected lateral, bottom or ir, got '" + mode + "'");
  }

  config::ConfigTable hull = reader.Table("hull");
  o.hull.voxel = hull.Get<double>("voxel", o.hull.voxel, {0.001, 0.2});
  o.hull.min_agree = hull.Get<int>("min_agree", o.hull.min_agree, {0, 64});
  o.hull.min_views = hull.Get<int>("min_views", o.hull.min_views, {1, 64});
  o.hull.roi_margin = hull.Get<double>("roi_margin", o.hull.roi_margin, {0.0, 2.0});
  o.hull.threads = hull.Get<int>("threads", o.hull.threads, {1, 64});
  o.hull.smooth = hull.Get<int>("smooth", o.hull.smooth, {0, 100});
  o.hull.keep_largest = hull.Get<bool>("keep_largest", o.hull.keep_largest);
  o.hull.rule = hull.GetEnum<std::string>("rule", o.hull.rule, {{"centre", "centre"}, {"footprint", "footprint"}});

  config::ConfigTable track = reader.Table("track");
  o.track.chain = track.GetEnum<std::string>(
      "chain", o.track.chain,
      {{"swim-right", "swim-right"}, {"swim-left", "swim-left"}, {"gait", "gait"}, {"full", "full"}});
  o.track.init = track.Get<std::string>("init", o.track.init);
  if (o.track.init != "truth" && o.track.init != "auto") o.track.init = Resolve(base_dir, o.track.init);
  o.track.samples_per_m2 = track.Get<double>("samples_per_m2", o.track.samples_per_m2, {100.0, 100000.0});
  o.track.max_iterations = track.Get<int>("max_iterations", o.track.max_iterations, {1, 1000});
  o.track.threads = track.Get<int>("threads", o.track.threads, {1, 64});
  o.track.match_pelvis_head = track.Get<bool>("match_pelvis_head", o.track.match_pelvis_head);
  o.track.pelvis_head_joints = track.Get<bool>("pelvis_head_joints", o.track.pelvis_head_joints);
  o.track.reacquire_backoff = track.Get<int>("reacquire_backoff", o.track.reacquire_backoff, {0, 1000});
  o.track.reacquire_prescreen = track.Get<int>("reacquire_prescreen", o.track.reacquire_prescreen, {0, 1000});
  o.track.midline_crossing = track.Get<double>("midline_crossing", o.track.midline_crossing, {-1.0, 2.0});
  o.track.min_elbow_angle = track.Get<double>("min_elbow_angle", o.track.min_elbow_angle, {0.0, 179.0});

  config::ConfigTable kinematics = reader.Table("kinematics");
  o.kinematics.cutoff_hz = kinematics.Get<double>("cutoff_hz", o.kinematics.cutoff_hz, {0.0, 100.0});

  config::ConfigTable truth = reader.Table("truth");
  o.truth.dir = Resolve(base_dir, truth.Get<std::string>("dir", ""));
  o.truth.motion = truth.GetEnum<std::string>("motion", o.truth.motion,
                                              {{"crawl", "crawl"}, {"gait", "gait"}, {"ball", "ball"}});
  o.truth.iou_every = truth.Get<int>("iou_every", o.truth.iou_every, {1, 100000});
  o.truth.camera_names = truth.GetStringMap("cameras");
  if (o.track.init == "truth" && o.truth.dir.empty())
    track.Fail("init", "'truth' needs [truth] dir (or give a posture file)");

  config::ConfigTable report = reader.Table("report");
  o.report.title = report.Get<std::string>("title", o.report.title);
  o.report.overlays = report.Get<int>("overlays", o.report.overlays, {0, 20});
  return o;
}

}  // namespace

const char* StageName(Stage stage) {
  switch (stage) {
    case Stage::kTiming: return "timing";
    case Stage::kTruth: return "truth";
    case Stage::kFields: return "fields";
    case Stage::kSegment: return "segment";
    case Stage::kHull: return "hull";
    case Stage::kTrack: return "track";
    case Stage::kKinematics: return "kinematics";
    case Stage::kEvaluate: return "evaluate";
    case Stage::kReport: return "report";
  }
  return "?";
}

std::optional<Stage> ParseStage(std::string_view name) {
  for (Stage s : kAllStages)
    if (name == StageName(s)) return s;
  return std::nullopt;
}

PipelineOptions ParsePipelineConfig(std::string_view text, const std::string& source, const std::string& base_dir) {
  auto reader = config::ConfigReader::FromString(text, source);
  if (!reader) throw InputError("", "", reader.error().message);
  PipelineOptions options = Read(*reader, base_dir);
  if (Status st = reader->Finish(); !st) throw InputError("", "", st.error().message);
  return options;
}

PipelineOptions ReadPipelineConfig(const std::string& path) {
  auto reader = config::ConfigReader::FromFile(path);
  if (!reader) throw InputError("", "", reader.error().message);
  const std::string base = fs::absolute(fs::path(path)).parent_path().string();
  PipelineOptions options = Read(*reader, base);
  if (Status st = reader->Finish(); !st) throw InputError("", "", st.error().message);
  return options;
}

}  // namespace swimcap::processing::pipeline
