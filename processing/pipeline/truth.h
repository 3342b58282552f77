// The simulator's ground-truth files as the pipeline reads them (capture/sim writes them:
// docs/simulator.md "Ground truth files").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace swimcap::processing::pipeline {

/// One line of <camera>.truth.csv.
struct TruthFrame {
  std::uint64_t sequence = 0;
  bool delivered = false;
  std::int64_t true_capture_ns = 0;       ///< first field, true CLOCK_MONOTONIC
  std::int64_t true_second_field_ns = 0;
  std::int64_t scene_time_ns = 0;
};

/// Throws InputError naming the file and line.
std::vector<TruthFrame> ReadTruthFrames(const std::string& truth_csv);
/// epoch_ns of a <camera>.faults.json. Throws InputError.
std::int64_t ReadTruthEpoch(const std::string& faults_json);

}  // namespace swimcap::processing::pipeline
