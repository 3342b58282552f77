// The simulator's ground-truth files as the pipeline reads them (capture/sim writes them:
// docs/simulator.md "Ground truth files").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "processing/timing/take_parts.h"

namespace swimcap::processing::pipeline {

/// One line of <camera>.truth.csv.
struct TruthFrame {
  std::uint64_t sequence = 0;
  bool delivered = false;
  std::int64_t true_capture_ns = 0;       ///< first field, true CLOCK_MONOTONIC
  std::int64_t true_second_field_ns = 0;
  std::int64_t scene_time_ns = 0;
  std::int64_t device_time_ns = 0;        ///< the camera's own timestamp of the frame
};

/// A recorded frame of a camera (its media index over every part folder of the node) and
/// its line of the sim's record.
struct RecordedFrameTruth {
  std::int64_t frame = 0;
  TruthFrame truth;
};

/// The truth of every recorded frame (frames.csv lines with a picture) of a camera read
/// across its part folders. A node restarted during a take records the rest of it in
/// <node>/part2, ... and its sim camera, started again in the same world, continues the
/// record with each start's device sequence from 0: frames are matched on device sequence
/// and device timestamp together. Throws InputError naming the part's frames.csv and the
/// frame when one is not in `truth` (read from `truth_csv`).
std::vector<RecordedFrameTruth> MatchRecordedFrames(const timing::CameraParts& parts,
                                                    const std::vector<TruthFrame>& truth,
                                                    const std::string& truth_csv);

/// Throws InputError naming the file and line.
std::vector<TruthFrame> ReadTruthFrames(const std::string& truth_csv);
/// epoch_ns of a <camera>.faults.json. Throws InputError.
std::int64_t ReadTruthEpoch(const std::string& faults_json);
/// motion_offset_ns of a <camera>.faults.json (the sim's motion_offset_ns option), 0 when
/// absent (files from before it). Throws InputError when present and not an integer.
std::int64_t ReadTruthMotionOffset(const std::string& faults_json);
/// The motion offset the truth stage used, from its motion.json (TRUTH_DIR/motion.json).
std::int64_t ReadTruthStageMotionOffset(const std::string& truth_dir);

}  // namespace swimcap::processing::pipeline
