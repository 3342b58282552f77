#include "processing/kinematics/kinematics.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>

#include <gtest/gtest.h>

#include "common/body/motion.h"
#include "processing/io/input_error.h"

namespace swimcap::kinematics {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(Kinematics, GroodSuntayRecoversGaitGeneratingAngles) {
  body::GaitMotion gait;
  const auto& model = gait.model();
  double worst = 0;
  for (int ms = 0; ms < 1100; ms += 50) {
    const auto truth = gait.JointAnglesAt(Milliseconds(ms));
    const auto measured = JointAngles(model, gait.PoseAt(Milliseconds(ms)));
    for (int s : {body::kRightThigh, body::kRightShank, body::kRightFoot, body::kLeftThigh, body::kLeftShank,
                  body::kLeftFoot}) {
      worst = std::max({worst, std::abs(measured[s].flexion - truth[s].flexion),
                        std::abs(measured[s].adduction - truth[s].adduction),
                        std::abs(measured[s].internal_rotation - truth[s].internal_rotation)});
    }
  }
  std::printf("hip/knee/ankle Grood & Suntay max error vs generating curves: %.2e deg\n", worst * 180 / kPi);
  EXPECT_LT(worst, 1e-9);
  // The knee really flexes in swing (not a vacuous comparison of zeros).
  double peak = 0;
  for (int ms = 0; ms < 1100; ms += 10) peak = std::max(peak, JointAngles(model, gait.PoseAt(Milliseconds(ms)))[body::kRightShank].flexion);
  EXPECT_GT(peak * 180 / kPi, 50);
}

TrajectorySet Circle(int n, double rate_hz, double radius, double omega) {
  TrajectorySet set;
  set.trajectories.push_back({"wrist", {}});
  for (int i = 0; i < n; ++i) {
    const double t = i / rate_hz;
    set.times.push_back(Duration(static_cast<std::int64_t>(std::llround(t * 1e9))));
    set.trajectories[0].points.emplace_back(radius * std::cos(omega * t), radius * std::sin(omega * t), 0.5 * t);
  }
  return set;
}

TEST(Kinematics, VelocitiesOfAnAnalyticTrajectory) {
  const double rate = 50, r = 0.4, w = 2 * kPi / 1.4;
  const TrajectorySet p = Circle(200, rate, r, w);
  for (VelocityMethod m : {VelocityMethod::kCentralDifference, VelocityMethod::kButterworth}) {
    const TrajectorySet v = Velocities(p, m, 6);
    double worst = 0;
    for (std::size_t i = 10; i + 10 < p.times.size(); ++i) {
      const double t = static_cast<double>(p.times[i].count()) * 1e-9;
      const Eigen::Vector3d truth(-r * w * std::sin(w * t), r * w * std::cos(w * t), 0.5);
      worst = std::max(worst, (v.trajectories[0].points[i] - truth).norm());
    }
    std::printf("velocity method %d: max error %.4f m/s (speed %.2f m/s)\n", static_cast<int>(m), worst, r * w);
    EXPECT_LT(worst, 0.01);
  }
}

TEST(Kinematics, ButterworthRemovesNoiseAndKeepsTheSignal) {
  const double rate = 100;
  std::vector<double> x(400), clean(400);
  for (int i = 0; i < 400; ++i) {
    clean[i] = std::sin(2 * kPi * 1.0 * i / rate);
    x[i] = clean[i] + 0.2 * std::sin(2 * kPi * 30.0 * i / rate);
  }
  const auto y = FiltFiltButterworth(x, rate, 6);
  double worst = 0;
  for (int i = 20; i < 380; ++i) worst = std::max(worst, std::abs(y[i] - clean[i]));
  EXPECT_LT(worst, 0.01);
  EXPECT_THROW(FiltFiltButterworth(x, rate, 60), std::invalid_argument);
}

TEST(Kinematics, SignChangesOfWristVelocityMarkPhases) {
  const TrajectorySet p = Circle(100, 50, 0.4, 2 * kPi);  // 1 Hz circle, 2 s
  const TrajectorySet v = Velocities(p, VelocityMethod::kCentralDifference);
  const auto markers = SignChanges(v.times, v.trajectories[0].points, 0);
  // vx = -sin(2 pi t): sign changes at t = 0.5, 1.0, 1.5 s.
  ASSERT_EQ(markers.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(static_cast<double>(markers[k].time.count()) * 1e-9, 0.5 * (k + 1), 0.005);
    EXPECT_EQ(markers[k].sign_after, k % 2 == 0 ? 1 : -1);
  }
}

TEST(Kinematics, TrcWrittenAndReadBack) {
  body::FrontCrawlMotion swim;
  std::vector<Duration> times;
  std::vector<body::BodyPose> poses;
  for (int i = 0; i < 25; ++i) {
    times.push_back(Milliseconds(20 * i));
    poses.push_back(swim.PoseAt(times.back()));
  }
  const TrajectorySet set = JointCentreTrajectories(swim.model(), times, poses, {"right_shoulder", "right_elbow", "right_wrist"});
  const std::string path = (std::filesystem::temp_directory_path() / "swimcap_kinematics_test.trc").string();
  WriteTrcFile(set, path);
  const TrajectorySet back = ReadTrcFile(path);
  std::filesystem::remove(path);
  ASSERT_EQ(back.trajectories.size(), 3u);
  ASSERT_EQ(back.times, set.times);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(back.trajectories[k].name, set.trajectories[k].name);
    for (std::size_t i = 0; i < times.size(); ++i) {
      EXPECT_LT((back.trajectories[k].points[i] - set.trajectories[k].points[i]).norm(), 1e-6);
    }
  }
  const std::string text = EncodeTrc(set, "a.trc");
  EXPECT_NE(text.find("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits"), std::string::npos);
  EXPECT_NE(text.find("50\t50\t25\t3\tm\t50\t1\t25"), std::string::npos);
  // Compare against itself is zero; against a shifted copy it is the shift.
  TrajectorySet shifted = set;
  for (auto& p : shifted.trajectories[1].points) p.y() += 0.01;
  const auto c = Compare(set, shifted);
  EXPECT_NEAR(c[1].rmsd[1], 0.01, 1e-12);
  EXPECT_NEAR(c[1].max_abs[1], 0.01, 1e-12);
  EXPECT_NEAR(c[0].rmsd_3d, 0, 1e-12);
  EXPECT_EQ(c[0].samples, 25);
}

