#include "processing/calib/intrinsics.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include <unistd.h>

#include <gtest/gtest.h>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/camera.h"
#include "processing/calib/synthetic_rig_for_test.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::calib {
namespace {

namespace fs = std::filesystem;

const char* kOpenCvData = "/usr/share/doc/opencv-doc/examples/data";

fs::path TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("swimcap_calib_{}_{}", name, ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Real photos: OpenCV's own sample (left01..left14.jpg, 9x6 inner corners) against the
// sample's published result left_intrinsics.yml (flags: CALIB_FIX_ASPECT_RATIO there, so
// fx = fy; we calibrate fx, fy freely and compare within 1.5 %).
TEST(CalibIntrinsics, OpenCvSamplePhotosMatchTheSampleResult) {
  const fs::path reference = fs::path(kOpenCvData) / "left_intrinsics.yml";
  if (!fs::exists(reference) || !fs::exists(fs::path(kOpenCvData) / "left01.jpg"))
    GTEST_SKIP() << "SKIP: Debian package opencv-doc is not installed (" << kOpenCvData << " missing)";
  IntrinsicsOptions options;
  options.board = {9, 6, 0.025};
  const IntrinsicsResult result = CalibrateIntrinsics(std::string(kOpenCvData) + "/left[0-9]*.jpg", options);

  cv::FileStorage fs(reference.string(), cv::FileStorage::READ);
  cv::Mat k;
  fs["camera_matrix"] >> k;
  const double fx = k.at<double>(0, 0), fy = k.at<double>(1, 1), cx = k.at<double>(0, 2), cy = k.at<double>(1, 2);
  const Intrinsics& in = result.intrinsics;
  std::printf("OpenCV sample: fx %.2f (sample %.2f) fy %.2f (%.2f) cx %.2f (%.2f) cy %.2f (%.2f) rms %.3f px, "
              "%d of %zu views used\n",
              in.fx, fx, in.fy, fy, in.cx, cx, in.cy, cy, result.rms_px, result.views_used(), result.views.size());
  EXPECT_EQ(in.width, 640);
  EXPECT_EQ(in.height, 480);
  EXPECT_NEAR(in.fx, fx, 0.015 * fx);
  EXPECT_NEAR(in.fy, fy, 0.015 * fy);
  EXPECT_NEAR(in.cx, cx, 0.015 * cx);
  EXPECT_NEAR(in.cy, cy, 0.015 * cy);
  EXPECT_LT(result.rms_px, 0.5);
  EXPECT_GE(result.views_used(), 10);
  EXPECT_TRUE(result.no_board.empty());
}

struct SyntheticViews {
  std::vector<BoardView> views;
  cv::Size size;
};

// The reference study's board (13x9 squares of 42 mm -> 12x8 inner corners) in random
// poses in front of a known camera, projected with common/camera.h, plus pixel noise.
SyntheticViews MakeViews(const Intrinsics& truth, const BoardGeometry& board, int count, double sigma_px,
                         unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1, 1);
  std::normal_distribution<double> noise(0, sigma_px);
  const std::vector<cv::Point3f> object = board.ObjectPoints();
  const Eigen::Vector3d board_centre((board.cols - 1) * board.square_size_m / 2,
                                     (board.rows - 1) * board.square_size_m / 2, 0);
  SyntheticViews out;
  out.size = cv::Size(truth.width, truth.height);
  int attempts = 0;
  while (static_cast<int>(out.views.size()) < count && ++attempts < 10000) {
    CameraModel camera;
    camera.intrinsics = truth;
    const double distance = 0.9 + 0.5 * (unit(rng) + 1) / 2;
    const Eigen::Vector3d tilt(0.6 * unit(rng), 0.6 * unit(rng), 0.5 * unit(rng));
    // board_centre goes to a random spot of the field of view at `distance`.
    const Eigen::Vector3d centre_in_cam(0.35 * distance * unit(rng), 0.28 * distance * unit(rng), distance);
    const Rigid3 rotation = Rigid3::FromRotationVector(tilt, Eigen::Vector3d::Zero());
    camera.cam_from_world.rotation = rotation.rotation;
    camera.cam_from_world.translation = centre_in_cam - rotation.rotation * board_centre;
    BoardView view;
    view.source = fmt::format("synthetic#{}", out.views.size());
    bool inside = true;
    for (const cv::Point3f& p : object) {
      const auto pixel = camera.Project(Eigen::Vector3d(p.x, p.y, p.z));
      if (!pixel || pixel->x() < 5 || pixel->y() < 5 || pixel->x() > truth.width - 6 || pixel->y() > truth.height - 6) {
        inside = false;
        break;
      }
      view.corners.emplace_back(static_cast<float>(pixel->x() + noise(rng)), static_cast<float>(pixel->y() + noise(rng)));
    }
    if (!inside) continue;
    view.sharpness = 100;
    out.views.push_back(std::move(view));
  }
  return out;
}

TEST(CalibIntrinsics, RecoversKnownCameraFromSyntheticBoardViews) {
  const Intrinsics truth = testing::PalWideLens();
  IntrinsicsOptions options;
  options.board = {12, 8, 0.042};
  options.fix_k3 = true;
  // 0.12 px per axis: an expected RMS corner error of 0.12 * sqrt(2) = 0.17 px.
  const SyntheticViews data = MakeViews(truth, options.board, 25, 0.12, 11);
  ASSERT_EQ(data.views.size(), 25u);
  const IntrinsicsResult result = CalibrateFromViews(data.views, data.size, options, "synthetic");
  const Intrinsics& in = result.intrinsics;
  std::printf("synthetic 12x8: fx %.3f (true %.3f) fy %.3f (%.3f) cx %.2f cy %.2f k1 %.4f (%.4f) k2 %.4f (%.4f) "
              "rms %.3f px\n",
              in.fx, truth.fx, in.fy, truth.fy, in.cx, in.cy, in.k1, truth.k1, in.k2, truth.k2, result.rms_px);
  EXPECT_NEAR(in.fx, truth.fx, 0.005 * truth.fx);
  EXPECT_NEAR(in.fy, truth.fy, 0.005 * truth.fy);
  EXPECT_NEAR(in.cx, truth.cx, 2.0);
  EXPECT_NEAR(in.cy, truth.cy, 2.0);
  EXPECT_NEAR(in.k1, truth.k1, 0.01);
  EXPECT_LT(result.rms_px, 0.2);
  EXPECT_EQ(result.views_used(), 25);
  // The recovered lens distortion agrees with the truth over the part of the field the
  // boards covered (k1 and k2 trade off against each other; their sum effect is what counts).
  double worst = 0;
  for (double x = -0.45; x <= 0.451; x += 0.05) {
    for (double y = -0.35; y <= 0.351; y += 0.05) {
      const Eigen::Vector2d d = Distort(truth, {x, y}) - Distort(in, {x, y});
      worst = std::max(worst, std::hypot(d.x() * truth.fx, d.y() * truth.fy));
    }
  }
  EXPECT_LT(worst, 0.5) << "worst distortion disagreement over the field, px";
}

TEST(CalibIntrinsics, RejectsOutlierViewAndListsIt) {
  const Intrinsics truth = testing::PalWideLens();
  IntrinsicsOptions options;
  options.board = {12, 8, 0.042};
  options.fix_k3 = true;
  SyntheticViews data = MakeViews(truth, options.board, 16, 0.12, 5);
  // One view with badly misdetected corners (3 px noise): > 3x the median error.
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0, 3.f);
  for (cv::Point2f& c : data.views[7].corners) c += cv::Point2f(noise(rng), noise(rng));
  const IntrinsicsResult result = CalibrateFromViews(data.views, data.size, options, "synthetic");
  ASSERT_EQ(result.views.size(), 16u);
  int rejected = 0;
  for (const ViewError& v : result.views) {
    if (v.rejected) {
      ++rejected;
      EXPECT_EQ(v.source, data.views[7].source);
      EXPECT_GT(v.rms_px, 1.0);
    }
  }
  EXPECT_EQ(rejected, 1);
  EXPECT_LT(result.rms_px, 0.2);
  EXPECT_NEAR(result.intrinsics.fx, truth.fx, 0.005 * truth.fx);
}

