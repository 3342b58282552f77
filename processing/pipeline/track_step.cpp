// Stages "track" and "kinematics": processing/track RunTrackStage over the hull point sets
// (frame = frame set) and processing/kinematics RunKinematicsStage over its poses, with the
// frame-set instants as frame times (scene time with [truth], so the comparison with the
// true joint centres needs no offset; else time since the first frame set).
#include <filesystem>
#include <fstream>
#include <map>

#include <fmt/format.h>

#include "processing/hull/carver.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/kinematics/kinematics_stage.h"
#include "processing/pipeline/captured_log.h"
#include "processing/pipeline/pipeline_internal.h"
#include "processing/track/track_stage.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

std::string InitPose(const StageContext& ctx) {
  const std::string& init = ctx.options->track.init;
  if (init == "auto") return "";
  if (init == "truth") return (fs::path(ctx.StageDir(Stage::kTruth)) / "segments.csv").string();
  return init;
}

// The box the hull stage carved in (hull_step.cpp: the rig's volume, else the reference
// volume): the tracker drops the hulls' caps on its faces and does not match the model
// outside it.
Eigen::AlignedBox3d TrackVolume(const StageContext& ctx) {
  return ctx.rig.volume ? *ctx.rig.volume : hull::ReferenceVolume();
}

}  // namespace

nlohmann::json TrackOptionsJson(const StageContext& ctx) {
  const TrackStageOptions& t = ctx.options->track;
  const Eigen::AlignedBox3d v = TrackVolume(ctx);
  const track::TrackStageOptions defaults;
  return {{"chain", t.chain}, {"init", t.init}, {"samples_per_m2", t.samples_per_m2},
          {"max_iterations", t.max_iterations}, {"match_pelvis_head", t.match_pelvis_head},
          {"pelvis_head_joints", t.pelvis_head_joints},
          {"reacquire_backoff", t.reacquire_backoff}, {"reacquire_prescreen", t.reacquire_prescreen},
          {"midline_crossing", t.midline_crossing},
          {"min_elbow_angle", t.min_elbow_angle},
          // Not pipeline keys, the track stage's defaults: a record made before them is redone.
          {"start_check_frame", defaults.start_check_frame}, {"start_check_step", defaults.start_check_step},
          {"hand_lost_rms", defaults.hand_lost_rms}, {"motion_prior", defaults.motion_prior},
          {"volume", {v.min().x(), v.min().y(), v.min().z(), v.max().x(), v.max().y(), v.max().z()}}};
}

std::vector<std::string> TrackInputs(const StageContext& ctx) {
  const std::string init = InitPose(ctx);
  if (init.empty() || ctx.options->track.init == "truth") return {};  // truth: through the upstream digest
  return {init};
}

nlohmann::json RunTrack(StageContext& ctx) {
  const TrackStageOptions& t = ctx.options->track;
  track::TrackStageOptions o;
  o.hulls_dir = ctx.StageDir(Stage::kHull);
  o.out_dir = ctx.StageDir(Stage::kTrack);
  o.chain = t.chain;
  o.init_pose_path = InitPose(ctx);
  o.first_frame = static_cast<int>(ctx.first_set);
  o.last_frame = static_cast<int>(ctx.last_set);
  o.workers = t.threads;
  o.icp.max_iterations = t.max_iterations;
  o.model_sampling.points_per_square_metre = t.samples_per_m2;
  o.volume = TrackVolume(ctx);
  o.match_pelvis_head = t.match_pelvis_head;
  o.pelvis_head_joints = t.pelvis_head_joints;
  o.tracker.reacquire_backoff = t.reacquire_backoff;
  o.tracker.reacquire_prescreen = t.reacquire_prescreen;
  o.midline_crossing = t.midline_crossing;
  o.min_elbow_angle = t.min_elbow_angle;
  o.Check();
  ctx.progress->StageStart("track", ctx.last_set - ctx.first_set + 1, "frames");
  const track::TrackStageSummary s =
      WithCapturedLog(ctx.progress, true, [&](std::FILE* log) { return track::RunTrackStage(o, log); });
  // Non-finite poses would only fail later stages with a parse error; name them here.
  {
    const fs::path poses = fs::path(o.out_dir) / "poses.csv";
    std::ifstream in(poses);
    std::string line;
    int line_no = 0;
    while (std::getline(in, line)) {
      ++line_no;
      if (line.find("nan") == std::string::npos && line.find("inf") == std::string::npos) continue;
      const std::string frame = line.substr(0, line.find(','));
      const std::string rest = line.substr(line.find(',') + 1);
      throw StageFailure("track", "", std::stoll(frame),
                         fmt::format("the tracker gave a non-finite pose of segment {} ({}: line {})",
                                     rest.substr(0, rest.find(',')), poses.string(), line_no));
    }
  }
  // track.csv's per-frame wall time ("ms") would change the outputs' digest on every run
  // (kinematics and later would never be skipped): it goes into the record instead.
  const nlohmann::json times = MoveColumnsToSummary((fs::path(o.out_dir) / "track.csv").string(), {"ms"});
  return {{"frames", s.frames},
          {"diverged", s.diverged},
          {"mean_rms_mm", s.mean_rms_mm},
          {"reacquire_searches", s.reacquire_searches},
          {"reacquired", s.reacquired},
          {"mean_ms_per_frame", s.mean_ms_per_frame},
          {"max_ms_per_frame", times["ms"]["max"]}};
}

