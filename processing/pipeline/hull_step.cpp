// Stage "hull": processing/hull RunHullStage over the segment stage's masks (frame number =
// frame set; with [segment] field_native its fields.csv is the field table: each mask is
// carved with the camera model of the field it holds). Outputs in processed/hull/: frame_NNNNNN.ply, frame_NNNNNN.points.ply,
// hull.csv (docs/processing.md "hull") without its carve_ms/mesh_ms columns: those are
// wall times, different on every run, and the hull's outputs are what the digests of
// track and later stages hold; they go into the stage record's summary instead.
#include <filesystem>

#include "processing/io/input_error.h"
#include "processing/pipeline/captured_log.h"
#include "processing/pipeline/stage_options.h"

namespace swimcap::processing::pipeline {

nlohmann::json HullOptionsJson(const StageContext& ctx) {
  const HullStageOptions& h = ctx.options->hull;
  return {{"voxel", h.voxel},   {"min_agree", h.min_agree}, {"min_views", h.min_views}, {"roi_margin", h.roi_margin},
          {"smooth", h.smooth}, {"keep_largest", h.keep_largest}, {"rule", h.rule}};
}

std::vector<std::string> HullInputs(const StageContext& ctx) { return {ctx.options->take.rig}; }

hull::HullStageOptions HullStageOptionsFor(const StageContext& ctx) {
  const HullStageOptions& h = ctx.options->hull;
  hull::HullStageOptions o;
  o.rig_path = ctx.options->take.rig;
  o.silhouettes_dir = ctx.StageDir(Stage::kSegment);
  o.out_dir = ctx.StageDir(Stage::kHull);
  o.hull.voxel_size = h.voxel;
  o.hull.min_agree = h.min_agree;
  o.hull.min_views = h.min_views;
  o.hull.roi_margin = h.roi_margin;
  o.hull.threads = h.threads;
  if (h.rule == "centre") o.hull.rule = hull::OccupancyRule::kCentre;
  else if (h.rule == "footprint") o.hull.rule = hull::OccupancyRule::kFootprint;
  else throw OptionsError("hull.rule", "expected centre or footprint, got '" + h.rule + "'");
  o.surface.smoothing_iterations = h.smooth;
  o.keep_largest_component = h.keep_largest;
  // Rig cameras the take does not have are left out of the carving.
  for (const CameraModel& m : ctx.rig.cameras) {
    bool in_take = false;
    for (const TakeCamera& c : ctx.cameras) in_take = in_take || c.rig_name == m.name;
    if (!in_take) o.hull.exclude_cameras.push_back(m.name);
  }
  // Field-native masks: carved with each field's camera model (segment/fields.csv).
  if (ctx.options->segment.field_native)
    o.field_table = (std::filesystem::path(o.silhouettes_dir) / "fields.csv").string();
  o.first_frame = static_cast<int>(ctx.first_set);
  o.last_frame = static_cast<int>(ctx.last_set);
  o.Check();
  return o;
}

nlohmann::json RunHull(StageContext& ctx) {
  const hull::HullStageOptions o = HullStageOptionsFor(ctx);
  const std::int64_t sets = ctx.last_set - ctx.first_set + 1;
  ctx.progress->StageStart("hull", sets, "hulls");
  hull::HullStageSummary s;
  {
    FileCounter counter(o.out_dir, ".ply", ".points.ply", ctx.progress);
    s = WithCapturedLog(ctx.progress, false, [&](std::FILE* log) { return hull::RunHullStage(o, log); });
  }
  const nlohmann::json times =
      MoveColumnsToSummary((std::filesystem::path(o.out_dir) / "hull.csv").string(), {"carve_ms", "mesh_ms"});
  return {{"frames", s.frames},
          {"mean_carve_ms", s.mean_carve_ms},
          {"mean_mesh_ms", s.mean_mesh_ms},
          {"max_carve_ms", times["carve_ms"]["max"]},
          {"max_mesh_ms", times["mesh_ms"]["max"]},
          {"rule", hull::OccupancyRuleName(o.hull.rule)},
          {"table_mib", static_cast<double>(s.table_bytes) / 1048576.0},
          {"frames_with_empty_hull", s.frames_with_empty_hull}};
}

}  // namespace swimcap::processing::pipeline
