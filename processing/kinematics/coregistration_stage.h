// Co-registration with a marker-based system over files (docs/processing.md
// "co-registration"): the library of coregistration.h wired to the track stage's output,
// .trc marker files and a marker map, for `swimcap-process coregister` and
// `swimcap-process coregister apply`.
//
// Marker map (TOML, or the CSV of coregistration.h ReadFrameDefinitions when it ends in
// .csv): one [[segment]] table per segment with an anatomical frame from markers,
//   [[segment]]
//   name = "right_thigh"          # a segment of the model
//   origin = ["RHJC"]              # marker lists; each list's mean is taken
//   y_from = ["RKNL", "RKNM"]      # y (superior) = mean(y_to) - mean(y_from)
//   y_to = ["RHJC"]
//   z_from = ["RKNM"]              # z' (to the subject's right) = mean(z_to) - mean(z_from)
//   z_to = ["RKNL"]                # x = y x z', z = x x y (ISB axes of common/body)
//
// Static trial: the mean tracked pose (poses.csv of the track stage; rotations averaged
// and projected onto SO(3)) and the mean marker positions over the .trc give per segment
// technical_from_anatomical. Written as COREG.json:
//   {"format": "swimcap-coregistration", "version": 1, "units": {"length": "m", "angle": "rad"},
//    "segments": [{"segment": "right_thigh", "origin": [...], "y_from": [...], "y_to": [...],
//                  "z_from": [...], "z_to": [...],
//                  "technical_from_anatomical": {"rotation_vector": [rx, ry, rz],
//                                                "translation": [tx, ty, tz]}}]}
//
// Dynamic trial (apply): tracked poses -> anatomical frames -> Grood & Suntay angles of
// every joint whose two segments are defined:
//   anatomical_angles.csv  time_s,<joint>_flexion_deg,<joint>_adduction_deg,<joint>_internal_rotation_deg,...
// with a dynamic .trc also the marker-based angles at the same instants (markers linearly
// interpolated; frames outside the .trc span skipped) and their differences:
//   marker_angles.csv      same columns
//   angle_comparison.csv   joint,angle,samples,rmsd_deg,mean_deg,max_abs_deg
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "processing/kinematics/coregistration.h"
#include "processing/kinematics/coregistration_files.h"  // ReadMarkerMap, Read/WriteCoregistrationFile

namespace swimcap::processing::kinematics {

struct CoregisterOptions {
  std::string static_track_dir;  ///< track stage output of the static trial, required
  std::string static_markers;    ///< .trc of the static trial, required
  std::string marker_map;        ///< TOML or CSV, required
  std::string out_path;          ///< COREG.json, required
  void Check() const;            ///< throws OptionsError naming the option
};

struct CoregisterSegmentReport {
  std::string segment;
  double angle_deg = 0;  ///< rotation between the technical and anatomical frames
  double offset_mm = 0;  ///< distance between their origins
};

/// Static trial -> COREG.json. Throws InputError naming the file and the marker/segment.
std::vector<CoregisterSegmentReport> RunCoregister(const CoregisterOptions& options, std::FILE* log);

struct CoregisterApplyOptions {
  std::string track_dir;         ///< track stage output of the dynamic trial, required
  std::string coregistration;    ///< COREG.json, required
  std::string out_dir;           ///< created if missing, required
  double rate_hz = 0;            ///< frame instants = frame / rate (> 0 without frame_times_csv)
  std::string frame_times_csv;   ///< as for the kinematics stage (frame, time_ns columns)
  std::string markers;           ///< dynamic .trc for the marker-based angles ("" = none)
  std::int64_t markers_offset_ns = 0;  ///< marker time minus frame time, ns
  void Check() const;
};

struct AngleComparison {
  std::string joint;
  int samples = 0;
  std::array<double, 3> rmsd_deg{};  ///< flexion, adduction, internal rotation
  std::array<double, 3> mean_deg{};
  std::array<double, 3> max_abs_deg{};
};

struct CoregisterApplySummary {
  int frames = 0;
  std::vector<AngleComparison> comparison;  ///< with markers
};

CoregisterApplySummary RunCoregisterApply(const CoregisterApplyOptions& options, std::FILE* log);

}  // namespace swimcap::processing::kinematics
