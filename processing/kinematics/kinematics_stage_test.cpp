#include "processing/kinematics/kinematics_stage.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "common/body/joints_file.h"
#include "common/body/motion.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::kinematics {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / fmt::format("swimcap_kinematics_stage_{}_{}", ::getpid(), counter++);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  static inline int counter = 0;
};

// A track folder as the track stage writes it, from the gait's true poses at 100 Hz
// (frames 10..59), gait chain (legs active).
void WriteTrackDir(const fs::path& dir, const body::GaitMotion& gait) {
  fs::create_directories(dir);
  const auto& model = gait.model();
  ASSERT_TRUE(body::WriteJointsFile(model, (dir / "model.json").string()));
  std::ofstream poses(dir / "poses.csv"), chain(dir / "chain.csv");
  poses << "frame,segment,rx,ry,rz,tx,ty,tz\n";
  for (int f = 10; f < 60; ++f) {
    const body::BodyPose pose = gait.PoseAt(Milliseconds(10) * f);
    for (std::size_t s = 0; s < model.segments.size(); ++s) {
      const Eigen::Vector3d r = pose.world_from_segment[s].RotationVector();
      const Eigen::Vector3d& t = pose.world_from_segment[s].translation;
      poses << fmt::format("{},{},{:.12f},{:.12f},{:.12f},{:.9f},{:.9f},{:.9f}\n", f, model.segments[s].name, r.x(), r.y(),
                           r.z(), t.x(), t.y(), t.z());
    }
  }
  chain << "segment,joint,active,matched\n";
  for (const auto& s : model.segments) {
    const bool leg = s.name.find("thigh") != std::string::npos || s.name.find("shank") != std::string::npos ||
                     s.name.find("foot") != std::string::npos || s.parent < 0;
    chain << fmt::format("{},{},{},1\n", s.name, s.joint, leg ? 1 : 0);
  }
}

