// Issue #9's gait accuracy claim: a sim gait take on the gaitlab8 rig (8 cameras, exact
// silhouettes, 1 cm voxels) carved, tracked with the gait chain (pelvis root, both legs)
// through the track stage, run through the kinematics stage (Grood & Suntay angles), and
// the hip/knee/ankle flexion compared against the sim's generating curves
// (GaitMotion::JointAnglesAt, exact ground truth).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <unistd.h>

#include "common/body/motion.h"
#include "common/body/rotation.h"
#include "processing/io/csv.h"
#include "processing/kinematics/coregistration_stage.h"
#include "processing/kinematics/kinematics_stage.h"
#include "processing/model/gaitlab_test_support.h"
#include "processing/track/track_stage.h"

namespace swimcap::processing::kinematics {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = 180.0 / std::numbers::pi;

namespace kin = ::swimcap::kinematics;

// Virtual markers of a marker-based system on the legs and pelvis: per segment an origin
// marker and a distal lateral/medial pair of a known anatomical frame (turned 6 deg about
// a tilted axis and shifted 2 cm from the model's segment frame).
const std::vector<std::string> kMarkedSegments = {"pelvis", "right_thigh", "right_shank", "right_foot",
                                                  "left_thigh", "left_shank", "left_foot"};
Rigid3 TechnicalFromAnatomical() {
  return Rigid3::FromRotationVector(Eigen::Vector3d(0.06, -0.07, 0.05), Eigen::Vector3d(0.02, 0.0, 0.01));
}
void WriteMarkers(const body::BodyModel& model, const std::vector<body::BodyPose>& poses, Duration step,
                  const fs::path& path) {
  kin::TrajectorySet set;
  for (const auto& s : kMarkedSegments) {
    for (const char* m : {"_O", "_DL", "_DM"}) set.trajectories.push_back({s + m, {}});
  }
  for (std::size_t f = 0; f < poses.size(); ++f) {
    set.times.push_back(step * static_cast<std::int64_t>(f));
    for (std::size_t i = 0; i < kMarkedSegments.size(); ++i) {
      const Rigid3 anatomical =
          poses[f].world_from_segment[static_cast<std::size_t>(model.FindSegment(kMarkedSegments[i]))] *
          TechnicalFromAnatomical();
      set.trajectories[3 * i].points.push_back(anatomical * Eigen::Vector3d(0, 0, 0));
      set.trajectories[3 * i + 1].points.push_back(anatomical * Eigen::Vector3d(0, -0.2, 0.05));
      set.trajectories[3 * i + 2].points.push_back(anatomical * Eigen::Vector3d(0, -0.2, -0.05));
    }
  }
  kin::WriteTrcFile(set, path.string());
}
void WriteMarkerMap(const fs::path& path) {
  std::ofstream out(path);
  for (const auto& s : kMarkedSegments) {
    out << fmt::format("[[segment]]\nname = \"{0}\"\norigin = [\"{0}_O\"]\ny_from = [\"{0}_DL\", \"{0}_DM\"]\n"
                       "y_to = [\"{0}_O\"]\nz_from = [\"{0}_DM\"]\nz_to = [\"{0}_DL\"]\n",
                       s);
  }
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / fmt::format("swimcap_gait_flexion_{}", ::getpid());
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

TEST(GaitFlexion, SimGaitTakeHipKneeAnkleFlexionAgainstGroundTruth) {
  TempDir dir;
  // The sim's "gait" motion (capture/sim/world.cpp): default 1.80 m walker entering the
  // gaitlab8 volume at its -x end, 1.02 m/s.
  body::GaitOptions gait_options;
  gait_options.start_on_floor = Eigen::Vector3d(-1.8, 0, 0);
  const body::GaitMotion gait(gait_options);
  const body::BodyModel& model = gait.model();
  // 16 frames at 25 Hz from the right leg's pre-swing (cycle fraction 0.5) through its
  // swing (knee flexion peak 62 deg) to the next loading response: the left leg goes from
  // mid-stance to pre-swing. The carved box follows the walker over those 0.6 m.
  const int frames = 16;
  const Duration start = Milliseconds(550);
  const Duration step = Milliseconds(40);
  const Eigen::AlignedBox3d volume(Eigen::Vector3d(-1.75, -0.55, 0.0), Eigen::Vector3d(0.05, 0.55, 1.95));
  model::testing::GaitLabHulls lab(volume, 0.01, 2);
  fs::create_directories(dir.path / "hulls");
  std::vector<std::vector<body::ClinicalAngles>> truth;
  for (int f = 0; f < frames; ++f) {
    const Duration t = start + step * f;
    lab.WritePoints(body::Pose(model, gait.PoseAt(t)), (dir.path / "hulls" / fmt::format("frame_{:06}.points.ply", f)).string());
    truth.push_back(gait.JointAnglesAt(t));
  }
  model::testing::WritePoseCsv(model, gait.PoseAt(start), (dir.path / "init.csv").string());

  track::TrackStageOptions options;
  options.hulls_dir = (dir.path / "hulls").string();
  options.out_dir = (dir.path / "track").string();
  options.init_pose_path = (dir.path / "init.csv").string();
  options.chain = "gait";
  options.workers = 2;
  const track::TrackStageSummary summary = track::RunTrackStage(options, nullptr);
  EXPECT_EQ(summary.frames, frames);
  std::printf("sim gait hulls (gaitlab8, 1 cm, %d frames): %.1f ms/frame, residual %.2f mm, %d diverged, %d retried\n",
              frames, summary.mean_ms_per_frame, summary.mean_rms_mm, summary.diverged, summary.retried);

  {
    // Which segments lost the fit, and how often (the gait chain's arms ride rigid with the
    // pelvis while the sim's arms swing: their residual says so).
    const CsvTable fit = ReadCsvFileWithHeader((dir.path / "track" / "fit.csv").string());
    const int segment_col = CsvColumnIndex(fit, {"segment"}), lost_col = CsvColumnIndex(fit, {"lost"});
    const int rms_col = CsvColumnIndex(fit, {"rms_mm"});
    ASSERT_GE(segment_col, 0);
    ASSERT_GE(lost_col, 0);
    ASSERT_GE(rms_col, 0);
    std::map<std::string, std::pair<int, double>> lost;
    for (const CsvRecord& r : fit.records) {
      auto& [count, worst] = lost[fit.Text(r, static_cast<std::size_t>(segment_col))];
      count += fit.Number(r, static_cast<std::size_t>(lost_col)) != 0 ? 1 : 0;
      worst = std::max(worst, fit.Number(r, static_cast<std::size_t>(rms_col)));
    }
    for (const auto& [segment, cw] : lost) {
      std::printf("  %-15s lost in %2d of %d frames, worst residual %5.1f mm\n", segment.c_str(), cw.first, frames,
                  cw.second);
      // The legs carry the measurement: they must never lose the fit.
      if (segment.find("thigh") != std::string::npos || segment.find("shank") != std::string::npos ||
          segment.find("foot") != std::string::npos) {
        EXPECT_EQ(cw.first, 0) << segment;
      }
    }
  }

  KinematicsStageOptions k;
  k.track_dir = options.out_dir;
  k.out_dir = (dir.path / "kinematics").string();
  k.rate_hz = 25;
  const KinematicsStageSummary ks = RunKinematicsStage(k, nullptr);
  ASSERT_EQ(ks.frames, frames);

  const CsvTable angles = ReadCsvFileWithHeader((dir.path / "kinematics" / "angles.csv").string());
  ASSERT_EQ(angles.records.size(), static_cast<std::size_t>(frames));
  // Goal of the issue: 3 deg flexion RMSE per joint.
  constexpr double kGoalDeg = 3.0;
  // Markerless vs marker-based flexion through the co-registration: the tracking error of
  // the walk plus that of the static trial (measured below; bound with margin).
  constexpr double kCoregisteredFlexionBoundDeg = 6.0;
  double worst = 0;
  for (const char* side : {"right", "left"}) {
    for (const char* joint : {"hip", "knee", "ankle"}) {
      const std::string name = fmt::format("{}_{}", side, joint);
      const int column = CsvColumnIndex(angles, {name + "_flexion_deg"});
      ASSERT_GE(column, 0) << name;
      const int segment = model.FindJoint(name);
      ASSERT_GE(segment, 0) << name;
      double sum = 0, max_abs = 0, lo = 1e9, hi = -1e9;
      for (int f = 0; f < frames; ++f) {
        const double ours = angles.Number(angles.records[static_cast<std::size_t>(f)], static_cast<std::size_t>(column));
        const double exact = kDeg * truth[static_cast<std::size_t>(f)][static_cast<std::size_t>(segment)].flexion;
        sum += (ours - exact) * (ours - exact);
        max_abs = std::max(max_abs, std::abs(ours - exact));
        lo = std::min(lo, exact);
        hi = std::max(hi, exact);
      }
      const double rmse = std::sqrt(sum / frames);
      worst = std::max(worst, rmse);
      std::printf("  %-12s flexion RMSE %5.2f deg, max %5.2f deg (truth %6.1f .. %5.1f deg; goal %.0f deg)\n",
                  name.c_str(), rmse, max_abs, lo, hi, kGoalDeg);
      EXPECT_LT(rmse, kGoalDeg) << name;
    }
  }
  std::printf("  worst flexion RMSE %.2f deg\n", worst);

  // The reference study's gait procedure with the tracker in the loop: a static trial
  // (the walker standing in the rest posture, carved and tracked like the walk, 2 frames),
  // co-registered with the virtual markers, then applied to the tracked walk and compared
  // with the marker-based angles of the same instants.
  Rigid3 standing;
  standing.rotation = body::UprightFacingX();
  standing.translation = Eigen::Vector3d(-1.0, 0, model.standing_root_height);
  const body::BodyPose rest = body::ForwardKinematics(model, body::Posture::Rest(model, standing));
  fs::create_directories(dir.path / "static_hulls");
  for (int f = 0; f < 2; ++f)
    lab.WritePoints(body::Pose(model, rest), (dir.path / "static_hulls" / fmt::format("frame_{:06}.points.ply", f)).string());
  model::testing::WritePoseCsv(model, rest, (dir.path / "static_init.csv").string());
  track::TrackStageOptions still = options;
  still.hulls_dir = (dir.path / "static_hulls").string();
  still.out_dir = (dir.path / "static_track").string();
  still.init_pose_path = (dir.path / "static_init.csv").string();
  track::RunTrackStage(still, nullptr);
  WriteMarkers(model, {rest, rest}, Milliseconds(40), dir.path / "static.trc");
  WriteMarkerMap(dir.path / "map.toml");
  CoregisterOptions co;
  co.static_track_dir = still.out_dir;
  co.static_markers = (dir.path / "static.trc").string();
  co.marker_map = (dir.path / "map.toml").string();
  co.out_path = (dir.path / "coreg.json").string();
  RunCoregister(co, nullptr);
  std::vector<body::BodyPose> walk_truth;
  for (int f = 0; f < frames; ++f) walk_truth.push_back(gait.PoseAt(start + step * f));
  WriteMarkers(model, walk_truth, step, dir.path / "walk.trc");
  CoregisterApplyOptions apply;
  apply.track_dir = options.out_dir;
  apply.coregistration = co.out_path;
  apply.out_dir = (dir.path / "coregistered").string();
  apply.rate_hz = 25;
  apply.markers = (dir.path / "walk.trc").string();
  const CoregisterApplySummary applied = RunCoregisterApply(apply, nullptr);
  ASSERT_EQ(applied.comparison.size(), 6u);
  for (const auto& row : applied.comparison) {
    std::printf("  markerless (co-registered) vs marker-based %-12s RMSD flexion %5.2f, adduction %5.2f, internal "
                "rotation %5.2f deg\n",
                row.joint.c_str(), row.rmsd_deg[0], row.rmsd_deg[1], row.rmsd_deg[2]);
    EXPECT_EQ(row.samples, frames) << row.joint;
    EXPECT_LT(row.rmsd_deg[0], kCoregisteredFlexionBoundDeg) << row.joint;
  }
}

}  // namespace
}  // namespace swimcap::processing::kinematics
