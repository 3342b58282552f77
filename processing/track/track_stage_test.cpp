#include "processing/track/track_stage.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <iterator>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <unistd.h>

#include "capture/sim/rigs.h"
#include "capture/sim/world.h"
#include "common/body/humanoid.h"
#include "common/body/ply.h"
#include "processing/hull/carver.h"
#include "processing/hull/hull_test_scenes.h"
#include "processing/hull/surface.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/kinematics/kinematics_stage.h"

namespace swimcap::processing::track {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / fmt::format("swimcap_track_stage_{}_{}", ::getpid(), counter++);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  static inline int counter = 0;
};

// The sim's crawl seen by the pool6 rig: exact silhouettes (ray cast per pixel), carved
// at 1 cm, meshed, written as the hull stage writes them. `damage` drops the primitives
// of that segment from camera 0's silhouette (a damaged silhouette: the limb vanishes
// from the hull).
struct SimTake {
  Rig rig = sim::Pool6Rig();
  std::unique_ptr<sim::Motion> motion;
  std::vector<Duration> times;

  SimTake() {
    auto m = sim::MakeMotion("crawl", *rig.volume);
    if (!m) throw std::runtime_error(m.error().message);
    motion = std::move(*m);
  }

  // `phantom_below_hand` (m, 0 = none): from frame 1 on, the hull also holds a column of
  // that height under the right hand (a tube of radius 4 cm from 6 cm below the hand's
  // centre down), as the hull holds one under the swim arm's hand where it leaves the water.
  void WriteHulls(const fs::path& dir, int frames, Duration start, int damage = -1, double phantom_below_hand = 0) {
    hull::HullOptions options;
    options.threads = 1;
    const hull::Carver carver(rig, options);
    fs::create_directories(dir);
    for (int f = 0; f < frames; ++f) {
      const Duration t = start + Milliseconds(40) * f;
      times.push_back(t);
      const body::PosedPrimitives solid = motion->Pose(t);
      std::vector<cv::Mat> silhouettes = hull::testing::RenderSilhouettes(rig.cameras, solid);
      if (damage >= 0) {
        body::PosedPrimitives without = solid;
        std::erase_if(without.capsules, [&](const auto& c) { return c.segment == damage; });
        std::erase_if(without.ellipsoids, [&](const auto& e) { return e.segment == damage; });
        silhouettes[0] = hull::testing::RenderSilhouette(rig.cameras[0], without);
      }
      const body::Mesh mesh = hull::SurfaceMesh(carver.Carve(silhouettes), carver.grid());
      body::Mesh points;
      points.vertices = mesh.vertices;
      points.normals = mesh.normals;
      if (phantom_below_hand > 0 && f >= 1) AddColumnBelowHand(solid, phantom_below_hand, points);
      ASSERT_TRUE(body::WritePlyFile(points, (dir / fmt::format("frame_{:06}.points.ply", f)).string()));
    }
  }

  static void AddColumnBelowHand(const body::PosedPrimitives& solid, double height, body::Mesh& points) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (const auto& c : solid.capsules) {
      if (c.segment == body::kRightHand) sum += 0.5 * (c.a_in_world + c.b_in_world), ++n;
    }
    for (const auto& e : solid.ellipsoids) {
      if (e.segment == body::kRightHand) sum += e.centre_in_world, ++n;
    }
    ASSERT_GT(n, 0) << "no right-hand primitive";
    const Eigen::Vector3d centre = sum / n;
    const double radius = 0.04;
    for (double dz = 0.06; dz <= 0.06 + height; dz += 0.005) {
      for (int k = 0; k < 50; ++k) {
        const double a = 2 * std::numbers::pi * k / 50;
        const Eigen::Vector3d normal(std::cos(a), std::sin(a), 0);
        points.vertices.push_back(centre + radius * normal - Eigen::Vector3d(0, 0, dz));
        points.normals.push_back(normal);
      }
    }
  }

  // The first frame's segment poses as an init CSV.
  void WriteInit(const fs::path& path) const {
    std::ofstream out(path);
    out << "segment,rx,ry,rz,tx,ty,tz\n";
    for (const auto& s : motion->Segments(times.front())) {
      const Eigen::Vector3d r = s.world_from_segment.RotationVector();
      const Eigen::Vector3d& p = s.world_from_segment.translation;
      out << fmt::format("{},{:.12f},{:.12f},{:.12f},{:.9f},{:.9f},{:.9f}\n", s.name, r.x(), r.y(), r.z(), p.x(), p.y(),
                         p.z());
    }
  }

  // Ground-truth joint centres in the sim's poses.csv layout, time = frame instant.
  void WriteReference(const fs::path& path) const {
    std::ofstream out(path);
    out << "time_ns,joint,x,y,z\n";
    for (std::size_t f = 0; f < times.size(); ++f) {
      for (const auto& j : motion->Joints(times[f])) {
        out << fmt::format("{},{},{:.9f},{:.9f},{:.9f}\n", Milliseconds(40).count() * static_cast<std::int64_t>(f),
                           j.name, j.point_in_world.x(), j.point_in_world.y(), j.point_in_world.z());
      }
    }
  }
};

