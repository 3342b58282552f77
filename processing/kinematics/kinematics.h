// Joint kinematics from tracked segment poses (DESIGN.md "kinematics"): joint-centre
// trajectories, velocities, Grood & Suntay joint angles, stroke phase markers, .trc
// export and RMSD comparison against reference trajectories.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/body/body_model.h"
#include "common/time.h"

namespace swimcap::kinematics {

/// One 3D trajectory sampled at the instants `times` (ns from the take start).
struct Trajectory {
  std::string name;                       ///< e.g. "right_wrist"
  std::vector<Eigen::Vector3d> points;    ///< world metres, one per instant
};

struct TrajectorySet {
  std::vector<Duration> times;  ///< strictly increasing
  std::vector<Trajectory> trajectories;
  /// Throws std::invalid_argument naming the trajectory when sizes differ or times do not
  /// increase.
  void Check() const;
};

/// Joint centres of the named joints (all joints when empty) over a pose sequence.
TrajectorySet JointCentreTrajectories(const body::BodyModel& model, const std::vector<Duration>& times,
                                      const std::vector<body::BodyPose>& poses,
                                      const std::vector<std::string>& joints = {});

enum class VelocityMethod {
  kCentralDifference,  ///< first differences (central inside, one-sided at the ends)
  /// Zero-phase 2nd-order Butterworth low-pass (forward-backward, 4th order overall)
  /// on the positions, then central differences.
  kButterworth,
};

/// Velocities (m/s) of every trajectory. cutoff_hz is used by kButterworth only and must
/// be below half the sampling rate (uniform sampling is assumed; throws otherwise).
TrajectorySet Velocities(const TrajectorySet& positions, VelocityMethod method, double cutoff_hz = 6);

/// Zero-phase 2nd-order Butterworth low-pass of one signal at sampling rate `rate_hz`
/// (Winter ch. 3; ends padded by odd reflection to tame transients).
std::vector<double> FiltFiltButterworth(const std::vector<double>& signal, double rate_hz, double cutoff_hz);

/// Grood & Suntay joint angles (clinical signs of the model, radians) of every non-root
/// joint from world segment poses: parent_from_segment = R_parent^T R_segment decomposed
/// as Z-X-Y Cardan angles (rotation.h), which is the joint coordinate system.
std::vector<body::ClinicalAngles> JointAngles(const body::BodyModel& model, const body::BodyPose& pose);

/// Instants where component `axis` (0 x, 1 y, 2 z) of a velocity changes sign (linear
/// interpolation between samples), with the direction after the crossing: the stroke
/// phase markers of the reference study (wrist velocity sign changes).
struct PhaseMarker {
  Duration time{0};
  int axis = 0;
  int sign_after = 0;  ///< +1 or -1
};
std::vector<PhaseMarker> SignChanges(const std::vector<Duration>& times, const std::vector<Eigen::Vector3d>& velocity,
                                     int axis, double dead_band = 0.0);

/// OpenSim .trc marker file (Pose2Sim layout): tab-separated, header lines
///   PathFileType\t4\t(X/Y/Z)\t<file>
///   DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames
///   <rate>\t<rate>\t<frames>\t<markers>\tm\t<rate>\t1\t<frames>
///   Frame#\tTime\t<marker1>\t\t\t<marker2>...
///   \t\tX1\tY1\tZ1\tX2...
/// then a blank line and one row per frame: index (1-based), time in s, x y z per marker.
std::string EncodeTrc(const TrajectorySet& set, const std::string& file_name);
void WriteTrcFile(const TrajectorySet& set, const std::string& path);
/// Reads a .trc written by us or by OpenSim/Pose2Sim (units m or mm, converted to m).
/// Throws processing::InputError naming the file and line.
TrajectorySet ReadTrcFile(const std::string& path);
TrajectorySet ParseTrc(const std::string& text, const std::string& source);

/// Per trajectory and axis, as in the reference study's tables: RMSD and the maximum
/// absolute difference (m) between ours and the reference at the reference instants
/// (ours linearly interpolated; reference instants outside our span are skipped).
struct AxisComparison {
  std::string name;
  std::array<double, 3> rmsd{};      ///< x, y, z
  std::array<double, 3> max_abs{};   ///< x, y, z
  std::array<double, 3> mean{};      ///< mean signed difference (ours - reference), x, y, z
  std::array<double, 3> sd{};        ///< standard deviation of the signed difference
  double rmsd_3d = 0;                ///< RMS of the 3D distance
  int samples = 0;
};
/// Throws std::invalid_argument when a reference trajectory has no counterpart.
std::vector<AxisComparison> Compare(const TrajectorySet& ours, const TrajectorySet& reference);

}  // namespace swimcap::kinematics
