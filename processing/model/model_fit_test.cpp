// `model fit` in the sim: a static subject of known non-default dimensions standing in
// the T pose in the gaitlab8 rig (8 cameras, exact silhouettes, 1 cm voxels), carved by
// the hull stage's carver; the fit must recover the height and segment lengths within
// the tolerances below, and refuse bad input with the file and field named.
#include "processing/model/model_fit.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <unistd.h>

#include "common/body/joints_file.h"
#include "common/body/motion.h"
#include "common/body/ply.h"
#include "processing/io/input_error.h"
#include "processing/model/gaitlab_test_support.h"
#include "processing/track/track_stage.h"

namespace swimcap::processing::model {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

const Eigen::AlignedBox3d kVolume(Eigen::Vector3d(-1.0, -1.0, 0.0), Eigen::Vector3d(1.0, 1.0, 1.9));

// The subject: 1.65 m, arms 8-9 % longer than the anthropometric default, a longer thigh
// and a shorter shank, slightly heavier build, standing at (0.1, -0.05) turned 20 deg.
body::HumanoidOptions Subject() {
  body::HumanoidOptions o;
  o.height = 1.65;
  o.upper_arm_length = 0.33;  // default 0.186 H = 0.307
  o.forearm_length = 0.26;    // default 0.146 H = 0.241
  o.thigh_length = 0.425;     // default 0.245 H = 0.404
  o.shank_length = 0.385;     // default 0.246 H = 0.406
  o.girth = 1.1;
  return o;
}

body::PosedPrimitives SubjectInPose(const body::HumanoidOptions& o, const ReferencePose& pose) {
  const body::BodyModel model = body::BuildHumanoid(o).value();
  Rigid3 world_from_pelvis;
  world_from_pelvis.rotation = Eigen::AngleAxisd(20 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                               body::UprightFacingX();
  world_from_pelvis.translation = Eigen::Vector3d(0.1, -0.05, model.standing_root_height);
  return body::Pose(model, body::ForwardKinematics(model, ReferencePosture(model, pose, world_from_pelvis)));
}

// The lab and the T-pose fit are shared by the tests (carving tables and the fit take
// seconds each).
testing::GaitLabHulls& Lab() {
  static testing::GaitLabHulls lab(kVolume, 0.01, 2);
  return lab;
}
const ModelFitResult& TPoseFit() {
  static const ModelFitResult fit =
      FitHumanoidToHull(Lab().Surface(SubjectInPose(Subject(), ReferencePoseByName("t-pose"))), {}, "sim_tpose.points.ply");
  return fit;
}

struct Lengths {
  double height, upper_arm, forearm, hand, thigh, shank, arm, leg, shoulder_width;
};
Lengths Of(const body::HumanoidOptions& o) {
  const body::BodyModel m = body::BuildHumanoid(o).value();
  const auto len = [&](int s) { return m.segments[static_cast<std::size_t>(s)].joint_centre_in_parent.norm(); };
  const double hand = m.FindLandmark("right_fingertip")->point_in_segment.norm();
  return {m.height,
          len(body::kRightForearm),
          len(body::kRightHand),
          hand,
          len(body::kRightShank),
          len(body::kRightFoot),
          len(body::kRightForearm) + len(body::kRightHand) + hand,
          len(body::kRightShank) + len(body::kRightFoot),
          2 * std::abs(m.segments[body::kRightUpperArm].joint_centre_in_parent.z())};
}

TEST(ModelFit, SimSubjectInTPoseRecoversHeightAndSegmentLengths) {
  const ModelFitResult& fit = TPoseFit();
  const Lengths truth = Of(Subject()), ours = Of(fit.body), start = Of({.height = 1.65});
  std::printf("model fit, sim 1.65 m subject in the T pose (gaitlab8, 1 cm): %d hull points, %d iterations, "
              "excess RMS %.1f mm, outside %.1f%%\n",
              fit.hull_points, fit.iterations, 1e3 * fit.excess_rms, 100 * fit.outside_fraction);
  struct Row {
    const char* name;
    double truth, ours, start, tolerance;
  };
  // Tolerances: what the fit reaches with margin (docs/processing.md "model fit").
  const Row rows[] = {
      {"height", truth.height, ours.height, start.height, 0.010},
      {"upper arm", truth.upper_arm, ours.upper_arm, start.upper_arm, 0.015},
      {"forearm", truth.forearm, ours.forearm, start.forearm, 0.020},
      {"hand", truth.hand, ours.hand, start.hand, 0.030},
      {"arm (shoulder-fingertip)", truth.arm, ours.arm, start.arm, 0.015},
      {"thigh", truth.thigh, ours.thigh, start.thigh, 0.015},
      {"shank", truth.shank, ours.shank, start.shank, 0.015},
      {"leg (hip-ankle)", truth.leg, ours.leg, start.leg, 0.010},
      {"shoulder width", truth.shoulder_width, ours.shoulder_width, start.shoulder_width, 0.015},
  };
  for (const Row& r : rows) {
    std::printf("  %-26s truth %.3f m  fitted %.3f m  error %+5.1f mm (anthropometric default %+5.1f mm; tol %.0f mm)\n",
                r.name, r.truth, r.ours, 1e3 * (r.ours - r.truth), 1e3 * (r.start - r.truth), 1e3 * r.tolerance);
    EXPECT_NEAR(r.ours, r.truth, r.tolerance) << r.name;
  }
  std::printf("  girth %.3f (truth %.2f)\n", fit.body.girth, Subject().girth);
  EXPECT_NEAR(fit.body.girth, Subject().girth, 0.1);

  // The joints file written from it loads back as the same model (what track --model reads).
  const fs::path path = fs::temp_directory_path() / fmt::format("swimcap_model_fit_{}.json", ::getpid());
  ASSERT_TRUE(body::WriteJointsFile(FittedModel(fit), path.string()));
  const Result<body::BodyModel> back = body::ReadJointsFile(path.string());
  fs::remove(path);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_NEAR(back->height, ours.height, 1e-9);
}

// The fitted joints file in use: the same subject walking (6 frames at 25 Hz, gaitlab8,
// 1 cm), tracked with the gait chain by the track stage once with the fitted model and once
// with the default humanoid scaled to the subject's height; leg joint centres against the
// truth.
TEST(ModelFit, FittedModelTracksTheSubjectBetterThanTheDefaultProportions) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("swimcap_model_fit_track_{}", ::getpid());
  fs::create_directories(dir / "hulls");
  const ModelFitResult& fit = TPoseFit();
  ASSERT_TRUE(body::WriteJointsFile(FittedModel(fit), (dir / "fitted.json").string()));
  ASSERT_TRUE(body::WriteJointsFile(body::BuildHumanoid({.height = 1.65}).value(), (dir / "default.json").string()));

  body::GaitOptions gait_options;
  gait_options.body = Subject();
  gait_options.start_on_floor = Eigen::Vector3d(-1.7, 0, 0);
  const body::GaitMotion gait(gait_options);
  const int frames = 6;
  const Duration start = Milliseconds(600);
  testing::GaitLabHulls lab(Eigen::AlignedBox3d(Eigen::Vector3d(-1.6, -0.55, 0), Eigen::Vector3d(-0.5, 0.55, 1.8)),
                            0.01, 2);
  for (int f = 0; f < frames; ++f) {
    lab.WritePoints(body::Pose(gait.model(), gait.PoseAt(start + Milliseconds(40) * f)),
                    (dir / "hulls" / fmt::format("frame_{:06}.points.ply", f)).string());
  }
  testing::WritePoseCsv(gait.model(), gait.PoseAt(start), (dir / "init.csv").string());
  std::map<std::string, double> rmse;
  for (const char* model : {"fitted", "default"}) {
    track::TrackStageOptions options;
    options.hulls_dir = (dir / "hulls").string();
    options.out_dir = (dir / model).string();
    options.model_path = (dir / (std::string(model) + ".json")).string();
    options.init_pose_path = (dir / "init.csv").string();
    options.chain = "gait";
    options.workers = 2;
    const track::TrackStageSummary summary = track::RunTrackStage(options, nullptr);
    ASSERT_EQ(summary.frames, frames);
    const auto poses = track::ReadPoseSequenceCsv((dir / model / "poses.csv").string(),
                                                  body::ReadJointsFile(options.model_path).value());
    const body::BodyModel used = body::ReadJointsFile(options.model_path).value();
    double sum = 0;
    int n = 0;
    for (const auto& [frame, pose] : poses) {
      const auto ours = body::JointCentresInWorld(used, pose);
      const auto truth = body::JointCentresInWorld(gait.model(), gait.PoseAt(start + Milliseconds(40) * frame));
      for (std::size_t j = 0; j < ours.size(); ++j) {
        if (ours[j].joint.find("knee") == std::string::npos && ours[j].joint.find("ankle") == std::string::npos &&
            ours[j].joint.find("hip") == std::string::npos)
          continue;
        sum += (ours[j].point_in_world - truth[j].point_in_world).squaredNorm();
        ++n;
      }
    }
    rmse[model] = std::sqrt(sum / n);
    std::printf("  tracked with the %-7s model: hip/knee/ankle centre RMSE %.1f mm (residual %.1f mm)\n", model,
                1e3 * rmse[model], summary.mean_rms_mm);
  }
  fs::remove_all(dir);
  EXPECT_LT(rmse["fitted"], 0.015);
  EXPECT_LT(rmse["fitted"], rmse["default"]);
}

TEST(ModelFit, BadInputNamesTheFileAndField) {
  try {
    FitHumanoidToHull(body::Mesh{}, {}, "empty.ply");
    ADD_FAILURE() << "empty hull accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "empty.ply");
    EXPECT_NE(std::string(e.what()).find("no points"), std::string::npos) << e.what();
  }
  // An empty PLY file read as the CLI reads it.
  const fs::path path = fs::temp_directory_path() / fmt::format("swimcap_model_fit_empty_{}.ply", ::getpid());
  ASSERT_TRUE(body::WritePlyFile(body::Mesh{}, path.string()));
  const Result<body::Mesh> empty = body::ReadPlyFile(path.string());
  fs::remove(path);
  ASSERT_TRUE(empty) << empty.error().message;
  EXPECT_THROW(FitHumanoidToHull(*empty, {}, path.string()), InputError);

  ModelFitOptions bad;
  bad.pose = "star";
  try {
    FitHumanoidToHull(body::Mesh{}, bad, "x.ply");
    ADD_FAILURE() << "unknown pose accepted";
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown reference pose 'star' (expected one of: t-pose, anatomical)"),
              std::string::npos)
        << e.what();
  }

  // Wrong pose: a walking subject (mid-stride, arms down) fitted as the T pose.
  body::GaitOptions gait_options;
  gait_options.body = Subject();
  gait_options.start_on_floor = Eigen::Vector3d(-0.1, 0, 0);
  const body::GaitMotion gait(gait_options);
  const body::Mesh walking = Lab().Surface(body::Pose(gait.model(), gait.PoseAt(Milliseconds(0))));
  ModelFitOptions quick;
  quick.max_iterations = 15;
  try {
    FitHumanoidToHull(walking, quick, "walking.points.ply");
    ADD_FAILURE() << "a walking subject accepted as the T pose";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "walking.points.ply");
    EXPECT_EQ(e.field(), "pose");
    std::printf("wrong pose: %s\n", e.what());
  }
}

}  // namespace
}  // namespace swimcap::processing::model