// The stage over `dir`/hulls into `dir`/`out`, on one thread (the tests' outputs are exact).
TrackStageOptions StageOptions(const TempDir& dir, const std::string& out) {
  TrackStageOptions options;
  options.hulls_dir = (dir.path / "hulls").string();
  options.out_dir = (dir.path / out).string();
  options.workers = 1;
  return options;
}

std::map<std::string, std::vector<Eigen::Vector3d>> ReadJoints(const fs::path& path) {
  const CsvTable table = ReadCsvFile(path.string(), {"frame", "joint", "x", "y", "z"});
  std::map<std::string, std::vector<Eigen::Vector3d>> out;
  for (const auto& r : table.records) {
    out[table.Text(r, 1)].push_back({table.Number(r, 2), table.Number(r, 3), table.Number(r, 4)});
  }
  return out;
}

// Sim swim take, 6 pool cameras, 1 cm voxels, exact silhouettes: the hand-rooted chain
// tracked through 8 frames (0.32 s of the downsweep) from the first frame's true pose;
// joint-centre RMSE against the sim's ground truth; then the kinematics stage reports
// the same errors against the truth written as a reference CSV.
TEST(TrackStage, SimSwimHullsJointCentresAgainstGroundTruth) {
  TempDir dir;
  SimTake take;
  const int frames = 8;
  take.WriteHulls(dir.path / "hulls", frames, Milliseconds(300));
  take.WriteInit(dir.path / "init.csv");
  take.WriteReference(dir.path / "truth.csv");
  TrackStageOptions options = StageOptions(dir, "track");
  options.init_pose_path = (dir.path / "init.csv").string();
  options.volume = take.rig.volume;  // as the pipeline does: the box the hulls were carved in
  const TrackStageSummary summary = RunTrackStage(options, nullptr);
  EXPECT_EQ(summary.frames, frames);
  EXPECT_EQ(summary.diverged, 0);
  EXPECT_EQ(summary.low_confidence, 0);
  {
    const CsvTable fit = ReadCsvFile((dir.path / "track" / "fit.csv").string(),
                                     {"frame", "segment", "matched", "rms_mm", "correspondences", "lost", "kept", "out_of_view"});
    for (const auto& r : fit.records) {
      if (r.fields[2] == "1" && r.fields[0] == "0") {
        std::printf("  frame 0 %-15s residual %s mm, %s pairs\n", r.fields[1].c_str(), r.fields[3].c_str(),
                    r.fields[4].c_str());
      }
      if (r.fields[5] == "1") {
        std::printf("  frame %s: %s lost (residual %s mm)\n", r.fields[0].c_str(), r.fields[1].c_str(),
                    r.fields[3].c_str());
      }
    }
  }
  std::printf("sim swim hulls (pool6, 1 cm): %.1f ms/frame, residual %.2f mm\n", summary.mean_ms_per_frame,
              summary.mean_rms_mm);

  const auto ours = ReadJoints(dir.path / "track" / "joints.csv");
  // Tolerances: the goals (wrist 10, elbow 15, shoulder 20 mm).
  const std::map<std::string, double> tolerance = {
      {"right_wrist", 0.010}, {"right_elbow", 0.015}, {"right_shoulder", 0.020}};
  std::map<std::string, double> rmse;
  for (const auto& [joint, limit] : tolerance) {
    double sum = 0;
    ASSERT_EQ(ours.at(joint).size(), static_cast<std::size_t>(frames));
    for (int f = 0; f < frames; ++f) {
      for (const auto& j : take.motion->Joints(take.times[f])) {
        if (j.name == joint) sum += (ours.at(joint)[f] - j.point_in_world).squaredNorm();
      }
    }
    rmse[joint] = std::sqrt(sum / frames);
    std::printf("  %-15s RMSE %5.1f mm (goal %4.0f mm)\n", joint.c_str(), 1e3 * rmse[joint], 1e3 * limit);
    EXPECT_LT(rmse[joint], limit) << joint;
  }

  kinematics::KinematicsStageOptions k;
  k.track_dir = options.out_dir;
  k.out_dir = (dir.path / "kinematics").string();
  k.rate_hz = 25;
  k.cutoff_hz = 6;
  k.reference_path = (dir.path / "truth.csv").string();
  const kinematics::KinematicsStageSummary ks = kinematics::RunKinematicsStage(k, nullptr);
  EXPECT_EQ(ks.frames, frames);
  for (const auto& [joint, value] : rmse) EXPECT_NEAR(ks.joint_rmse.at(joint), value, 1e-5) << joint;
  EXPECT_GT(ks.overall_rmse, 0);
  for (const char* file : {"joints.trc", "joints.csv", "velocities.csv", "angles.csv", "phases.csv", "comparison.csv"}) {
    EXPECT_TRUE(fs::exists(dir.path / "kinematics" / file)) << file;
  }
  std::ifstream angles(dir.path / "kinematics" / "angles.csv");
  std::string header;
  std::getline(angles, header);
  EXPECT_NE(header.find("right_elbow_flexion_deg"), std::string::npos) << header;
}

