// `coregister` / `coregister apply` over files in the sim with known anatomical frames:
// virtual markers on the sim body (each segment's anatomical frame turned 2-9 deg and
// shifted 1-3 cm from its technical frame), exported as .trc; track-stage folders hold the
// sim's true segment poses (the tracker's accuracy is the gait test's business).
#include "processing/kinematics/coregistration_stage.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <unistd.h>

#include "common/body/joints_file.h"
#include "common/body/motion.h"
#include "common/body/rotation.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/kinematics/kinematics.h"

namespace swimcap::processing::kinematics {
namespace {

namespace fs = std::filesystem;
namespace kin = ::swimcap::kinematics;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / fmt::format("swimcap_coreg_stage_{}", ::getpid());
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

const std::vector<std::string> kSegments = {"pelvis", "right_thigh", "right_shank", "right_foot",
                                            "left_thigh", "left_shank", "left_foot"};

struct Lab {
  body::GaitMotion gait;
  std::vector<Rigid3> technical_from_anatomical;
  Lab() {
    for (std::size_t i = 0; i < kSegments.size(); ++i) {
      const double k = static_cast<double>(i);
      const Eigen::Vector3d turn(0.09 - 0.02 * k, 0.12 * std::cos(k), 0.1 * std::sin(k + 1));  // 2.6-8.6 deg
      technical_from_anatomical.push_back(
          Rigid3::FromRotationVector(turn, Eigen::Vector3d(0.02, -0.004 * k, 0.01 + 0.002 * k)));
    }
  }
  // Markers: <segment>_O at the anatomical origin, _DL/_DM 20 cm distal and 5 cm to the
  // subject's right/left (the epicondyle-like pair whose midpoint gives y and whose
  // difference gives z).
  void AddMarkers(const body::BodyPose& pose, std::vector<kin::Trajectory>& out) const {
    const bool first = out.empty();
    for (std::size_t i = 0; i < kSegments.size(); ++i) {
      const Rigid3 world_from_anatomical =
          pose.world_from_segment[static_cast<std::size_t>(gait.model().FindSegment(kSegments[i]))] *
          technical_from_anatomical[i];
      const Eigen::Vector3d points[3] = {world_from_anatomical * Eigen::Vector3d(0, 0, 0),
                                         world_from_anatomical * Eigen::Vector3d(0, -0.2, 0.05),
                                         world_from_anatomical * Eigen::Vector3d(0, -0.2, -0.05)};
      const char* suffix[3] = {"_O", "_DL", "_DM"};
      for (int m = 0; m < 3; ++m) {
        if (first) out.push_back({kSegments[i] + suffix[m], {}});
        out[3 * i + static_cast<std::size_t>(m)].points.push_back(points[m]);
      }
    }
  }
  void WriteTrack(const fs::path& dir, const std::vector<body::BodyPose>& poses) const {
    fs::create_directories(dir);
    ASSERT_TRUE(body::WriteJointsFile(gait.model(), (dir / "model.json").string()));
    std::ofstream out(dir / "poses.csv");
    out << "frame,segment,rx,ry,rz,tx,ty,tz\n";
    for (std::size_t f = 0; f < poses.size(); ++f) {
      for (std::size_t s = 0; s < gait.model().segments.size(); ++s) {
        const Rigid3& t = poses[f].world_from_segment[s];
        const Eigen::Vector3d r = t.RotationVector();
        out << fmt::format("{},{},{:.12f},{:.12f},{:.12f},{:.9f},{:.9f},{:.9f}\n", f, gait.model().segments[s].name,
                           r.x(), r.y(), r.z(), t.translation.x(), t.translation.y(), t.translation.z());
      }
    }
  }
  void WriteTrc(const fs::path& path, const std::vector<body::BodyPose>& poses, Duration step) const {
    kin::TrajectorySet set;
    for (std::size_t f = 0; f < poses.size(); ++f) {
      set.times.push_back(step * static_cast<std::int64_t>(f));
      AddMarkers(poses[f], set.trajectories);
    }
    kin::WriteTrcFile(set, path.string());
  }
};

void WriteMap(const fs::path& path, const std::string& extra = "") {
  std::ofstream out(path);
  out << "# anatomical frames of the sim's virtual markers\n";
  for (const auto& s : kSegments) {
    out << fmt::format("[[segment]]\nname = \"{0}\"\norigin = [\"{0}_O\"]\ny_from = [\"{0}_DL\", \"{0}_DM\"]\n"
                       "y_to = [\"{0}_O\"]\nz_from = [\"{0}_DM\"]\nz_to = [\"{0}_DL\"]\n",
                       s);
  }
  out << extra;
}

TEST(CoregistrationStage, StaticTrialThenDynamicAnglesMatchTheMarkers) {
  TempDir dir;
  Lab lab;
  const body::BodyModel& model = lab.gait.model();
  // Static trial: 3 frames standing in the rest posture.
  Rigid3 standing;
  standing.rotation = body::UprightFacingX();
  standing.translation = Eigen::Vector3d(0.3, 0.1, model.standing_root_height);
  const body::BodyPose rest = body::ForwardKinematics(model, body::Posture::Rest(model, standing));
  lab.WriteTrack(dir.path / "static", {rest, rest, rest});
  lab.WriteTrc(dir.path / "static.trc", {rest, rest, rest}, Milliseconds(10));
  WriteMap(dir.path / "map.toml");

  CoregisterOptions o;
  o.static_track_dir = (dir.path / "static").string();
  o.static_markers = (dir.path / "static.trc").string();
  o.marker_map = (dir.path / "map.toml").string();
  o.out_path = (dir.path / "coreg.json").string();
  const auto report = RunCoregister(o, nullptr);
  ASSERT_EQ(report.size(), kSegments.size());
  const kin::Coregistration c = ReadCoregistrationFile(o.out_path, model);
  ASSERT_EQ(c.definitions.size(), kSegments.size());
  for (std::size_t i = 0; i < kSegments.size(); ++i) {
    EXPECT_EQ(c.definitions[i].segment, kSegments[i]);
    const Rigid3 error = c.technical_from_anatomical[i].Inverse() * lab.technical_from_anatomical[i];
    // The .trc holds 6 decimals (um): the frames are recovered to that.
    EXPECT_LT(body::RotationAngle(error.rotation), 1e-4) << kSegments[i];
    EXPECT_LT(error.translation.norm(), 1e-5) << kSegments[i];
    EXPECT_NEAR(report[i].angle_deg, 180 / 3.14159265358979323846 * body::RotationAngle(lab.technical_from_anatomical[i].rotation),
                0.01)
        << kSegments[i];
    EXPECT_NEAR(report[i].offset_mm, 1e3 * lab.technical_from_anatomical[i].translation.norm(), 0.01) << kSegments[i];
  }

  // Dynamic trial: 20 gait frames at 50 Hz; markers from the same (true) segment poses.
  std::vector<body::BodyPose> walk;
  for (int f = 0; f < 20; ++f) walk.push_back(lab.gait.PoseAt(Milliseconds(20) * f));
  lab.WriteTrack(dir.path / "walk", walk);
  lab.WriteTrc(dir.path / "walk.trc", walk, Milliseconds(20));
  CoregisterApplyOptions a;
  a.track_dir = (dir.path / "walk").string();
  a.coregistration = o.out_path;
  a.out_dir = (dir.path / "angles").string();
  a.rate_hz = 50;
  a.markers = (dir.path / "walk.trc").string();
  const CoregisterApplySummary s = RunCoregisterApply(a, nullptr);
  EXPECT_EQ(s.frames, 20);
  ASSERT_EQ(s.comparison.size(), 6u);  // hips, knees, ankles
  double worst = 0;
  for (const auto& row : s.comparison) {
    EXPECT_EQ(row.samples, 20) << row.joint;
    for (double v : row.rmsd_deg) worst = std::max(worst, v);
  }
  // Technical frames alone (what the kinematics stage reports) differ by degrees.
  double worst_technical = 0;
  const CsvTable marker_angles = ReadCsvFileWithHeader((dir.path / "angles" / "marker_angles.csv").string());
  for (std::size_t f = 0; f < walk.size(); ++f) {
    const auto technical = kin::JointAngles(model, walk[f]);
    const int knee = model.FindJoint("right_knee");
    const int col = CsvColumnIndex(marker_angles, {"right_knee_flexion_deg"});
    ASSERT_GE(col, 0);
    worst_technical = std::max(worst_technical, std::abs(marker_angles.Number(marker_angles.records[f], static_cast<std::size_t>(col)) -
                                                         180 / 3.14159265358979323846 * technical[static_cast<std::size_t>(knee)].flexion));
  }
  std::printf("coregister apply: worst angle RMSD vs markers %.4f deg (right knee flexion from technical frames: up "
              "to %.1f deg off)\n",
              worst, worst_technical);
  EXPECT_LT(worst, 0.01);
  EXPECT_GT(worst_technical, 3.0);
  for (const char* file : {"anatomical_angles.csv", "marker_angles.csv", "angle_comparison.csv"})
    EXPECT_TRUE(fs::exists(dir.path / "angles" / file)) << file;
}

TEST(CoregistrationStage, BadInputNamesFileMarkerAndSegment) {
  TempDir dir;
  Lab lab;
  const body::BodyModel& model = lab.gait.model();
  const body::BodyPose rest = body::ForwardKinematics(model, body::Posture::Rest(model));
  lab.WriteTrack(dir.path / "static", {rest});
  lab.WriteTrc(dir.path / "static.trc", {rest}, Milliseconds(10));
  CoregisterOptions o;
  o.static_track_dir = (dir.path / "static").string();
  o.static_markers = (dir.path / "static.trc").string();
  o.marker_map = (dir.path / "map.toml").string();
  o.out_path = (dir.path / "coreg.json").string();

  // A marker the map needs is not in the .trc.
  WriteMap(dir.path / "map.toml",
           "[[segment]]\nname = \"torso\"\norigin = [\"C7\"]\ny_from = [\"pelvis_O\"]\ny_to = [\"C7\"]\n"
           "z_from = [\"pelvis_DM\"]\nz_to = [\"pelvis_DL\"]\n");
  try {
    RunCoregister(o, nullptr);
    ADD_FAILURE() << "missing marker accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), o.static_markers);
    EXPECT_EQ(e.field(), "marker C7");
    EXPECT_NE(std::string(e.what()).find("segment 'torso'"), std::string::npos) << e.what();
  }
  // A segment the model does not have, and a missing key.
  WriteMap(dir.path / "map.toml", "[[segment]]\nname = \"right_fin\"\norigin = [\"X\"]\ny_from = [\"X\"]\n"
                                  "y_to = [\"X\"]\nz_from = [\"X\"]\n");
  try {
    RunCoregister(o, nullptr);
    ADD_FAILURE() << "unknown segment accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("unknown segment 'right_fin'"), std::string::npos) << what;
    EXPECT_NE(what.find("z_to"), std::string::npos) << what;
    EXPECT_NE(what.find("map.toml"), std::string::npos) << what;
  }
  // A co-registration file naming a segment the dynamic track's model lacks.
  WriteMap(dir.path / "map.toml");
  RunCoregister(o, nullptr);
  std::string text;
  {
    std::ifstream in(o.out_path);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  text.replace(text.find("\"right_foot\""), 12, "\"right_flipper\"");
  std::ofstream(o.out_path) << text;
  try {
    ReadCoregistrationFile(o.out_path, model);
    ADD_FAILURE() << "unknown segment in COREG.json accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), o.out_path);
    EXPECT_NE(std::string(e.what()).find("unknown segment 'right_flipper'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace swimcap::processing::kinematics
