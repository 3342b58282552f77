// `swimcap-process run`: the whole pipeline over one take folder (docs/processing.md "run").
//
//   timing -> truth (with [truth]) -> fields -> segment -> hull -> track -> kinematics
//          -> evaluate (with [truth]) -> report
//
// Each stage writes into TAKE/processed/<stage>/ and leaves stage.json (stage_record.h);
// a stage whose options, inputs and upstream outputs are unchanged is skipped. A failure
// throws StageFailure naming the stage, the camera and the frame set where known.
//
// Frame ranges: with first_set/last_set the per-frame stages (fields, segment, hull) run on
// those frame sets only, into TAKE/processed/parts/<first>-<last>/, so a long take can be
// split over processes or machines; MergeParts() joins the parts into TAKE/processed/ and a
// later `run` without a range skips them and goes on with track and the rest.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "processing/pipeline/pipeline_options.h"
#include "processing/pipeline/progress_reporter.h"

namespace swimcap::processing::pipeline {

/// A stage failed: what() = "stage <stage>: camera <camera>: frame set <frame>: <message>"
/// (parts that are unknown are left out).
class StageFailure : public std::runtime_error {
 public:
  StageFailure(std::string stage, std::string camera, std::int64_t frame, const std::string& message);
  const std::string& stage() const { return stage_; }
  const std::string& camera() const { return camera_; }
  std::int64_t frame() const { return frame_; }
  const std::string& message() const { return message_; }

 private:
  std::string stage_, camera_, message_;
  std::int64_t frame_;
};

struct RunRequest {
  std::string take_dir;
  PipelineOptions options;
  /// Frame-set range (inclusive); unset: the whole take.
  std::optional<std::int64_t> first_set, last_set;
  /// Stop after this stage (inclusive); unset: through report (through hull with a range).
  std::optional<Stage> until;
  /// Rerun stages even when their records say they are up to date.
  bool force = false;
  /// `swimcap-process report`: run only the report stage, from the records and outputs of
  /// the stages before it (stages that did not finish are listed in the report).
  bool report_only = false;
  /// On a failure, go on with the stages that do not need the failed one (the report
  /// always runs and lists the failures); RunResult::failures holds them.
  bool keep_going = false;
};

struct StageRun {
  std::string stage;
  bool skipped = false;
  std::string reason;    ///< why it ran ("no record", "options changed", ...) or was skipped
  double wall_seconds = 0;  ///< of the run that produced the outputs (also when skipped now)
};

struct RunResult {
  std::string processed_dir;     ///< TAKE/processed or TAKE/processed/parts/A-B
  std::vector<StageRun> stages;
  std::string report_html;       ///< empty when the report stage did not run
  double wall_seconds = 0;
  std::vector<std::string> failures;  ///< with keep_going: StageFailure::what() of each failure
};

RunResult RunPipeline(const RunRequest& request, ProgressReporter& progress);

/// Joins TAKE/processed/parts/*/ into TAKE/processed/ (see above). Throws InputError when
/// the parts do not fit together (different options or timing, gaps or overlaps: named).
/// Returns a line per stage merged.
std::vector<std::string> MergeParts(const std::string& take_dir);

}  // namespace swimcap::processing::pipeline