TEST(KinematicsStage, AnglesTrajectoriesAndComparisonFromATrackFolder) {
  TempDir dir;
  body::GaitMotion gait;
  WriteTrackDir(dir.path / "track", gait);
  // Frame times as the sim's fields.csv gives them: two fields per frame and camera,
  // 5 ms either side of the frame instant 10 ms * frame + 1 s.
  {
    std::ofstream fields(dir.path / "fields.csv");
    fields << "camera,frame,field,frame_row_offset,scene_time_ns\n";
    for (int f = 0; f < 70; ++f) {
      for (const char* cam : {"a", "b"}) {
        const std::int64_t t = 1'000'000'000 + 10'000'000LL * f;
        fields << fmt::format("{},{},bottom,1,{}\n{},{},top,0,{}\n", cam, f, t - 5'000'000, cam, f, t + 5'000'000);
      }
    }
  }
  // Reference: the true knee and hip centres shifted by 3 mm in y, on the same clock.
  {
    std::ofstream ref(dir.path / "reference.csv");
    ref << "scene_time_ns,joint,x,y,z\n";
    for (int f = 10; f < 60; ++f) {
      for (const auto& j : body::JointCentresInWorld(gait.model(), gait.PoseAt(Milliseconds(10) * f))) {
        if (j.joint != "right_knee" && j.joint != "right_hip" && j.joint != "neck") continue;
        ref << fmt::format("{},{},{:.9f},{:.9f},{:.9f}\n", 1'000'000'000 + 10'000'000LL * f, j.joint,
                           j.point_in_world.x(), j.point_in_world.y() + 0.003, j.point_in_world.z());
      }
    }
  }
  KinematicsStageOptions options;
  options.track_dir = (dir.path / "track").string();
  options.out_dir = (dir.path / "out").string();
  options.frame_times_csv = (dir.path / "fields.csv").string();
  options.reference_path = (dir.path / "reference.csv").string();
  const KinematicsStageSummary summary = RunKinematicsStage(options, nullptr);
  EXPECT_EQ(summary.frames, 50);
  EXPECT_EQ(summary.joints, 14);
  // neck is not a tracked (active) joint of the gait chain: left out of the comparison.
  EXPECT_EQ(summary.joint_rmse.count("neck"), 0u);
  EXPECT_NEAR(summary.joint_rmse.at("right_knee"), 0.003, 1e-6);
  EXPECT_NEAR(summary.overall_rmse, 0.003, 1e-6);

  // angles.csv: knee flexion equals the gait's generating curve (degrees).
  const std::string angles_path = (dir.path / "out" / "angles.csv").string();
  std::ifstream angles_in(angles_path);
  std::string header;
  std::getline(angles_in, header);
  std::vector<std::string> columns;
  for (std::size_t a = 0, b; a <= header.size(); a = b + 1) {
    b = header.find(',', a);
    if (b == std::string::npos) b = header.size();
    columns.push_back(header.substr(a, b - a));
  }
  const auto knee = std::find(columns.begin(), columns.end(), "right_knee_flexion_deg");
  ASSERT_NE(knee, columns.end()) << header;
  const CsvTable table = ReadCsvFile(angles_path, columns);
  ASSERT_EQ(table.records.size(), 50u);
  const int knee_index = body::kRightShank;
  for (std::size_t i = 0; i < table.records.size(); ++i) {
    const int f = 10 + static_cast<int>(i);
    EXPECT_NEAR(table.Number(table.records[i], 0), 1.0 + 0.01 * f, 1e-9);
    const double truth = gait.JointAnglesAt(Milliseconds(10) * f)[knee_index].flexion * 180 / std::numbers::pi;
    EXPECT_NEAR(table.Number(table.records[i], static_cast<std::size_t>(knee - columns.begin())), truth, 1e-3) << f;
  }
  // The trc reads back with the same trajectories.
  const auto trc = ::swimcap::kinematics::ReadTrcFile((dir.path / "out" / "joints.trc").string());
  EXPECT_EQ(trc.trajectories.size(), 14u);
  EXPECT_EQ(trc.times.size(), 50u);
  const std::string comparison = (dir.path / "out" / "comparison.csv").string();
  const CsvTable rows = ReadCsvFile(comparison, {"joint", "samples", "rmsd_x_mm", "rmsd_y_mm", "rmsd_z_mm", "sd_x_mm",
                                                 "sd_y_mm", "sd_z_mm", "max_x_mm", "max_y_mm", "max_z_mm", "rmsd_3d_mm",
                                                 "coverage"});
  ASSERT_EQ(rows.records.size(), 3u);  // right_hip, right_knee, overall
  EXPECT_EQ(rows.records.back().fields[0], "overall");
  EXPECT_NEAR(rows.Number(rows.records.back(), 3), 3.0, 1e-3);  // y RMSD
  EXPECT_NEAR(rows.Number(rows.records.back(), 6), 0.0, 1e-3);  // y SD: a constant bias
}

