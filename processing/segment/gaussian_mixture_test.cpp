// PixelMixtures against OpenCV's own cv::BackgroundSubtractorMOG2 on the same frames:
// learning masks, the frozen masks (OpenCV: apply with learning rate 0) and the background
// image must agree. Frames: a colour gradient with sensor noise, a patch flickering between
// two colours (a two-mode background, like caustics), and a dark box moving in front.
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/background_segm.hpp>

#include "processing/segment/gaussian_mixture.h"

namespace swimcap::processing::segment {
namespace {

cv::Mat Frame(int t, bool with_box, std::mt19937& rng) {
  cv::Mat f(120, 160, CV_8UC3);
  std::normal_distribution<double> noise(0, 2.0);
  std::bernoulli_distribution flicker(0.3);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) {
      cv::Vec3d c(60 + x * 0.8, 90 + y * 0.5, 140 - x * 0.3);
      if (x >= 100 && x < 140 && y >= 10 && y < 50 && flicker(rng)) c = cv::Vec3d(200, 210, 220);
      if (with_box && x >= 10 + 6 * t && x < 50 + 6 * t && y >= 60 && y < 100) c = cv::Vec3d(30, 25, 20);
      for (int k = 0; k < 3; ++k) f.at<cv::Vec3b>(y, x)[k] = cv::saturate_cast<std::uint8_t>(c[k] + noise(rng));
    }
  return f;
}

double Agreement(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::compare(a, b, diff, cv::CMP_NE);
  return 1.0 - static_cast<double>(cv::countNonZero(diff)) / static_cast<double>(a.total());
}

TEST(GaussianMixture, AgreesWithOpenCvMog2LearnedAndFrozen) {
  MixtureParams params;
  params.var_threshold = 25;
  PixelMixtures ours(params);
  cv::Ptr<cv::BackgroundSubtractorMOG2> cv_mog2 = cv::createBackgroundSubtractorMOG2(500, 25, false);
  cv_mog2->setNMixtures(5);
  std::mt19937 rng(3);
  double worst_learning = 1;
  for (int n = 1; n <= 40; ++n) {
    const cv::Mat f = Frame(n, false, rng);
    const double rate = 1.0 / std::min(n, 500);
    cv::Mat mine, theirs;
    ours.Update(f, static_cast<float>(rate), &mine);
    cv_mog2->apply(f, theirs, rate);
    if (n > 2) worst_learning = std::min(worst_learning, Agreement(mine, theirs));
  }
  ours.Freeze();
  cv::Mat cv_background;
  cv_mog2->getBackgroundImage(cv_background);
  cv::Mat bg_diff;
  cv::absdiff(ours.BackgroundImage(), cv_background, bg_diff);
  double bg_max = 0;
  cv::minMaxLoc(bg_diff.reshape(1), nullptr, &bg_max);
  double worst_frozen = 1;
  int foreground = 0;
  for (int t = 0; t < 12; ++t) {
    const cv::Mat f = Frame(t, true, rng);
    cv::Mat mine, theirs;
    ours.Classify(f, mine);
    cv_mog2->apply(f, theirs, 0.0);
    worst_frozen = std::min(worst_frozen, Agreement(mine, theirs));
    foreground += cv::countNonZero(mine);
  }
  std::printf("agreement with OpenCV MOG2: learning %.5f, frozen %.5f; background image max diff %.0f; "
              "%.2f frozen tests per pixel\n",
              worst_learning, worst_frozen, bg_max, ours.MeanTestsPerPixel());
  EXPECT_GE(worst_learning, 0.999);
  EXPECT_GE(worst_frozen, 0.999);
  EXPECT_LE(bg_max, 1.0);
  EXPECT_GT(foreground, 12 * 40 * 40 * 9 / 10);  // the box is found
  EXPECT_GT(ours.MeanTestsPerPixel(), 1.0);      // the flicker patch has two background modes
}

// Learning a batch pixel by pixel (the segmenter's way) gives the model frame by frame
// learning gives, bit for bit: the same background image and the same frozen masks. The
// batches include the restart of the first frame (rate 1) and one later in a batch.
TEST(GaussianMixture, LearningInBatchesIsLearningFrameByFrame) {
  std::mt19937 rng(5);
  std::vector<cv::Mat> frames;
  std::vector<float> rates;
  for (int n = 1; n <= 30; ++n) {
    frames.push_back(Frame(n % 7, n % 5 == 0, rng));
    rates.push_back(n == 19 ? 1.f : 1.f / static_cast<float>(n));
  }
  PixelMixtures one(MixtureParams{}), many(MixtureParams{});
  for (std::size_t k = 0; k < frames.size(); ++k) one.Update(frames[k], rates[k]);
  for (std::size_t b = 0; b < frames.size(); b += 8) {
    const std::size_t e = std::min(frames.size(), b + 8);
    many.UpdateMany(std::vector<cv::Mat>(frames.begin() + static_cast<long>(b), frames.begin() + static_cast<long>(e)),
                    std::vector<float>(rates.begin() + static_cast<long>(b), rates.begin() + static_cast<long>(e)));
  }
  one.Freeze();
  many.Freeze();
  cv::Mat diff;
  cv::compare(one.BackgroundImage(), many.BackgroundImage(), diff, cv::CMP_NE);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
  EXPECT_EQ(one.MeanTestsPerPixel(), many.MeanTestsPerPixel());
  for (int t = 0; t < 5; ++t) {
    const cv::Mat f = Frame(t, true, rng);
    cv::Mat a, b;
    one.Classify(f, a);
    many.Classify(f, b);
    EXPECT_EQ(Agreement(a, b), 1.0) << t;
  }
  PixelMixtures bad(MixtureParams{});
  EXPECT_THROW(bad.UpdateMany({frames[0], cv::Mat(12, 10, CV_8UC3)}, {1.f, 0.5f}), std::invalid_argument);
  EXPECT_THROW(bad.UpdateMany({frames[0]}, {1.f, 0.5f}), std::invalid_argument);
}

TEST(GaussianMixture, MisuseIsRefused) {
  PixelMixtures m(MixtureParams{});
  cv::Mat gray(10, 10, CV_8UC1, cv::Scalar(0)), mask;
  EXPECT_THROW(m.Update(gray, 0.5f), std::invalid_argument);
  EXPECT_THROW(m.Freeze(), std::logic_error);
  const cv::Mat f(10, 10, CV_8UC3, cv::Scalar(1, 2, 3));
  EXPECT_THROW(m.Classify(f, mask), std::logic_error);
  m.Update(f, 1.f);
  EXPECT_THROW(m.Update(cv::Mat(12, 10, CV_8UC3), 0.5f), std::invalid_argument);
  m.Freeze();
  EXPECT_THROW(m.Update(f, 0.5f), std::logic_error);
  m.Classify(f, mask);
  EXPECT_EQ(cv::countNonZero(mask), 0);
  EXPECT_THROW(m.Classify(cv::Mat(12, 10, CV_8UC3), mask), std::invalid_argument);
}

}  // namespace
}  // namespace swimcap::processing::segment