TEST(CalibIntrinsics, SelectionKeepsCoverageWhenCapped) {
  const Intrinsics truth = testing::PalWideLens();
  IntrinsicsOptions options;
  options.board = {12, 8, 0.042};
  options.fix_k3 = true;
  options.max_images = 12;
  const SyntheticViews data = MakeViews(truth, options.board, 40, 0.15, 21);
  const IntrinsicsResult result = CalibrateFromViews(data.views, data.size, options, "synthetic");
  EXPECT_EQ(result.views.size(), 12u);
  EXPECT_NEAR(result.intrinsics.fx, truth.fx, 0.01 * truth.fx);
}

TEST(CalibIntrinsics, YamlIsReadByFileStorageAndIsAOneCameraRig) {
  const Intrinsics truth = testing::PalWideLens();
  IntrinsicsOptions options;
  options.board = {12, 8, 0.042};
  const SyntheticViews data = MakeViews(truth, options.board, 12, 0.1, 2);
  const IntrinsicsResult result = CalibrateFromViews(data.views, data.size, options, "synthetic");
  const fs::path dir = TempDir("yaml");
  const std::string path = (dir / "cam1.yaml").string();
  WriteIntrinsicsFile(result, "cam1", path);

  cv::FileStorage fs(path, cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  cv::Mat k, d;
  fs["camera_matrix"] >> k;
  fs["distortion_coefficients"] >> d;
  EXPECT_DOUBLE_EQ(k.at<double>(0, 0), result.intrinsics.fx);
  EXPECT_DOUBLE_EQ(d.at<double>(0, 0), result.intrinsics.k1);
  EXPECT_EQ(static_cast<int>(fs["image_width"]), 720);
  EXPECT_EQ(static_cast<int>(fs["views"].size()), 12);

  const Result<Rig> rig = ReadRigFile(path);
  ASSERT_TRUE(rig.ok()) << rig.error().ToString();
  ASSERT_EQ(rig->cameras.size(), 1u);
  EXPECT_EQ(rig->cameras[0].name, "cam1");
  EXPECT_DOUBLE_EQ(rig->cameras[0].intrinsics.fy, result.intrinsics.fy);
  EXPECT_DOUBLE_EQ(rig->cameras[0].intrinsics.p2, result.intrinsics.p2);
  fs.release();
  fs::remove_all(dir);
}

template <typename F>
std::string InputErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError thrown)";
}

