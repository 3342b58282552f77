// The timing stage over a take (docs/processing.md "timing"): frames.csv + clock samples of
// every camera -> frame sets, with a per-camera report.
//
// Output in <out_dir>/ (when out_dir is set):
//   frame_sets.csv   set,instant_ns,<cam>_frame,<cam>_field,<cam>_residual_ns,... (FrameSetsCsv)
//   cameras.csv      camera,fields,dropped_frames,phase_ns,mean_abs_residual_ns,
//                    max_abs_residual_ns,missing_sets,displaced_sets,delay_ns,
//                    timestamp_late_mean_ns,timestamp_late_max_ns,clock
//   field_times.csv  camera,frame,field,session_ns   every field's time after the refit
//   report.txt       FormatReport (what `swimcap-process timing` prints)
#pragma once

#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "processing/timing/frame_sets.h"

namespace swimcap::processing::timing {

struct TimingStageOptions {
  /// A node folder (manifest.json) or a take folder whose subfolders are node folders.
  std::string take_dir;
  /// Where the files above go; "" = write nothing (the summary is returned either way).
  std::string out_dir;
  /// Only these cameras, in this order (empty: every camera, node folders sorted by name).
  std::vector<std::string> cameras;
  /// Constant per-camera delay subtracted from its times (CameraTimeline::delay), e.g. a
  /// converter's latency measured once, or EstimateDelay's result. Unknown names are an
  /// error (OptionsError "delay").
  std::map<std::string, Duration> delays;
  TimingOptions timing;
  /// Timelines to use instead of reading take_dir (e.g. the cameras of several node folders
  /// renamed to their rig names, as `swimcap-process run` does); `cameras` and `delays`
  /// apply to them by those names. take_dir is then only named in messages.
  std::vector<CameraTimeline> timelines;
  /// Window of the take kept: frame sets from `start` after the first one, for `duration`
  /// (0 = to the end), renumbered from 0 (>= 0 each; a start past the end is an error).
  Duration start{0};
  Duration duration{0};

  void Check() const;  ///< throws OptionsError naming the option
};

struct TimingStageSummary {
  std::vector<CameraTimeline> cameras;  ///< as read, with their delays, in set column order
  TimingResult result;                  ///< frame sets and per-camera reports
  std::string report;                   ///< FormatReport(result)
};

/// Runs the stage; one line per camera and the report on `log` (nullptr: silent). Throws
/// InputError (file and field named) on bad input, OptionsError on bad options.
TimingStageSummary RunTimingStage(const TimingStageOptions& options, std::FILE* log);

}  // namespace swimcap::processing::timing