TEST(Kinematics, TrcParserNamesTheLine) {
  const std::string good = EncodeTrc(Circle(3, 50, 0.1, 1), "x.trc");
  std::string bad = good;
  bad.replace(bad.rfind("0.0"), 3, "abc");
  try {
    ParseTrc(bad, "bad.trc");
    FAIL();
  } catch (const processing::InputError& e) {
    EXPECT_EQ(e.file(), "bad.trc");
    EXPECT_EQ(e.field(), "line 9");  // 5 header lines, a blank line, rows 7-9
  }
  EXPECT_THROW(ParseTrc("hello\n", "x.trc"), processing::InputError);
  std::string mm = good;
  mm.replace(mm.find("\tm\t"), 3, "\tmm\t");
  EXPECT_NEAR(ParseTrc(mm, "mm.trc").trajectories[0].points[0].x(), 1e-4, 1e-12);
  // A time whose nanoseconds saturate made EncodeTrc's differences overflow (fuzz_trc).
  std::string far = good;
  far.replace(far.find("\n1\t0.000000000"), 13, "\n1\t1e300");
  EXPECT_THROW(ParseTrc(far, "far.trc"), processing::InputError);
  // A negative marker count was cast to size_t (undefined behaviour; found by fuzz_trc).
  for (const char* count : {"-20", "1e30", "2.5"}) {
    const std::string text = std::string("PathFileType\t4\nNumMarkers\n") + count + "\nFrame#\tTime\n\n";
    try {
      ParseTrc(text, "n.trc");
      FAIL() << count;
    } catch (const processing::InputError& e) {
      EXPECT_EQ(e.field(), "line 3") << count;
      EXPECT_NE(std::string(e.what()).find("NumMarkers"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace swimcap::kinematics