// Robustness: camera 0's silhouette misses the right hand, so the carved hull has no
// hand; the fit must say so (out_of_view in fit.csv and track.csv: no data reached it, so
// its pose is a carried prediction), not silently place it, and keep fitting the rest
// (the hand-rooted chain re-rooted at the torso).
TEST(TrackStage, HandMissingFromTheHullIsFlaggedOutOfView) {
  TempDir dir;
  SimTake take;
  take.WriteHulls(dir.path / "hulls", 2, Milliseconds(300), body::kRightHand);
  take.WriteInit(dir.path / "init.csv");
  TrackStageOptions options = StageOptions(dir, "track");
  options.init_pose_path = (dir.path / "init.csv").string();
  const TrackStageSummary summary = RunTrackStage(options, nullptr);
  EXPECT_EQ(summary.out_of_view, 2);
  EXPECT_EQ(summary.diverged, 0);
  const CsvTable fit = ReadCsvFile((dir.path / "track" / "fit.csv").string(),
                                   {"frame", "segment", "matched", "rms_mm", "correspondences", "lost", "kept", "out_of_view"});
  for (const auto& r : fit.records) {
    const std::string& segment = r.fields[1];
    if (segment == "right_hand") {
      EXPECT_EQ(fit.Number(r, 7), 1) << "frame " << r.fields[0];
      EXPECT_EQ(fit.Number(r, 5), 0) << "frame " << r.fields[0];
    }
    if (segment == "right_forearm" || segment == "torso" || segment == "right_upper_arm") {
      EXPECT_EQ(fit.Number(r, 5), 0) << segment;
      EXPECT_EQ(fit.Number(r, 7), 0) << segment;
    }
  }
  const CsvTable track = ReadCsvFileWithHeader((dir.path / "track" / "track.csv").string());
  const int unseen = CsvColumnIndex(track, {"out_of_view_segments"});
  ASSERT_GE(unseen, 0);
  ASSERT_EQ(track.records.size(), 2u);
  for (const auto& r : track.records) EXPECT_EQ(r.fields[static_cast<std::size_t>(unseen)], "right_hand");
}

