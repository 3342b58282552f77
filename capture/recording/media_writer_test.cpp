#include "capture/recording/media_writer.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

extern "C" {
#include <libavcodec/avcodec.h>
}

namespace swimcap::capture::recording {
namespace {

namespace fs = std::filesystem;

std::string RunCommand(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  ::pclose(p);
  return out;
}

class MediaWriterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("swimcap_mw_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

Frame PatternFrame(const Format& format, int n) {
  Frame f;
  f.format = format;
  f.data.resize(FrameBytes(format));
  for (std::size_t i = 0; i < f.data.size(); ++i) f.data[i] = static_cast<std::uint8_t>(i * 7 + n * 13);
  return f;
}

TEST_F(MediaWriterTest, Ffv1MatroskaHasEveryFrameWithSessionPts) {
  const Format format{PixelFormat::kYuv420p, 64, 48, 25, 1, FieldOrder::kBottomFirst};
  const std::string path = (dir_ / "cam.mkv").string();
  auto writer = OpenMediaWriter(path, format, {});
  ASSERT_TRUE(writer.ok()) << writer.error().ToString();
  const std::int64_t t0_us = 123456789;  // large session times are fine
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE((*writer)->Write(PatternFrame(format, i), t0_us + i * 40000).ok());
    if (i == 4) {
      ASSERT_TRUE((*writer)->Flush().ok());
      ASSERT_TRUE((*writer)->Sync().ok());
    }
  }
  ASSERT_TRUE((*writer)->Close().ok());
  EXPECT_GT((*writer)->bytes_written(), 0u);
  const std::string probe = RunCommand("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
                                "stream=codec_name,nb_read_frames,field_order -of csv=p=0 " + path);
  EXPECT_EQ(probe, "ffv1,bb,10\n");
  const std::string pts = RunCommand("ffprobe -v error -select_streams v:0 -show_entries packet=pts_time -of csv=p=0 " +
                              path + " | head -n 2");
  EXPECT_EQ(pts, "123.457000\n123.497000\n");
}

TEST_F(MediaWriterTest, PackedFormatsAreConvertedLosslesslyForFfv1) {
  for (auto pf : {PixelFormat::kRgb24, PixelFormat::kUyvy422, PixelFormat::kMono8}) {
    const Format format{pf, 32, 16, 50, 1, FieldOrder::kProgressive};
    const std::string path = (dir_ / (std::string(PixelFormatName(pf)) + ".mkv")).string();
    auto writer = OpenMediaWriter(path, format, {});
    ASSERT_TRUE(writer.ok()) << writer.error().ToString();
    for (int i = 0; i < 3; ++i) ASSERT_TRUE((*writer)->Write(PatternFrame(format, i), i * 20000).ok());
    ASSERT_TRUE((*writer)->Close().ok());
    EXPECT_EQ(RunCommand("ffprobe -v error -count_frames -show_entries stream=nb_read_frames -of csv=p=0 " + path),
              "3\n");
  }
}

TEST_F(MediaWriterTest, RawvideoPassthrough) {
  const Format format{PixelFormat::kMono8, 32, 16, 25, 1, FieldOrder::kProgressive};
  MediaWriterOptions options;
  options.codec = VideoCodec::kRawvideo;
  const std::string path = (dir_ / "raw.mkv").string();
  auto writer = OpenMediaWriter(path, format, options);
  ASSERT_TRUE(writer.ok()) << writer.error().ToString();
  for (int i = 0; i < 4; ++i) ASSERT_TRUE((*writer)->Write(PatternFrame(format, i), i * 40000).ok());
  ASSERT_TRUE((*writer)->Flush().ok());
  // A frame of the wrong size is an error, and the error sticks.
  Frame wrong = PatternFrame(format, 0);
  wrong.data.pop_back();
  EXPECT_FALSE((*writer)->Write(wrong, 999999).ok());
  EXPECT_FALSE((*writer)->Write(PatternFrame(format, 5), 1999999).ok());
  (*writer)->Abandon();  // as after a crash: no trailer, no cues; flushed frames readable
  EXPECT_EQ(RunCommand("ffprobe -v error -count_frames -show_entries stream=codec_name,nb_read_frames -of csv=p=0 " + path),
            "rawvideo,4\n");
}

TEST_F(MediaWriterTest, DvIsAppendedUntouched) {
  const Format format{PixelFormat::kDv, 720, 576, 25, 1, FieldOrder::kBottomFirst};
  const std::string path = (dir_ / "cam.dv").string();
  auto writer = OpenMediaWriter(path, format, {});
  ASSERT_TRUE(writer.ok()) << writer.error().ToString();
  Frame f;
  f.format = format;
  f.data.assign(144000, 0x5a);
  ASSERT_TRUE((*writer)->Write(f, 0).ok());
  ASSERT_TRUE((*writer)->Write(f, 40000).ok());
  ASSERT_TRUE((*writer)->Close().ok());
  EXPECT_EQ(fs::file_size(path), 288000u);
}

TEST_F(MediaWriterTest, RefusesExistingFileAndBadCodecChoice) {
  const Format format{PixelFormat::kMono8, 32, 16, 25, 1, FieldOrder::kProgressive};
  const std::string path = (dir_ / "x.mkv").string();
  { auto w = OpenMediaWriter(path, format, {}); ASSERT_TRUE(w.ok()); (*w)->Close().ValueOrThrow(); }
  auto again = OpenMediaWriter(path, format, {});
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, ErrorCode::kAlreadyExists);
  MediaWriterOptions mjpeg;
  mjpeg.codec = VideoCodec::kMjpeg;
  EXPECT_FALSE(OpenMediaWriter((dir_ / "y.mkv").string(), format, mjpeg).ok());
  EXPECT_FALSE(fs::exists(dir_ / "y.mkv"));
}

}  // namespace
}  // namespace swimcap::capture::recording
