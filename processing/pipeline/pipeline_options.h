// Options of `swimcap-process run` (the whole pipeline) and their pipeline.toml mapping.
// Every key, its default and its meaning: deploy/config/pipeline.example.toml and
// docs/processing.md "run". Parsing goes through common/config.h, so every error names the
// file, the line and the key, and unknown keys are errors.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/time.h"

namespace swimcap::processing::pipeline {

/// Stages in pipeline order; their output folders are TAKE/processed/<name>/.
/// truth and evaluate run only when [truth] names the simulator's ground truth.
enum class Stage { kTiming, kTruth, kFields, kSegment, kHull, kTrack, kKinematics, kEvaluate, kReport };
inline constexpr Stage kAllStages[] = {Stage::kTiming, Stage::kTruth,      Stage::kFields,
                                       Stage::kSegment, Stage::kHull,      Stage::kTrack,
                                       Stage::kKinematics, Stage::kEvaluate, Stage::kReport};
const char* StageName(Stage stage);
/// "timing", "truth", ... "report"; nullopt for anything else.
std::optional<Stage> ParseStage(std::string_view name);

struct TakeOptions {
  /// Rig file (OpenCV YAML, common/camera.h) with every camera of the take.
  std::string rig;
  /// Take folder of the empty pool (or lab) filmed by the same cameras: the background
  /// models of `segment` are learned on it.
  std::string empty;
  /// Take camera -> rig camera. Keys are "node/camera" or "camera"; a camera not listed
  /// keeps its own name (it must then be a rig camera).
  std::map<std::string, std::string> camera_names;
};

struct TimingStageOptions {
  Duration field_interval = Milliseconds(40);  ///< frame-set spacing (20 ms = every PAL field)
  Duration max_residual = Milliseconds(20);    ///< farther fields count as missing
  bool refit_clocks = true;                    ///< refit node clocks from the clock-sync samples
  /// Window of the take processed: frame sets from `start` after the first one, for
  /// `duration` (0 = to the end). Sets are numbered from 0 within the window.
  Duration start{0};
  Duration duration{0};
};

enum class FieldMode { kBob, kWeave };
struct FieldsStageOptions {
  /// bob: every interlaced field to a full-height picture at its own instant (yadif or
  /// bwdif send_field); weave: the frame as recorded (progressive cameras always are).
  FieldMode mode = FieldMode::kBob;
  std::string filter = "yadif";  ///< bob filter: yadif or bwdif
  int workers = 2;               ///< cameras decoded in parallel
  /// Pictures written: "report" (the frame sets and cameras the report's overlays draw;
  /// the segment stage decodes the recordings itself) or "all" (every camera's picture of
  /// every frame set, to look at).
  std::string pictures = "report";
};

struct SegmentStageOptions {
  int workers = 2;             ///< cameras segmented in parallel
  /// Interlaced cameras segmented field-native: each field the frame sets use as its own
  /// half-height picture (no bob; a model per field parity), its mask carved with that
  /// field's camera model through the field table processed/segment/fields.csv. false:
  /// the pictures [fields] mode says (bobbed fields, or woven frames).
  bool field_native = true;
  int empty_frames = 50;       ///< frames of the empty take learned at most (spread over it)
  double var_threshold = 25;   ///< MOG2 threshold (SegmentOptions)
  int closing_radius = 2;      ///< px
  int min_blob_area = 30;      ///< px
  bool edge_refine = true;
  /// Rig camera -> "lateral" | "bottom" | "ir"; default from the camera name.
  std::map<std::string, std::string> modes;
};

struct HullStageOptions {
  double voxel = 0.01;       ///< m
  int min_agree = 0;         ///< 0 = all cameras
  int min_views = 2;
  double roi_margin = 0.10;  ///< m, 0 = off
  int threads = 2;
  int smooth = 4;            ///< Taubin iterations
  bool keep_largest = true;  ///< mesh only the largest component (phantoms out)
  /// Occupancy rule (processing/hull/carver.h): "centre" (the voxel centre's pixel) or
  /// "footprint" (conservative: any silhouette pixel of the voxel's footprint keeps it).
  std::string rule = "centre";
};

struct TrackStageOptions {
  /// swim-right | swim-left (hand root, arm + torso) | gait (pelvis root, legs) | full
  std::string chain = "swim-right";
  /// Start of the tracking: "auto" (the model's reference posture on the first hull's
  /// principal axes, best heading kept), "truth" (the simulator's posture at the first frame
  /// set; needs [truth]) or a pose CSV (segment,rx,ry,rz,tx,ty,tz; processing/track).
  std::string init = "auto";
  double samples_per_m2 = 4000;  ///< model surface samples
  int max_iterations = 30;
  int threads = 2;
  /// Swim chains: also match the pelvis and head, rigid with the torso. On takes longer
  /// than a stroke the torso alone (an ellipsoid) slides along its axis once the arm is
  /// out of view (the demo take: 38 cm by its end); matching its ends costs ~8 mm of
  /// shoulder accuracy over short sequences (the sim's head turns to breathe).
  bool match_pelvis_head = true;
  /// Swim chains, with match_pelvis_head: the pelvis and head turn at the lumbar and neck
  /// joints instead of riding rigid with the torso (track::TrackStageOptions).
  bool pelvis_head_joints = true;
  /// Re-acquisition back-off, frames (TrackerOptions::reacquire_backoff; 0 = search every
  /// frame with a segment out of view).
  int reacquire_backoff = 3;
  /// Re-acquisition starts screened, the nearest the unexplained data first
  /// (TrackerOptions::reacquire_prescreen; 0 = every start).
  int reacquire_prescreen = 6;
  /// Swim chains: how far the arm's elbow and wrist may cross the torso's midline, m
  /// (track::Workspace; < 0 = no limit).
  double midline_crossing = 0.15;
  /// Swim chains: the tightest the elbow may fold, deg (track::Workspace::min_fold).
  double min_elbow_angle = 40;
};

struct KinematicsStageOptions {
  double cutoff_hz = 6;  ///< Butterworth low-pass of positions before differentiating (0: none)
};

struct TruthStageOptions {
  /// Folder with the simulator's ground truth (<camera>.truth.csv, written by the sim
  /// backend's ground_truth_dir); empty: no comparison with the truth.
  std::string dir;
  std::string motion = "crawl";  ///< the sim motion the take filmed
  int iou_every = 10;            ///< silhouette IoU on every n-th frame set
  /// Rig camera -> its files in the truth folder without the suffix, e.g. "n1/lat-1"
  /// (default: <camera>, or <node>/<camera> as the networked session writes them).
  std::map<std::string, std::string> camera_names;
};

struct ReportStageOptions {
  std::string title = "swimcap take report";
  int overlays = 3;  ///< rendered hull/model overlays
};

struct PipelineOptions {
  std::string source;  ///< the config file (for messages)
  TakeOptions take;
  TimingStageOptions timing;
  FieldsStageOptions fields;
  SegmentStageOptions segment;
  HullStageOptions hull;
  TrackStageOptions track;
  KinematicsStageOptions kinematics;
  TruthStageOptions truth;
  ReportStageOptions report;
};

/// Reads pipeline.toml. Relative paths are taken relative to the file's folder. Throws
/// InputError listing every problem (file:line: key ...), unknown keys included.
PipelineOptions ReadPipelineConfig(const std::string& path);
/// The same from text; `source` names it in errors, `base_dir` resolves relative paths.
PipelineOptions ParsePipelineConfig(std::string_view text, const std::string& source, const std::string& base_dir);

}  // namespace swimcap::processing::pipeline
