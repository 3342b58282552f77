#include "capture/sim/frame_renderer.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "capture/sim/rigs.h"

namespace swimcap::sim {
namespace {

namespace fs = std::filesystem;

std::string RunCommand(const std::string& command) {
  std::string out;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return out;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, pipe) != nullptr) out += buf;
  pclose(pipe);
  return out;
}

void WriteFile(const fs::path& path, const std::vector<std::uint8_t>& bytes, bool append) {
  std::ofstream f(path, std::ios::binary | (append ? std::ios::app : std::ios::trunc));
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

double LumaPsnr(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b, std::size_t n) {
  double se = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double d = static_cast<double>(a[i]) - b[i];
    se += d * d;
  }
  return 10 * std::log10(255.0 * 255.0 / std::max(1e-12, se / n));
}

class PalWorld : public ::testing::Test {
 protected:
  void SetUp() override {
    const Rig rig = Pool6Rig();
    camera_ = rig.cameras[0];
    world_ = std::make_unique<World>(SceneOptions{}, MakeMotion("ball", *rig.volume).ValueOrThrow(), *rig.volume);
    dir_ = fs::temp_directory_path() / ("swimcap_sim_dv_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  CameraModel camera_;
  std::unique_ptr<World> world_;
  fs::path dir_;
};

TEST_F(PalWorld, FieldsAreRenderedHalfAFrameApart) {
  FrameRenderOptions options;
  options.pixel_format = capture::PixelFormat::kYuv420p;
  options.noise_sigma = 0;
  auto renderer = FrameRenderer::Create(world_.get(), camera_, options).ValueOrThrow();
  const Duration half = FramePeriod(25, 1) / 2;
  EXPECT_EQ(half, Milliseconds(20));
  auto moving = renderer->Render(0, Milliseconds(1000), half).ValueOrThrow();
  auto frozen = renderer->Render(0, Milliseconds(1000), Duration(0)).ValueOrThrow();
  EXPECT_EQ(moving.second_field_time - moving.first_field_time, Milliseconds(20));
  // Bottom field (odd rows, first) identical; top field (even rows) shows the later instant.
  double odd = 0, even = 0;
  for (int y = 0; y < moving.rgb.rows; ++y) {
    const double d = cv::norm(moving.rgb.row(y), frozen.rgb.row(y), cv::NORM_L1);
    (y % 2 == 1 ? odd : even) += d;
  }
  EXPECT_EQ(odd, 0.0);
  EXPECT_GT(even, 1000.0);
  // Silhouette rows follow their own field too.
  EXPECT_GT(cv::countNonZero(moving.silhouette), 500);
}

TEST_F(PalWorld, DvFramesDecodeInFfmpegBottomFieldFirst) {
  FrameRenderOptions options;
  options.pixel_format = capture::PixelFormat::kDv;
  auto dv = FrameRenderer::Create(world_.get(), camera_, options).ValueOrThrow();
  ASSERT_EQ(dv->PayloadBytes(), DvEncoder::kPalFrameBytes);
  const fs::path dv_path = dir_ / "cam.dv";
  const fs::path yuv_path = dir_ / "cam.yuv";
  std::vector<std::uint8_t> first_dif, first_yuv;
  for (int k = 0; k < 2; ++k) {
    auto frame = dv->Render(k, Milliseconds(40) * k, Milliseconds(20)).ValueOrThrow();
    ASSERT_EQ(frame.payload.size(), DvEncoder::kPalFrameBytes);
    const auto yuv = Rgb8ToYuv420p(frame.rgb);
    WriteFile(dv_path, frame.payload, k > 0);
    WriteFile(yuv_path, yuv, k > 0);
    if (k == 0) first_dif = frame.payload, first_yuv = yuv;
  }
  // In-process decode: size, interlacing, bottom field first, quality.
  const DecodedDv decoded = DecodeDvFrame(first_dif).ValueOrThrow();
  EXPECT_EQ(decoded.width, 720);
  EXPECT_EQ(decoded.height, 576);
  EXPECT_TRUE(decoded.interlaced);
  EXPECT_FALSE(decoded.top_field_first);
  EXPECT_GT(LumaPsnr(decoded.yuv420p, first_yuv, 720 * 576), 35.0);

  // An independent reader: ffprobe and ffmpeg's psnr filter on the written .dv file.
  const std::string probe = RunCommand("ffprobe -v error -select_streams v:0 -show_entries "
                                "stream=codec_name,width,height,pix_fmt,field_order -of default=nw=1 " +
                                dv_path.string());
  EXPECT_NE(probe.find("codec_name=dvvideo"), std::string::npos) << probe;
  EXPECT_NE(probe.find("width=720"), std::string::npos) << probe;
  EXPECT_NE(probe.find("height=576"), std::string::npos) << probe;
  // This FFmpeg's dv demuxer leaves the stream's field_order unknown (also for DV that
  // ffmpeg itself writes); the decoded frames carry it from the DIF VAUX pack.
  const std::string frames = RunCommand("ffprobe -v error -show_entries frame=interlaced_frame,top_field_first "
                                        "-of default=nw=1 " + dv_path.string());
  // (The raw encoder output carries no subcode timecode; ffprobe says so on stderr.)
  EXPECT_NE(frames.find("interlaced_frame=1\ntop_field_first=0\ninterlaced_frame=1\ntop_field_first=0\n"),
            std::string::npos) << frames;
  const std::string psnr = RunCommand("ffmpeg -nostdin -hide_banner -f dv -i " + dv_path.string() +
                               " -f rawvideo -pix_fmt yuv420p -s 720x576 -i " + yuv_path.string() +
                               " -lavfi psnr -f null -");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(psnr, m, std::regex("PSNR y:([0-9.]+) u:([0-9.]+) v:([0-9.]+) average:([0-9.]+)")))
      << psnr;
  EXPECT_GT(std::stod(m[1]), 35.0) << psnr;
  EXPECT_GT(std::stod(m[4]), 35.0) << psnr;
}

TEST_F(PalWorld, RejectsWhatItCannotMake) {
  FrameRenderOptions options;
  options.pixel_format = capture::PixelFormat::kMjpeg;
  auto r = FrameRenderer::Create(world_.get(), camera_, options);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("mjpeg"), std::string::npos) << r.error().message;
  CameraModel small = camera_;
  small.intrinsics.width = 640;
  small.intrinsics.height = 480;
  options.pixel_format = capture::PixelFormat::kDv;
  auto dv = FrameRenderer::Create(world_.get(), small, options);
  ASSERT_FALSE(dv);
  EXPECT_NE(dv.error().message.find("720x576"), std::string::npos) << dv.error().message;
}

TEST(PixelConversion, Yuv420pOfPrimariesMatchesBt601) {
  cv::Mat rgb(2, 2, CV_8UC3, cv::Scalar(255, 0, 0));  // pure red (RGB order)
  const auto yuv = Rgb8ToYuv420p(rgb);
  ASSERT_EQ(yuv.size(), 6u);
  EXPECT_EQ(yuv[0], 81);   // 16 + 65.481
  EXPECT_EQ(yuv[4], 90);   // 128 - 37.797
  EXPECT_EQ(yuv[5], 240);  // 128 + 112
  cv::Mat white(2, 2, CV_8UC3, cv::Scalar(255, 255, 255));
  EXPECT_EQ(Rgb8ToYuv420p(white)[0], 235);
  EXPECT_EQ(Rgb8ToMono8(white)[0], 255);
}

}  // namespace
}  // namespace swimcap::sim
