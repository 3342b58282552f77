// CLI of the track stage: `swimcap-process track`. Flags map onto TrackStageOptions /
// IcpOptions (defaults shown by --help).
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/camera.h"
#include "processing/io/input_error.h"
#include "processing/track/track_stage.h"

namespace swimcap::processing {
namespace track {
namespace {

struct TrackCli {
  std::string frames, matching = "symmetric", volume, rig;
  double trunk_bend_deg = 15;
  TrackStageOptions options;
};

void Run(TrackCli& cli) {
  TrackStageOptions& o = cli.options;
  if (!cli.frames.empty()) {
    int a = -1, b = -1;
    char colon = 0, extra = 0;
    if (std::sscanf(cli.frames.c_str(), "%d%c%d%c", &a, &colon, &b, &extra) != 3 || colon != ':')
      throw OptionsError("--frames", "expected FIRST:LAST, got '" + cli.frames + "'");
    o.first_frame = a, o.last_frame = b;
  }
  if (!cli.volume.empty() && !cli.rig.empty()) throw OptionsError("--volume", "give --volume or --rig, not both");
  if (!cli.volume.empty()) {
    const std::vector<double> v = ParseNumberList(cli.volume, "--volume");
    if (v.size() != 6) throw OptionsError("--volume", "expected minx,miny,minz,maxx,maxy,maxz");
    o.volume = Eigen::AlignedBox3d(Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5]));
  }
  if (!cli.rig.empty()) {
    Result<Rig> rig = ReadRigFile(cli.rig);
    if (!rig) throw InputError(cli.rig, "", rig.error().message);
    if (!rig->volume) throw InputError(cli.rig, "volume", "the rig has no volume (give --volume)");
    o.volume = *rig->volume;
  }
  if (!(cli.trunk_bend_deg >= 0 && cli.trunk_bend_deg <= 90))
    throw OptionsError("--trunk-bend-limit", "must be in [0, 90] deg");
  o.icp.trunk_bend_limit = cli.trunk_bend_deg * std::numbers::pi / 180;
  if (cli.matching == "symmetric") o.icp.matching = ::swimcap::track::Matching::kSymmetric;
  else if (cli.matching == "data-to-model") o.icp.matching = ::swimcap::track::Matching::kDataToModel;
  else if (cli.matching == "model-to-data") o.icp.matching = ::swimcap::track::Matching::kModelToData;
  else throw OptionsError("--matching", "expected symmetric, data-to-model or model-to-data, got '" + cli.matching + "'");
  const TrackStageSummary s = RunTrackStage(o, stderr);
  std::printf("track: %d frames -> %s (poses.csv, joints.csv, fit.csv, track.csv); %.1f ms/frame (%.1f frames/s), "
              "mean residual %.2f mm, %d frames with a segment out of view (%d re-acquisition searches, %d "
              "accepted)%s\n",
              s.frames, o.out_dir.c_str(), s.mean_ms_per_frame, 1e3 / std::max(s.mean_ms_per_frame, 1e-9),
              s.mean_rms_mm, s.out_of_view, s.reacquire_searches, s.reacquired,
              s.diverged ? (", " + std::to_string(s.diverged) + " FRAMES WITH A LOST SEGMENT (see fit.csv)").c_str() : "");
}

}  // namespace
}  // namespace track