// Frames where the track stage flagged a segment out of view (fit.csv) are not scored:
// the shank's poses of frames 30-39 are thrown 0.2 m off and flagged, the knee RMSE stays
// the 3 mm bias over the 40 tracked frames and its coverage is 0.8; the hip (thigh and
// pelvis) keeps every frame.
TEST(KinematicsStage, OutOfViewFramesAreNotScoredAndCoverageIsReported) {
  TempDir dir;
  body::GaitMotion gait;
  WriteTrackDir(dir.path / "track", gait);
  const auto& model = gait.model();
  {
    std::ofstream poses(dir.path / "track" / "poses.csv"), fit(dir.path / "track" / "fit.csv");
    poses << "frame,segment,rx,ry,rz,tx,ty,tz\n";
    fit << "frame,segment,matched,rms_mm,correspondences,lost,kept,out_of_view\n";
    for (int f = 10; f < 60; ++f) {
      const body::BodyPose pose = gait.PoseAt(Milliseconds(10) * f);
      for (std::size_t s = 0; s < model.segments.size(); ++s) {
        const bool unseen = s == static_cast<std::size_t>(body::kRightShank) && f >= 30 && f < 40;
        const Eigen::Vector3d r = pose.world_from_segment[s].RotationVector();
        const Eigen::Vector3d t = pose.world_from_segment[s].translation + Eigen::Vector3d(unseen ? 0.2 : 0, 0, 0);
        poses << fmt::format("{},{},{:.12f},{:.12f},{:.12f},{:.9f},{:.9f},{:.9f}\n", f, model.segments[s].name, r.x(),
                             r.y(), r.z(), t.x(), t.y(), t.z());
        fit << fmt::format("{},{},1,5.0,100,0,0,{}\n", f, model.segments[s].name, unseen ? 1 : 0);
      }
    }
  }
  {
    std::ofstream ref(dir.path / "reference.csv");
    ref << "scene_time_ns,joint,x,y,z\n";
    for (int f = 10; f < 60; ++f) {
      for (const auto& j : body::JointCentresInWorld(model, gait.PoseAt(Milliseconds(10) * f))) {
        if (j.joint != "right_knee" && j.joint != "right_hip") continue;
        ref << fmt::format("{},{},{:.9f},{:.9f},{:.9f}\n", 10'000'000LL * f, j.joint, j.point_in_world.x(),
                           j.point_in_world.y() + 0.003, j.point_in_world.z());
      }
    }
  }
  KinematicsStageOptions options;
  options.track_dir = (dir.path / "track").string();
  options.out_dir = (dir.path / "out").string();
  options.rate_hz = 100;
  options.reference_path = (dir.path / "reference.csv").string();
  const KinematicsStageSummary summary = RunKinematicsStage(options, nullptr);
  EXPECT_NEAR(summary.joint_rmse.at("right_knee"), 0.003, 1e-6);
  EXPECT_NEAR(summary.joint_coverage.at("right_knee"), 0.8, 1e-12);
  EXPECT_NEAR(summary.joint_coverage.at("right_hip"), 1.0, 1e-12);
  const CsvTable rows = ReadCsvFileWithHeader((dir.path / "out" / "comparison.csv").string());
  const int samples = CsvColumnIndex(rows, {"samples"}), coverage = CsvColumnIndex(rows, {"coverage"});
  ASSERT_GE(coverage, 0);
  for (const auto& r : rows.records) {
    if (r.fields[0] != "right_knee") continue;
    EXPECT_EQ(rows.Number(r, static_cast<std::size_t>(samples)), 40);
    EXPECT_NEAR(rows.Number(r, static_cast<std::size_t>(coverage)), 0.8, 1e-4);
  }
  // Without the flags the thrown-off frames count: the knee error is far above 3 mm.
  fs::remove(dir.path / "track" / "fit.csv");
  EXPECT_GT(RunKinematicsStage(options, nullptr).joint_rmse.at("right_knee"), 0.05);
}

TEST(KinematicsStage, BadInputNamesTheFile) {
  TempDir dir;
  body::GaitMotion gait;
  WriteTrackDir(dir.path / "track", gait);
  KinematicsStageOptions options;
  options.track_dir = (dir.path / "track").string();
  options.out_dir = (dir.path / "out").string();
  EXPECT_THROW(RunKinematicsStage(options, nullptr), OptionsError);  // no rate, no times
  std::ofstream(dir.path / "times.csv") << "frame,time_ns\n10,0\n11,10000000\n";
  options.frame_times_csv = (dir.path / "times.csv").string();
  try {
    RunKinematicsStage(options, nullptr);
    ADD_FAILURE() << "missing frame time accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), options.frame_times_csv);
    EXPECT_EQ(e.field(), "frame 12");
  }
  options.frame_times_csv.clear();
  options.rate_hz = 100;
  options.cutoff_hz = 60;
  EXPECT_THROW(RunKinematicsStage(options, nullptr), OptionsError);  // above Nyquist
  options.cutoff_hz = 6;
  std::ofstream(dir.path / "ref.csv") << "scene_time_ns,joint,x,y,z\n100000000,right_knee,0,zero,0\n";
  options.reference_path = (dir.path / "ref.csv").string();
  try {
    RunKinematicsStage(options, nullptr);
    ADD_FAILURE() << "bad number accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ref.csv: line 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace swimcap::processing::kinematics