nlohmann::json KinematicsOptionsJson(const StageContext& ctx) {
  const KinematicsStageOptions& k = ctx.options->kinematics;
  return {{"cutoff_hz", k.cutoff_hz}, {"truth", ctx.has_truth}};
}

std::vector<std::string> KinematicsInputs(const StageContext&) { return {}; }

nlohmann::json RunKinematics(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kKinematics);
  const FrameSetTable sets = ReadFrameSets((fs::path(ctx.StageDir(Stage::kTiming)) / "frame_sets.csv").string());
  if (sets.sets.empty()) throw StageFailure("kinematics", "", -1, "no frame sets");
  // Frame times: scene time with [truth] (set_times.csv), else time since the first set.
  std::map<std::int64_t, std::int64_t> time_of;
  std::string reference;
  if (ctx.has_truth) {
    const std::string path = (fs::path(ctx.StageDir(Stage::kTruth)) / "set_times.csv").string();
    const CsvTable t = ReadCsvFile(path, {"set", "instant_ns", "scene_time_ns", "latency_ns"});
    for (const CsvRecord& r : t.records) time_of[std::stoll(t.Text(r, 0))] = std::stoll(t.Text(r, 2));
    reference = (fs::path(ctx.StageDir(Stage::kTruth)) / "joints.csv").string();
  } else {
    for (const timing::FrameSet& s : sets.sets) time_of[s.index] = s.instant.ns() - sets.sets.front().instant.ns();
  }
  std::string times = "set,time_ns\n";
  for (const auto& [set, t] : time_of) times += fmt::format("{},{}\n", set, t);
  {
    std::ofstream out(dir / "frame_times.csv");
    out << times;
    if (!out.flush()) throw InputError((dir / "frame_times.csv").string(), "", "write failed");
  }
  kinematics::KinematicsStageOptions o;
  o.track_dir = ctx.StageDir(Stage::kTrack);
  o.out_dir = dir.string();
  o.frame_times_csv = (dir / "frame_times.csv").string();
  o.cutoff_hz = ctx.options->kinematics.cutoff_hz;
  o.reference_path = reference;
  o.Check();
  ctx.progress->StageStart("kinematics", 1, "steps");
  const kinematics::KinematicsStageSummary s =
      WithCapturedLog(ctx.progress, false, [&](std::FILE* log) { return kinematics::RunKinematicsStage(o, log); });
  ctx.progress->Advance();
  nlohmann::json rmse = nlohmann::json::object();
  for (const auto& [joint, v] : s.joint_rmse) rmse[joint] = v;
  return {{"frames", s.frames},
          {"joints", s.joints},
          {"phase_markers", s.phase_markers},
          {"overall_rmse_m", s.overall_rmse},
          {"joint_rmse_m", rmse}};
}

}  // namespace swimcap::processing::pipeline
