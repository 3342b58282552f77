// CLI of co-registration: `swimcap-process coregister` (static trial -> COREG.json) and
// `swimcap-process coregister apply` (dynamic trial: anatomical angles, vs markers).
#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "processing/io/input_error.h"
#include "processing/kinematics/coregistration_stage.h"

namespace swimcap::processing {

void RegisterCoregisterCommands(CLI::App& app) {
  auto o = std::make_shared<kinematics::CoregisterOptions>();
  auto a = std::make_shared<kinematics::CoregisterApplyOptions>();
  CLI::App* cmd = app.add_subcommand(
      "coregister", "Co-registration with a marker-based system: per segment the fixed transform from the tracked "
                    "(technical) frame to the marker-based anatomical frame, from a static trial seen by both");
  cmd->add_option("--static-track", o->static_track_dir, "Track stage output of the static trial (model.json, poses.csv)");
  cmd->add_option("--static-markers", o->static_markers, "Marker trajectories of the static trial (.trc)");
  cmd->add_option("--marker-map", o->marker_map, "Anatomical frames from markers: TOML [[segment]] tables or CSV");
  cmd->add_option("--out,-o", o->out_path, "Co-registration file to write (JSON)");
  cmd->require_subcommand(0, 1);

  CLI::App* apply = cmd->add_subcommand(
      "apply", "Anatomical joint angles of a dynamic trial through a co-registration file, compared with the "
               "marker-based angles when a .trc is given");
  apply->add_option("--track", a->track_dir, "Track stage output of the dynamic trial")->required();
  apply->add_option("--coregistration", a->coregistration, "COREG.json from `coregister`")->required();
  apply->add_option("--out,-o", a->out_dir, "Output folder")->required();
  apply->add_option("--rate", a->rate_hz, "Frame rate (Hz) when there is no --frame-times");
  apply->add_option("--frame-times", a->frame_times_csv, "CSV with frame (or set) and time_ns columns");
  apply->add_option("--markers", a->markers, "Marker trajectories of the dynamic trial (.trc)");
  apply->add_option("--markers-offset-ns", a->markers_offset_ns, "Marker time minus frame time, ns")
      ->capture_default_str();
  apply->callback([a] {
    const auto s = kinematics::RunCoregisterApply(*a, stderr);
    std::printf("coregister apply: %d frames -> %s (anatomical_angles.csv%s)\n", s.frames, a->out_dir.c_str(),
                a->markers.empty() ? "" : ", marker_angles.csv, angle_comparison.csv");
  });
  cmd->callback([o, apply] {
    if (apply->parsed()) return;
    const auto report = kinematics::RunCoregister(*o, stderr);
    std::printf("coregister: %zu segments -> %s\n", report.size(), o->out_path.c_str());
  });
}

}  // namespace swimcap::processing