// Robustness: where the swim arm leaves the water the hull holds a column under the hand,
// and the hand settles on it, its wrist far below the true one. Its residual (30-38 mm
// on the demo takes, 9-15 mm when tracked) is under icp.lost_rms (40 mm, which the upper
// arm's armpit needs); the hand is reported lost above hand_lost_rms (30 mm) instead, and
// the reported flag alone changes: the tracker's fits stay the same.
TEST(TrackStage, AHandOnAColumnOfHullBelowItIsReportedLost) {
  TempDir dir;
  SimTake take;
  take.WriteHulls(dir.path / "hulls", 3, Milliseconds(300), -1, 0.16);
  take.WriteInit(dir.path / "init.csv");
  auto run = [&](const char* name, double hand_lost_rms) {
    TrackStageOptions options = StageOptions(dir, name);
    options.init_pose_path = (dir.path / "init.csv").string();
    options.volume = take.rig.volume;
    options.hand_lost_rms = hand_lost_rms;
    return RunTrackStage(options, nullptr);
  };
  const TrackStageSummary flagged = run("flagged", 0.03);
  const TrackStageSummary plain = run("plain", 0);
  auto hand_rows = [&](const char* name) {
    const CsvTable fit =
        ReadCsvFile((dir.path / name / "fit.csv").string(),
                    {"frame", "segment", "matched", "rms_mm", "correspondences", "lost", "kept", "out_of_view"});
    std::vector<std::pair<double, bool>> rows;  // residual mm, lost
    for (const auto& r : fit.records) {
      if (r.fields[1] == "right_hand") rows.emplace_back(fit.Number(r, 3), fit.Number(r, 5) != 0);
    }
    return rows;
  };
  const auto with = hand_rows("flagged"), without = hand_rows("plain");
  ASSERT_EQ(with.size(), 3u);
  ASSERT_EQ(without.size(), 3u);
  for (std::size_t f = 0; f < with.size(); ++f) {
    std::printf("  frame %zu: hand residual %.1f mm, lost %d (at 30 mm) / %d (at 40 mm)\n", f, with[f].first,
                with[f].second ? 1 : 0, without[f].second ? 1 : 0);
    EXPECT_EQ(with[f].first, without[f].first) << "frame " << f;  // the same fit
    EXPECT_EQ(with[f].second, with[f].first > 30) << "frame " << f;
    EXPECT_EQ(without[f].second, without[f].first > 40) << "frame " << f;
  }
  EXPECT_LT(with[0].first, 20);  // no column in frame 0
  EXPECT_FALSE(with[0].second);
  for (std::size_t f = 1; f < with.size(); ++f) EXPECT_TRUE(with[f].second) << "frame " << f << ": the column";
  EXPECT_EQ(flagged.diverged, plain.diverged + (without[1].second ? 0 : 1) + (without[2].second ? 0 : 1));
  std::ifstream a(dir.path / "flagged" / "poses.csv"), b(dir.path / "plain" / "poses.csv");
  const std::string poses_a((std::istreambuf_iterator<char>(a)), {}), poses_b((std::istreambuf_iterator<char>(b)), {});
  EXPECT_EQ(poses_a, poses_b);
}

// Automatic first-frame initialisation (no --init) on a sim take's first frames: the
// prone crawl templates on the hull's principal axes. Measured here (2 frames at 300 ms,
// pool6, exact silhouettes): right shoulder 141-168, elbow 90-105, wrist 74-97 mm off
// the truth, so automatic start is a coarse start, not a measurement (give --init for
// accuracy). What is asserted: the right arm is the right arm (a back-lying candidate
// with the arms swapped explains the hull about as well: the demo take's first sets
// were fitted that way before the prone filter, right shoulder ~375 mm off) and the
// swim arm's joints are within 200 mm.
TEST(TrackStage, AutomaticStartOnTheFirstFramesOfASimTake) {
  TempDir dir;
  SimTake take;
  const int frames = 2;
  take.WriteHulls(dir.path / "hulls", frames, Milliseconds(300));
  TrackStageOptions options = StageOptions(dir, "track");
  const TrackStageSummary summary = RunTrackStage(options, nullptr);
  EXPECT_EQ(summary.frames, frames);
  const auto ours = ReadJoints(dir.path / "track" / "joints.csv");
  for (int f = 0; f < frames; ++f) {
    std::map<std::string, Eigen::Vector3d> truth;
    for (const auto& j : take.motion->Joints(take.times[static_cast<std::size_t>(f)])) truth[j.name] = j.point_in_world;
    const auto at = [&](const char* joint) { return ours.at(joint)[static_cast<std::size_t>(f)]; };
    for (const char* joint : {"right_shoulder", "right_elbow", "right_wrist"}) {
      const double error = (at(joint) - truth.at(joint)).norm();
      std::printf("  automatic start, frame %d, %-15s %5.1f mm\n", f, joint, 1e3 * error);
      EXPECT_LT(error, 0.2) << joint << " frame " << f;
    }
    EXPECT_LT((at("right_shoulder") - truth.at("right_shoulder")).norm(),
              (at("right_shoulder") - truth.at("left_shoulder")).norm())
        << "frame " << f << ": the left arm was taken for the right";
  }
}

