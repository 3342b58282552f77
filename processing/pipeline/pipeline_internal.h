// Internal to processing/pipeline: the take as the stages see it and the stage steps.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/camera.h"
#include "processing/pipeline/pipeline.h"
#include "processing/pipeline/stage_record.h"
#include "processing/timing/frame_sets.h"

namespace swimcap::processing::pipeline {

/// One camera of the take.
struct TakeCamera {
  std::string node_dir;  ///< folder with the node's manifest.json
  std::string node;      ///< node folder name
  std::string camera;    ///< camera name in the manifest
  std::string rig_name;  ///< name in the rig (pipeline.toml [take.cameras] or the camera's)
  std::vector<std::string> media_files;  ///< absolute
  std::string frames_csv;                ///< absolute
  std::string manifest;                  ///< absolute
  /// A node restarted during the take: its part folders' manifest, frames.csv and media
  /// files of this camera (absolute; the readers take them as one camera, take_parts.h).
  std::vector<std::string> part_files;
};

/// Node folders of a take: the folder itself when it holds manifest.json, else its
/// subfolders that do (sorted). Throws InputError when there are none.
std::vector<std::string> NodeFolders(const std::string& take_dir);
/// Every camera of the take with its rig name. Throws InputError (names the manifest) for
/// an unreadable manifest, and when two cameras map to one rig name or a camera is not in
/// `rig` (when given).
std::vector<TakeCamera> ListTakeCameras(const std::string& take_dir, const TakeOptions& options, const Rig* rig);

/// Frame sets as written by the timing stage (frame_sets.csv): per set the instant and per
/// camera (rig order of `camera_names`) the field used.
struct FrameSetTable {
  std::vector<std::string> cameras;  ///< rig names, column order
  std::vector<timing::FrameSet> sets;
};
FrameSetTable ReadFrameSets(const std::string& path);

/// Everything a stage step needs.
struct StageContext {
  std::string take_dir;       ///< absolute
  std::string processed_dir;  ///< TAKE/processed (or a part folder)
  std::string main_processed_dir;  ///< TAKE/processed
  const PipelineOptions* options = nullptr;
  ProgressReporter* progress = nullptr;
  std::int64_t first_set = 0, last_set = -1;  ///< range of this run (after clamping)
  Rig rig;
  std::vector<TakeCamera> cameras;  ///< in rig order
  bool has_truth = false;
  std::vector<std::string> failures;  ///< stages that failed in this run (keep_going)

  std::string StageDir(Stage stage) const;
};

/// A stage: what it depends on (for the record), and the step itself.
struct StageStep {
  Stage stage;
  bool per_frame = false;  ///< honours the frame range (fields, segment, hull)
  /// Options JSON and input files of this run; upstream stages by name.
  nlohmann::json (*options)(const StageContext&) = nullptr;
  std::vector<std::string> (*inputs)(const StageContext&) = nullptr;
  std::vector<Stage> upstream;
  /// Runs the stage into ctx.StageDir(stage); returns its summary figures.
  nlohmann::json (*run)(StageContext&) = nullptr;
};

nlohmann::json TimingOptionsJson(const StageContext&);
std::vector<std::string> TimingInputs(const StageContext&);
nlohmann::json RunTiming(StageContext&);

nlohmann::json TruthOptionsJson(const StageContext&);
std::vector<std::string> TruthInputs(const StageContext&);
nlohmann::json RunTruth(StageContext&);

nlohmann::json FieldsOptionsJson(const StageContext&);
std::vector<std::string> FieldsInputs(const StageContext&);
nlohmann::json RunFields(StageContext&);

nlohmann::json SegmentOptionsJson(const StageContext&);
std::vector<std::string> SegmentInputs(const StageContext&);
nlohmann::json RunSegment(StageContext&);

nlohmann::json HullOptionsJson(const StageContext&);
std::vector<std::string> HullInputs(const StageContext&);
nlohmann::json RunHull(StageContext&);

nlohmann::json TrackOptionsJson(const StageContext&);
std::vector<std::string> TrackInputs(const StageContext&);
nlohmann::json RunTrack(StageContext&);

nlohmann::json KinematicsOptionsJson(const StageContext&);
std::vector<std::string> KinematicsInputs(const StageContext&);
nlohmann::json RunKinematics(StageContext&);

nlohmann::json EvaluateOptionsJson(const StageContext&);
std::vector<std::string> EvaluateInputs(const StageContext&);
nlohmann::json RunEvaluate(StageContext&);

nlohmann::json ReportOptionsJson(const StageContext&);
std::vector<std::string> ReportInputs(const StageContext&);
nlohmann::json RunReport(StageContext&);

/// Stages whose outputs a stage reads (the digests its record holds).
const std::vector<Stage>& UpstreamOf(Stage stage);

/// Frame sets drawn as overlays in the report: `count` spread evenly over the whole
/// take's sets (the timing stage's table, not a part's range, so the parts of a split run
/// write the same pictures as a whole run).
std::vector<std::int64_t> OverlaySets(const FrameSetTable& sets, int count);
/// Cameras drawn in the overlays: the first and the last in rig order.
std::vector<const TakeCamera*> OverlayCameras(const StageContext& ctx);

/// Removes `columns` (per-row wall times) from the CSV file at `path`, rewriting it, and
/// returns {column: {mean, max}} for the stage record's summary. Outputs feed the digests
/// later stages are skipped on: a time measured per run in them would make every run of
/// an unchanged take rerun everything after that stage. Throws InputError (file, line,
/// column named).
nlohmann::json MoveColumnsToSummary(const std::string& path, const std::vector<std::string>& columns);

/// Frame name used by every per-frame output: frame_NNNNNN (set index).
std::string FrameName(std::int64_t set);
/// Every regular file under `dir` except stage.json, sorted.
std::vector<std::string> FilesUnder(const std::string& dir);

}  // namespace swimcap::processing::pipeline
