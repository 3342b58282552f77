// CLI of the hull stage: `swimcap-process hull`. Flags map onto HullStageOptions /
// HullOptions / SurfaceOptions (defaults shown by --help).
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "processing/hull/hull_stage.h"
#include "processing/io/input_error.h"

namespace swimcap::processing {
namespace hull {
namespace {

struct HullCli {
  std::string take, volume, field = "frame", frames, rule = "centre";
  double margin = 0.10;
  HullStageOptions options;
};

void Run(HullCli& cli) {
  HullStageOptions& o = cli.options;
  if (!cli.take.empty()) {
    if (o.rig_path.empty()) o.rig_path = cli.take + "/rig.yaml";
    if (o.silhouettes_dir.empty()) o.silhouettes_dir = cli.take + "/silhouettes";
  }
  if (!cli.volume.empty()) {
    const std::vector<double> v = ParseNumberList(cli.volume, "--volume");
    if (v.size() != 6) throw OptionsError("--volume", "expected minx,miny,minz,maxx,maxy,maxz");
    o.hull.volume = Eigen::AlignedBox3d(Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5]));
  }
  if (cli.field == "frame") o.hull.field = Field::kFrame;
  else if (cli.field == "top") o.hull.field = Field::kTop;
  else if (cli.field == "bottom") o.hull.field = Field::kBottom;
  else throw OptionsError("--field", "expected frame, top or bottom, got '" + cli.field + "'");
  if (cli.rule == "centre") o.hull.rule = OccupancyRule::kCentre;
  else if (cli.rule == "footprint") o.hull.rule = OccupancyRule::kFootprint;
  else throw OptionsError("--rule", "expected centre or footprint, got '" + cli.rule + "'");
  if (!cli.frames.empty()) {
    int a = -1, b = -1;
    char colon = 0, extra = 0;
    if (std::sscanf(cli.frames.c_str(), "%d%c%d%c", &a, &colon, &b, &extra) != 3 || colon != ':')
      throw OptionsError("--frames", "expected FIRST:LAST, got '" + cli.frames + "'");
    o.first_frame = a, o.last_frame = b;
  }
  o.hull.roi_margin = cli.margin;
  const HullStageSummary s = RunHullStage(o, stderr);
  std::printf("hull: %d frames -> %s (PLY meshes, hull.csv); carve %.2f ms/frame, mesh %.2f ms/frame, "
              "tables %.1f MiB%s\n",
              s.frames, o.out_dir.c_str(), s.mean_carve_ms, s.mean_mesh_ms, s.table_bytes / 1048576.0,
              s.frames_with_empty_hull ? ", SOME HULLS EMPTY (see stderr)" : "");
}

}  // namespace
}  // namespace hull

void RegisterHullCommands(CLI::App& app) {
  auto cli = std::make_shared<hull::HullCli>();
  hull::HullStageOptions& o = cli->options;
  CLI::App* cmd = app.add_subcommand("hull", "Visual hulls from silhouettes: voxel carving, marching-cubes PLY meshes, "
                                             "volume and phantom report (hull.csv)");
  cmd->add_option("--take", cli->take, "Take folder with rig.yaml and silhouettes/<camera>/frame_NNNNNN.png");
  cmd->add_option("--rig", o.rig_path, "Rig file (default <take>/rig.yaml)");
  cmd->add_option("--silhouettes", o.silhouettes_dir, "Silhouette folder (default <take>/silhouettes)");
  cmd->add_option("--out,-o", o.out_dir, "Output folder")->required();
  cmd->add_option("--voxel", o.hull.voxel_size, "Voxel edge, metres")->capture_default_str();
  cmd->add_option("--volume", cli->volume,
                  "Volume minx,miny,minz,maxx,maxy,maxz in metres (default: the rig's, else 2.07x1.07x1.40 m)");
  cmd->add_option("--min-agree", o.hull.min_agree,
                  "Cameras that must accept a voxel (0 = all; n-1 survives one bad silhouette)")
      ->capture_default_str();
  cmd->add_option("--min-views", o.hull.min_views, "Cameras that must see a voxel at all")->capture_default_str();
  cmd->add_option("--exclude", o.hull.exclude_cameras, "Cameras to leave out")->delimiter(',');
  cmd->add_option("--rule", cli->rule,
                  "Occupancy rule: centre (the voxel centre's pixel) or footprint (conservative: any pixel of the "
                  "voxel's projected footprint)")
      ->capture_default_str();
  cmd->add_option("--roi-margin", cli->margin,
                  "Follow the subject: carve the previous hull's box grown by this margin (m); 0 = off")
      ->capture_default_str();
  cmd->add_option("--threads", o.hull.threads, "Carving threads")->capture_default_str();
  cmd->add_option("--field", cli->field, "frame, or field-native carving on the top or bottom field")
      ->capture_default_str();
  cmd->add_option("--field-table", o.field_table,
                  "Field-native silhouettes (half height): CSV camera,frame,field (top|bottom|frame) naming each "
                  "silhouette's field")
      ->check(CLI::ExistingFile);
  cmd->add_option("--report-min-views", o.hull.report_min_views,
                  "Report hull voxels seen by fewer cameras than this (0 = all cameras)")
      ->capture_default_str();
  cmd->add_option("--smooth", o.surface.smoothing_iterations, "Taubin smoothing iterations")->capture_default_str();
  cmd->add_option("--frames", cli->frames, "Only frames FIRST:LAST");
  cmd->add_flag("--keep-largest", o.keep_largest_component, "Mesh only the largest connected component");
  cmd->callback([cli] { hull::Run(*cli); });
}

}  // namespace swimcap::processing