TEST(CalibIntrinsics, ErrorsNameTheInput) {
  IntrinsicsOptions options;
  const fs::path dir = TempDir("errors");
  // Missing folder.
  const std::string missing = (dir / "no-such-folder").string();
  EXPECT_EQ(InputErrorOf([&] { CalibrateIntrinsics(missing, options); }), missing + ": image folder does not exist");
  // A folder without images.
  EXPECT_NE(InputErrorOf([&] { CalibrateIntrinsics(dir.string(), options); }).find("holds no image"), std::string::npos);
  // A glob that matches nothing.
  EXPECT_NE(InputErrorOf([&] { CalibrateIntrinsics((dir / "*.png").string(), options); }).find("matches no file"),
            std::string::npos);
  // Images without a board.
  for (int i = 0; i < 5; ++i) {
    cv::Mat blank(240, 320, CV_8UC1, cv::Scalar(90 + 10 * i));
    cv::imwrite((dir / fmt::format("blank{}.png", i)).string(), blank);
  }
  const std::string no_board = InputErrorOf([&] { CalibrateIntrinsics(dir.string(), options); });
  EXPECT_NE(no_board.find("board was found in 0 of 5 images"), std::string::npos) << no_board;
  // A file that is not an image.
  { std::ofstream(dir / "broken.jpg") << "not a jpeg"; }
  const std::string broken = InputErrorOf([&] { CalibrateIntrinsics(dir.string(), options); });
  EXPECT_NE(broken.find("broken.jpg: cannot read image"), std::string::npos) << broken;
  // A video file that is not a video.
  { std::ofstream(dir / "take.mkv") << "garbage"; }
  const std::string video = InputErrorOf([&] { CalibrateIntrinsics((dir / "take.mkv").string(), options); });
  EXPECT_NE(video.find("take.mkv: cannot open video"), std::string::npos) << video;
  fs::remove_all(dir);
}

TEST(CalibIntrinsics, OptionsCheckNamesTheOption) {
  IntrinsicsOptions options;
  options.board.square_size_m = 0;
  EXPECT_THROW(options.Check(), OptionsError);
  options = {};
  options.board = {7, 7, 0.03};
  try {
    options.Check();
    ADD_FAILURE() << "square board accepted";
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("option board"), std::string::npos);
  }
}

}  // namespace
}  // namespace swimcap::processing::calib
