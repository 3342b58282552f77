// The kinematics stage over a tracked take: the track stage's poses in, trajectories,
// velocities, joint angles, phase markers and (with a reference) the comparison out
// (docs/processing.md "kinematics").
//
// Input: <track_dir>/model.json and <track_dir>/poses.csv (processing/track/track_stage.h).
// Frame instants come from `frame_times_csv` or, without it, frame * (1 / rate_hz).
// The frame times CSV has a header naming a frame column (`frame` or `set`) and a time
// column in ns (`time_ns`, `instant_ns` or `scene_time_ns`); other columns are ignored;
// several rows of one frame (the simulator's fields.csv: one per camera and field) are
// averaged, which gives the mean instant of an interlaced frame's two fields.
//
// Output in <out_dir>/:
//   joints.trc       joint centres, OpenSim/Pose2Sim .trc (m)
//   joints.csv       time_s,<joint>_x_m,<joint>_y_m,<joint>_z_m,...
//   velocities.csv   time_s,<joint>_vx_m_s,... (Butterworth-filtered when cutoff_hz > 0,
//                    else central differences)
//   angles.csv       time_s,<joint>_flexion_deg,<joint>_adduction_deg,
//                    <joint>_internal_rotation_deg,...  (Grood & Suntay, clinical signs)
//   phases.csv       time_s,joint,axis,sign_after  sign changes of the wrist velocities
//                    (x, y and z; the stroke phase markers of the reference study)
//   comparison.csv   joint,samples,rmsd_x_mm,rmsd_y_mm,rmsd_z_mm,sd_x_mm,sd_y_mm,sd_z_mm,
//                    max_x_mm,max_y_mm,max_z_mm,rmsd_3d_mm,coverage  (with a reference;
//                    RMSD, SD of the signed difference and max |difference| per axis as
//                    in the reference study's tables, over the frames where the joint was
//                    tracked (fit.csv: neither of its segments out of view or lost);
//                    coverage = the fraction of frames tracked; last row "overall")
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "processing/kinematics/kinematics.h"

namespace swimcap::processing::kinematics {

struct KinematicsStageOptions {
  std::string track_dir;        ///< track stage output, required
  std::string out_dir;          ///< created if missing, required
  std::string frame_times_csv;  ///< frame -> time (see above); "" = use rate_hz
  double rate_hz = 0;           ///< frame rate when frame_times_csv is empty, > 0 then
  /// Low-pass cutoff for the filtered velocities, Hz (0 = first differences only); must
  /// be below half the frame rate.
  double cutoff_hz = 6;
  /// Ground-truth or reference joint trajectories: a .trc file, or a CSV with the
  /// simulator's poses.csv layout (scene_time_ns,joint,x,y,z). Names must match joints.
  std::string reference_path;
  /// Time of the reference minus time of the frame instants, ns (0 when both are on the
  /// same clock, as for the simulator's fields.csv and poses.csv).
  std::int64_t reference_offset_ns = 0;
  void Check() const;  ///< throws OptionsError naming the option
};

struct KinematicsStageSummary {
  int frames = 0;
  int joints = 0;
  int phase_markers = 0;
  /// With a reference: RMS of the 3D joint-centre error over every joint and sample, m
  /// (negative without a reference).
  double overall_rmse = -1;
  /// Per joint 3D RMSE, m (with a reference), over the frames where the joint was
  /// tracked: both its segments neither out of view nor lost in the track's fit.csv.
  std::map<std::string, double> joint_rmse;
  /// Per compared joint: fraction of the frames where it was tracked (1 without fit.csv).
  std::map<std::string, double> joint_coverage;
};

/// Runs the stage; a short report on `log` (nullptr: silent). Throws InputError (file and
/// field named) on bad input, OptionsError on bad options.
KinematicsStageSummary RunKinematicsStage(const KinematicsStageOptions& options, std::FILE* log);

/// Reads reference joint trajectories: .trc (ReadTrcFile) or the poses.csv layout
/// (time_ns,joint,x,y,z with a header; `scene_time_ns` or `time_ns` first). Throws
/// InputError naming the file and line.
::swimcap::kinematics::TrajectorySet ReadReferenceTrajectories(const std::string& path);

/// Frame -> instant (ns) from a CSV with a `frame` (or `set`) column and a `time_ns`
/// (`instant_ns`, `scene_time_ns`) column; rows of one frame are averaged (an interlaced
/// frame's two fields), negative frames skipped. Throws InputError naming the file.
std::map<std::int64_t, std::int64_t> ReadFrameTimes(const std::string& path);

/// Writes comparison rows (reference-study table layout, mm) with an "overall" row and
/// a last column `coverage` (fraction of frames tracked, from `coverage`; 1 when absent;
/// overall: the mean). Returns the overall 3D RMSE in metres.
double WriteComparisonCsv(const std::vector<::swimcap::kinematics::AxisComparison>& rows, const std::string& path,
                          const std::map<std::string, double>& coverage = {});

}  // namespace swimcap::processing::kinematics
