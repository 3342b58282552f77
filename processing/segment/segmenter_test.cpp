// Unit tests of the segmenter on synthetic pictures: each rule does what it says and
// nothing else (foam over background is background, a dark body under a bright surface is
// foreground, IR difference), options are checked, misuse is refused.
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "processing/io/input_error.h"
#include "processing/segment/segmenter.h"

namespace swimcap::processing::segment {
namespace {

cv::Mat Noisy(const cv::Scalar& colour, int seed, int type = CV_8UC3) {
  cv::Mat m(120, 160, type, colour);
  cv::Mat noise(m.size(), type);
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  rng.fill(noise, cv::RNG::NORMAL, 0, 2);
  cv::Mat out;
  cv::add(m, noise, out, cv::noArray(), type);
  return out;
}

TEST(CameraModeTest, FromNames) {
  EXPECT_EQ(ModeFromCameraName("lat-1"), CameraMode::kLateral);
  EXPECT_EQ(ModeFromCameraName("bottom-2"), CameraMode::kBottom);
  EXPECT_EQ(ModeFromCameraName("Bottom"), CameraMode::kBottom);
  EXPECT_EQ(ModeFromCameraName("ir-3"), CameraMode::kIr);
  EXPECT_EQ(ModeFromCameraName("lab_ir2"), CameraMode::kIr);
  EXPECT_EQ(ModeFromCameraName("mirror"), CameraMode::kLateral);  // "ir" inside a word
  EXPECT_EQ(ModeFromCameraName("cam-ir"), CameraMode::kIr);
  EXPECT_EQ(ParseCameraMode("bottom"), CameraMode::kBottom);
  EXPECT_THROW(ParseCameraMode("top"), OptionsError);
}

TEST(SegmentOptionsTest, CheckNamesTheOption) {
  SegmentOptions o;
  EXPECT_NO_THROW(o.Check());
  o.closing_radius = -1;
  try {
    o.Check();
    FAIL();
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("closing-radius"), std::string::npos);
  }
  o = SegmentOptions{};
  o.ir_threshold = 300;
  EXPECT_THROW(o.Check(), OptionsError);
  o = SegmentOptions{};
  o.var_threshold = 0;
  EXPECT_THROW(Segmenter{o}, OptionsError);
}

TEST(SegmenterTest, BodyIsForegroundFoamIsNot) {
  SegmentOptions o;
  o.foam_rgb = {240, 240, 240};
  Segmenter s(o);
  const cv::Scalar water_bgr(150, 110, 40);
  for (int i = 0; i < 20; ++i) s.Learn(Noisy(water_bgr, i));
  s.Freeze();
  cv::Mat frame = Noisy(water_bgr, 100);
  cv::rectangle(frame, cv::Rect(20, 20, 40, 60), cv::Scalar(60, 90, 140), cv::FILLED);  // a body
  // Foam patch: 60 % white over water.
  cv::Mat patch = frame(cv::Rect(100, 30, 40, 40));
  patch = patch * 0.4 + cv::Scalar(240, 240, 240) * 0.6;
  const cv::Mat mask = s.Apply(frame);
  cv::Mat body_truth = cv::Mat::zeros(frame.size(), CV_8UC1);
  cv::rectangle(body_truth, cv::Rect(20, 20, 40, 60), cv::Scalar(255), cv::FILLED);
  EXPECT_GT(MaskIoU(mask, body_truth), 0.97);
  EXPECT_EQ(cv::countNonZero(mask(cv::Rect(100, 30, 40, 40))), 0);

  // Without the foam component the same patch is foreground: the rule is what removes it.
  o.foam_tolerance = 0;
  Segmenter plain(o);
  for (int i = 0; i < 20; ++i) plain.Learn(Noisy(water_bgr, i));
  plain.Freeze();
  EXPECT_GT(cv::countNonZero(plain.Apply(frame)(cv::Rect(100, 30, 40, 40))), 1500);
}

TEST(SegmenterTest, BottomBrightnessRuleAndIrDifference) {
  SegmentOptions o;
  o.mode = CameraMode::kBottom;
  o.bottom_brightness = 200;
  Segmenter s(o);
  for (int i = 0; i < 10; ++i) s.Learn(Noisy(cv::Scalar(160, 160, 160), i));
  s.Freeze();
  cv::Mat frame = Noisy(cv::Scalar(160, 160, 160), 50);
  cv::rectangle(frame, cv::Rect(10, 10, 30, 30), cv::Scalar(40, 40, 40), cv::FILLED);     // dark swimmer
  cv::rectangle(frame, cv::Rect(90, 10, 30, 30), cv::Scalar(250, 250, 250), cv::FILLED);  // glint
  cv::Mat mask = s.Apply(frame);
  EXPECT_EQ(cv::countNonZero(mask(cv::Rect(10, 10, 30, 30))), 900);
  EXPECT_EQ(cv::countNonZero(mask(cv::Rect(90, 10, 30, 30))), 0);

  SegmentOptions ir;
  ir.mode = CameraMode::kIr;
  Segmenter g(ir);
  for (int i = 0; i < 10; ++i) g.Learn(Noisy(cv::Scalar(30), i, CV_8UC1));
  g.Freeze();
  cv::Mat gray = Noisy(cv::Scalar(30), 77, CV_8UC1);
  cv::circle(gray, cv::Point(80, 60), 20, cv::Scalar(200), cv::FILLED);
  mask = g.Apply(gray);
  cv::Mat truth = cv::Mat::zeros(gray.size(), CV_8UC1);
  cv::circle(truth, cv::Point(80, 60), 20, cv::Scalar(255), cv::FILLED);
  EXPECT_GT(MaskIoU(mask, truth), 0.97);
}

TEST(SegmenterTest, MisuseIsRefused) {
  Segmenter s(SegmentOptions{});
  EXPECT_THROW(s.Freeze(), std::invalid_argument);
  EXPECT_THROW(s.Apply(Noisy(cv::Scalar(1, 2, 3), 1)), std::invalid_argument);
  EXPECT_THROW(s.Learn(Noisy(cv::Scalar(1), 1, CV_8UC1)), std::invalid_argument);
  s.Learn(Noisy(cv::Scalar(1, 2, 3), 1));
  EXPECT_THROW(s.Learn(cv::Mat(10, 10, CV_8UC3)), std::invalid_argument);  // wrong size
  s.Freeze();
  EXPECT_THROW(s.Learn(Noisy(cv::Scalar(1, 2, 3), 1)), std::invalid_argument);
}

}  // namespace
}  // namespace swimcap::processing::segment