void RegisterTrackCommands(CLI::App& app) {
  auto cli = std::make_shared<track::TrackCli>();
  track::TrackStageOptions& o = cli->options;
  CLI::App* cmd = app.add_subcommand("track", "Articulated ICP of the body model to the hull point sets: segment poses, "
                                              "joint centres, residuals and lost-fit flags per frame");
  cmd->add_option("--hulls", o.hulls_dir, "Hull stage output folder (frame_NNNNNN.points.ply)")->required();
  cmd->add_option("--out,-o", o.out_dir, "Output folder")->required();
  cmd->add_option("--model", o.model_path, "Body model joints file (JSON); default: the 1.80 m humanoid");
  cmd->add_option("--chain", o.chain, "swim-right, swim-left, gait or full")->capture_default_str();
  cmd->add_option("--init", o.init_pose_path,
                  "First-frame pose CSV (segment,rx,ry,rz,tx,ty,tz; the sim's segments.csv works); default: automatic");
  cmd->add_option("--frames", cli->frames, "Only frames FIRST:LAST");
  cmd->add_option("--workers", o.workers, "Threads (0 = hardware threads)")->capture_default_str();
  cmd->add_option("--data-spacing", o.data_spacing, "Thin hull points to one per cell of this grid, m (0 = all)")
      ->capture_default_str();
  cmd->add_option("--matching", cli->matching, "symmetric, data-to-model or model-to-data")->capture_default_str();
  cmd->add_option("--iterations", o.icp.max_iterations, "Correspondence updates per frame")->capture_default_str();
  cmd->add_option("--convergence", o.icp.convergence_translation,
                  "Stop a frame's fit when an iteration moves no segment more than this, m")
      ->capture_default_str();
  cmd->add_option("--coarse-stride", o.icp.coarse_stride,
                  "Early iterations use every Nth point until they move less than 1 mm (1 = all)")
      ->capture_default_str();
  cmd->add_option("--max-distance", o.icp.max_distance, "Correspondences farther apart are dropped, m")
      ->capture_default_str();
  cmd->add_option("--rotation-weight", o.icp.rotation_weight, "LM weight of rotational DOF, m/rad")->capture_default_str();
  cmd->add_option("--slip", o.icp.translation_limit, "Joint translation limit, m")->capture_default_str();
  cmd->add_option("--shoulder-slip", o.icp.shoulder_translation_limit, "Shoulder translation limit, m")
      ->capture_default_str();
  cmd->add_flag("--joint-limits,!--no-joint-limits", o.icp.joint_angle_limits, "Clinical joint-angle limits")
      ->capture_default_str();
  cmd->add_option("--motion-prior", o.motion_prior,
                  "Swim chains: weight per squared radian of the elbow's and wrist's turn away from the fit's "
                  "start (the constant-velocity prediction, or a re-acquisition's template posture; 0 = none)")
      ->capture_default_str();
  cmd->add_option("--lost-rms", o.icp.lost_rms, "A segment lost its fit above this residual RMS, m")
      ->capture_default_str();
  cmd->add_option("--hand-lost-rms", o.hand_lost_rms,
                  "Swim chains: the tracked hand lost its fit above this residual RMS, m (0 = --lost-rms)")
      ->capture_default_str();
  cmd->add_flag("--out-of-view,!--no-out-of-view", o.tracker.out_of_view,
                "Segments no data reaches are flagged out of view, not fitted, and re-acquired when seen again")
      ->capture_default_str();
  cmd->add_flag("--proximal-root,!--chain-root", o.tracker.proximal_root,
                "Fit with the chain re-rooted at its segment nearest the model root (the torso for swim chains)")
      ->capture_default_str();
  cmd->add_flag("--match-pelvis-head,!--no-match-pelvis-head", o.match_pelvis_head,
                "Swim chains: also match the pelvis and head (rigid with the torso)")
      ->capture_default_str();
  cmd->add_flag("--pelvis-head-joints,!--rigid-pelvis-head", o.pelvis_head_joints,
                "Swim chains with --match-pelvis-head: the pelvis and head turn at the lumbar and neck joints")
      ->capture_default_str();
  cmd->add_option("--start-check-frame", o.start_check_frame,
                  "Automatic start: start again at this frame of the range and, when that start puts the torso "
                  "elsewhere and explains the data better, track the frames before it backward from there (0 = off)")
      ->capture_default_str();
  cmd->add_option("--trunk-bend-limit", cli->trunk_bend_deg,
                  "Lumbar and neck flexion and lateral bending limit, deg (the turn about the long axis keeps the model's range)")
      ->capture_default_str();
  cmd->add_option("--midline-crossing", o.midline_crossing,
                  "Swim chains: the arm's elbow and wrist may cross the torso's midline by this much, m (< 0 = any)")
      ->capture_default_str();
  cmd->add_option("--min-elbow-angle", o.min_elbow_angle,
                  "Swim chains: the tightest the elbow may fold, deg between upper arm and forearm (180 = straight)")
      ->capture_default_str();
  cmd->add_option("--min-visible-points", o.tracker.min_visible_points,
                  "A chain segment with fewer data points is out of view")
      ->capture_default_str();
  cmd->add_option("--reacquire-screen-iterations", o.tracker.reacquire_screen_iterations,
                  "Re-acquisition: a short fit of this many iterations from each template start, and only the "
                  "--reacquire-candidates best fitted in full (0 = every start in full)")
      ->capture_default_str();
  cmd->add_option("--reacquire-candidates", o.tracker.reacquire_candidates, "See --reacquire-screen-iterations")
      ->capture_default_str();
  cmd->add_option("--reacquire-prescreen", o.tracker.reacquire_prescreen,
                  "Re-acquisition: only this many starts, those whose re-placed segments lie nearest the data the "
                  "visible body leaves unexplained, are screened (0 = every start)")
      ->capture_default_str();
  cmd->add_option("--reacquire-backoff", o.tracker.reacquire_backoff,
                  "After a re-acquisition search that returned nothing, this many frames search again only when "
                  "the unexplained data grew by --reacquire-growth or the out-of-view segments changed (0 = every frame)")
      ->capture_default_str();
  cmd->add_option("--reacquire-growth", o.tracker.reacquire_growth, "See --reacquire-backoff, >= 1")
      ->capture_default_str();
  cmd->add_option("--max-outside", o.tracker.max_outside_fraction,
                  "A chain segment with more of its surface outside the carving box (--volume) is out of view, (0, 1]")
      ->capture_default_str();
  cmd->add_option("--volume", cli->volume,
                  "The hulls' carving box minx,miny,minz,maxx,maxy,maxz, m: hull points near its faces (caps) are "
                  "dropped and the model is not matched outside it (default: none)");
  cmd->add_option("--rig", cli->rig, "Take the carving box from this rig file's volume (as the hull stage does)");
  cmd->add_option("--volume-margin", o.volume_margin, "Margin inside the carving box's faces, m")->capture_default_str();
  cmd->add_option("--model-density", o.model_sampling.points_per_square_metre, "Model surface points per m^2")
      ->capture_default_str();
  cmd->callback([cli] { track::Run(*cli); });
}

}  // namespace swimcap::processing