// The start checked at a later frame (TrackStageOptions::start_check_frame): the first
// hull is the body 1 s later, 0.25 m further along (a start misled by its first hull, as
// one demo take's was by the arm reaching forward), so the automatic start and the frames
// tracked from it sit ahead of the truth. The automatic start on frame 8 disagrees, and the
// frames before it are tracked again backward from it: they follow the truth. Without the
// check they stay ahead.
TEST(TrackStage, ALaterStartReplacesAFirstStartMisledByItsHull) {
  TempDir dir;
  SimTake take;
  const int frames = 10;
  take.WriteHulls(dir.path / "hulls", frames, Milliseconds(300));
  SimTake later;
  later.WriteHulls(dir.path / "later", 1, Milliseconds(1300));
  fs::copy_file(dir.path / "later" / "frame_000000.points.ply", dir.path / "hulls" / "frame_000000.points.ply",
                fs::copy_options::overwrite_existing);
  auto lumbar_errors = [&](int check_frame, bool& restarted) {
    TrackStageOptions options = StageOptions(dir, fmt::format("track{}", check_frame));
    options.volume = *take.rig.volume;
    options.match_pelvis_head = options.pelvis_head_joints = true;
    options.start_check_frame = check_frame;
    restarted = RunTrackStage(options, nullptr).restarted;
    const auto ours = ReadJoints(fs::path(options.out_dir) / "joints.csv");
    std::vector<double> errors;
    for (int f = 1; f < frames; ++f) {
      for (const auto& j : take.motion->Joints(take.times[static_cast<std::size_t>(f)])) {
        if (j.name == "lumbar") errors.push_back((ours.at("lumbar")[static_cast<std::size_t>(f)] - j.point_in_world).norm());
      }
    }
    return errors;
  };
  bool restarted = false;
  const std::vector<double> checked = lumbar_errors(8, restarted);
  EXPECT_TRUE(restarted);
  for (std::size_t i = 0; i < checked.size(); ++i) {
    std::printf("  frame %zu lumbar %.1f mm (start checked at frame 8)\n", i + 1, 1e3 * checked[i]);
    EXPECT_LT(checked[i], 0.02) << "frame " << i + 1;
  }
  const std::vector<double> unchecked = lumbar_errors(0, restarted);
  EXPECT_FALSE(restarted);
  std::printf("  frame 1 lumbar %.1f mm without the check\n", 1e3 * unchecked.front());
  EXPECT_GT(unchecked.front(), 0.1);
}

TEST(TrackStage, BadInputNamesTheFile) {
  TempDir dir;
  TrackStageOptions options;
  options.hulls_dir = (dir.path / "none").string();
  options.out_dir = (dir.path / "out").string();
  try {
    RunTrackStage(options, nullptr);
    ADD_FAILURE() << "missing folder accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), options.hulls_dir);
  }
  fs::create_directories(dir.path / "hulls");
  std::ofstream(dir.path / "hulls" / "frame_000000.points.ply") << "ply\nformat ascii 1.0\nelement vertex 2\n";
  options.hulls_dir = (dir.path / "hulls").string();
  try {
    RunTrackStage(options, nullptr);
    ADD_FAILURE() << "broken PLY accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("frame_000000.points.ply"), std::string::npos) << e.what();
  }
  options.chain = "octopus";
  EXPECT_THROW(RunTrackStage(options, nullptr), OptionsError);
  options.chain = "swim-right";
  options.hand_lost_rms = -0.01;
  try {
    RunTrackStage(options, nullptr);
    ADD_FAILURE() << "negative hand-lost-rms accepted";
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("hand-lost-rms"), std::string::npos) << e.what();
  }
  options.hand_lost_rms = 0.03;
  options.motion_prior = -1;
  EXPECT_THROW(RunTrackStage(options, nullptr), OptionsError);
  options.motion_prior = 0.00025;
  options.start_check_step = std::nan("");
  EXPECT_THROW(RunTrackStage(options, nullptr), OptionsError);
  options.start_check_step = 0.05;

  const body::BodyModel model = body::DefaultHumanoid();
  std::ofstream(dir.path / "pose.csv") << "segment,rx,ry,rz,tx,ty,tz\npelvis,0,0,0,0,0,0\ntentacle,0,0,0,0,0,0\n";
  try {
    ReadPoseCsv((dir.path / "pose.csv").string(), model);
    ADD_FAILURE() << "unknown segment accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 3: unknown segment 'tentacle'"), std::string::npos) << e.what();
  }
  std::ofstream(dir.path / "pose.csv") << "segment,rx,ry,rz,tx,ty,tz\npelvis,0,0,0,0,0,0\n";
  try {
    ReadPoseCsv((dir.path / "pose.csv").string(), model);
    ADD_FAILURE() << "missing segments accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("segment 'torso' missing"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace swimcap::processing::track
