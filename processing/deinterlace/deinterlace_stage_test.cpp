// RunDeinterlaceStage over a recorded-take node folder (manifest.json + frames.csv + FFV1
// made here with ffmpeg, interlaced bottom field first): every bobbed field, then a
// selection of pictures under another output name, which must be the very same pictures
// (the bob filter sees the same neighbours) and nothing else; bad selections are named.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/recording/sidecar/frames_csv.h"
#include "capture/recording/sidecar/manifest.h"
#include "capture/recording/take_reader.h"
#include "common/time.h"
#include "processing/deinterlace/deinterlace_stage.h"
#include "processing/deinterlace/media_source.h"
#include "processing/timing/frame_sets.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::deinterlace {
namespace {

namespace fs = std::filesystem;
namespace rec = capture::recording;

constexpr int kFrames = 10;

class DeinterlaceStageTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("swimcap_distage_" + std::to_string(::getpid()));
    fs::create_directories(dir_ / "node");
    const std::string cmd =
        "ffmpeg -v error -y -f lavfi -i 'testsrc2=size=160x120:rate=50' -vf interlace=scan=bff:lowpass=off "
        "-frames:v " + std::to_string(kFrames) + " -c:v ffv1 -pix_fmt yuv420p " + (dir_ / "node" / "lat-1.mkv").string();
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    rec::Manifest m;
    m.take = "t";
    m.node = "node";
    m.state = "stopped";
    rec::ManifestCamera c;
    c.name = "lat-1";
    c.backend = "sim";
    c.format = {"yuv420p", 160, 120, 25, 1, "bottom-first"};
    c.container = "matroska", c.codec = "ffv1", c.status = "ok";
    c.files = {"lat-1.mkv"};
    c.frames_csv = "lat-1.frames.csv";
    c.frames_written = kFrames;
    m.cameras.push_back(c);
    ASSERT_TRUE(rec::WriteManifest((dir_ / "node" / "manifest.json").string(), m));
    std::ofstream csv(dir_ / "node" / "lat-1.frames.csv");
    csv << rec::FramesCsvHeader() << '\n';
    for (int i = 0; i < kFrames; ++i) {
      rec::FrameRecord r;
      r.index = i;
      r.sequence = static_cast<std::uint64_t>(i);
      r.device_ns = kInvalidTimeNs;
      r.host_ns = r.session_ns = 1000000000LL + 40000000LL * i;
      r.uncertainty_ns = 0;
      csv << rec::FormatFrameRecord(r);
    }
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static DeinterlaceStageOptions Options(const std::string& out) {
    DeinterlaceStageOptions o;
    o.input = (dir_ / "node").string();
    o.cameras = {"lat-1"};
    o.out_dir = (dir_ / out).string();
    o.mode = FieldMode::kYadif;
    return o;
  }
  static std::string Bytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    EXPECT_TRUE(in) << p;
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  static fs::path dir_;
};
fs::path DeinterlaceStageTest::dir_;

TEST_F(DeinterlaceStageTest, SelectedPicturesAreTheSameAsInAWholeRun) {
  const DeinterlaceStageSummary whole = RunDeinterlaceStage(Options("whole"), nullptr);
  ASSERT_EQ(whole.cameras.size(), 1u);
  EXPECT_EQ(whole.cameras[0].pictures, 2 * kFrames);

  DeinterlaceStageOptions o = Options("some");
  o.output_name = "side";
  o.pictures = {5, 6, 13};
  int reported = 0;
  o.on_picture = [&] { ++reported; };
  const DeinterlaceStageSummary s = RunDeinterlaceStage(o, nullptr);
  ASSERT_EQ(s.cameras.size(), 1u);
  EXPECT_EQ(s.cameras[0].camera, "side");
  EXPECT_EQ(s.cameras[0].pictures, 3);
  EXPECT_EQ(reported, 3);
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir_ / "some" / "side")) files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files, (std::vector<std::string>{"field_000005.png", "field_000006.png", "field_000013.png", "fields.csv"}));
  for (int p : {5, 6, 13}) {
    const std::string name = fmt::format("field_{:06}.png", p);
    EXPECT_EQ(Bytes(dir_ / "some" / "side" / name), Bytes(dir_ / "whole" / "lat-1" / name)) << name;
  }
  std::ifstream csv(dir_ / "some" / "side" / "fields.csv");
  std::string line;
  int rows = -1;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 3);
}

TEST_F(DeinterlaceStageTest, BadSelectionsAreNamed) {
  DeinterlaceStageOptions o = Options("bad");
  o.pictures = {4, 2 * kFrames + 6};
  try {
    RunDeinterlaceStage(o, nullptr);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("1 of the 2 pictures asked for are not in the media"), std::string::npos)
        << e.what();
  }
  o = Options("bad");
  o.cameras.clear();
  o.cameras = {"lat-1", "lat-2"};
  o.output_name = "x";
  EXPECT_THROW(o.Check(), OptionsError);
  o = Options("bad");
  o.output_name = "a/b";
  EXPECT_THROW(o.Check(), OptionsError);
}

// A node restarted during the take recorded the rest of it in <node>/part2/ (frames.csv
// indices and the device sequence start again at 0, the camera has a new phase): the
// media source and the timing see one continuous camera.
TEST_F(DeinterlaceStageTest, PartFoldersOfARestartedNodeAreOneCamera) {
  const fs::path node = dir_ / "restarted";
  fs::create_directories(node / "part2");
  const std::string whole = (dir_ / "node" / "lat-1.mkv").string();
  // Part 1 holds frames 0..5 of the fixture's recording, part 2 frames 6..9 (FFV1: lossless).
  ASSERT_EQ(std::system(("ffmpeg -v error -y -i " + whole + " -vf \"select='lt(n\\,6)'\" -fps_mode passthrough "
                         "-c:v ffv1 -pix_fmt yuv420p " + (node / "lat-1.mkv").string()).c_str()), 0);
  ASSERT_EQ(std::system(("ffmpeg -v error -y -i " + whole + " -vf \"select='gte(n\\,6)'\" -fps_mode passthrough "
                         "-c:v ffv1 -pix_fmt yuv420p " + (node / "part2" / "lat-1.mkv").string()).c_str()), 0);
  rec::Manifest m;
  m.take = "t";
  m.node = "restarted";
  m.state = "failed";
  rec::ManifestCamera c;
  c.name = "lat-1";
  c.backend = "sim";
  c.format = {"yuv420p", 160, 120, 25, 1, "bottom-first"};
  c.container = "matroska", c.codec = "ffv1", c.status = "error";
  c.files = {"lat-1.mkv"};
  c.frames_csv = "lat-1.frames.csv";
  c.frames_written = 6;
  m.cameras.push_back(c);
  ASSERT_TRUE(rec::WriteManifest((node / "manifest.json").string(), m));
  m.state = "stopped";
  m.cameras[0].status = "ok";
  m.cameras[0].frames_written = 4;
  ASSERT_TRUE(rec::WriteManifest((node / "part2" / "manifest.json").string(), m));
  // True frame starts: part 1 at 1 s + 40 ms k, part 2 (after a 3-frame gap, new phase
  // +7 ms) at 1.367 s + 40 ms k; timestamps late by 0..3 ms (0 at the first and last).
  const auto truth = [](int part, int k) {
    return part == 1 ? 1000000000LL + 40000000LL * k : 1367000000LL + 40000000LL * k;
  };
  const std::int64_t late[2][6] = {{0, 1200000, 3000000, 400000, 2100000, 0}, {0, 2500000, 700000, 0}};
  for (int part : {1, 2}) {
    std::ofstream csv(part == 1 ? node / "lat-1.frames.csv" : node / "part2" / "lat-1.frames.csv");
    csv << rec::FramesCsvHeader() << '\n';
    for (int k = 0; k < (part == 1 ? 6 : 4); ++k) {
      rec::FrameRecord r;
      r.index = k;
      r.sequence = static_cast<std::uint64_t>(k);
      r.device_ns = kInvalidTimeNs;
      r.host_ns = r.session_ns = truth(part, k) + late[part - 1][k];
      r.uncertainty_ns = 0;
      csv << rec::FormatFrameRecord(r);
    }
  }

  // Media: ten pictures, indices 0..9, the recording's frames in order across the parts.
  MediaSource parts(node.string(), "lat-1");
  EXPECT_EQ(parts.count(), 10);
  MediaSource reference((dir_ / "node").string(), "lat-1");
  MediaFrame a, b;
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE(parts.Next(a)) << "picture " << i;
    ASSERT_TRUE(reference.Next(b));
    EXPECT_EQ(a.index, i);
    EXPECT_EQ(a.record.segment, i < 6 ? 0u : 1u);
    ASSERT_EQ(a.bgr.size(), b.bgr.size());
    EXPECT_EQ(cv::norm(a.bgr, b.bgr, cv::NORM_INF), 0) << "picture " << i;
  }
  EXPECT_FALSE(parts.Next(a));

  // Timing: one timeline; each part's frame clock fitted on its own puts every field at its
  // true instant (one line over both parts would be 7 ms off in one of them).
  const std::vector<timing::CameraTimeline> timelines = timing::ReadTakeTimelines(node.string());
  ASSERT_EQ(timelines.size(), 1u);
  EXPECT_EQ(timelines[0].frames.size(), 10u);
  EXPECT_EQ(timelines[0].part_begin, (std::vector<std::size_t>{0, 6}));
  timing::FrameClockFit fit;
  const std::vector<timing::FieldTime> fields = timing::FieldTimes(timelines[0], timing::TimingOptions{}, nullptr, &fit);
  EXPECT_TRUE(fit.fitted) << fit.why_not;
  ASSERT_EQ(fields.size(), 20u);
  for (const timing::FieldTime& f : fields) {
    const int part = f.frame < 6 ? 1 : 2;
    const std::int64_t want = truth(part, static_cast<int>(part == 1 ? f.frame : f.frame - 6)) + 20000000LL * f.field;
    EXPECT_NEAR(static_cast<double>(f.time.ns()), static_cast<double>(want), 1000.0)
        << "frame " << f.frame << " field " << f.field;
  }
}

// capture/recording TakeReader decodes every frame of a PAL DV recording (it once drained
// its frame-threaded decoder at the first EAGAIN and then failed every later frame), and
// its luma is the picture the media source (OpenCV's FFmpeg reader) gives.
TEST_F(DeinterlaceStageTest, TakeReaderDecodesEveryPalDvFrame) {
  constexpr int kDvFrames = 8;
  const fs::path node = dir_ / "dv-node";
  fs::create_directories(node);
  ASSERT_EQ(std::system(("ffmpeg -v error -y -f lavfi -i 'testsrc2=size=720x576:rate=25' -vf setfield=bff -frames:v " +
                         std::to_string(kDvFrames) + " -c:v dvvideo -pix_fmt yuv420p -f dv " + (node / "bottom-1.dv").string())
                            .c_str()),
            0);
  rec::Manifest m;
  m.take = "t";
  m.node = "dv-node";
  m.state = "stopped";
  rec::ManifestCamera c;
  c.name = "bottom-1";
  c.backend = "sim";
  c.format = {"dv", 720, 576, 25, 1, "bottom-first"};
  c.container = "dv", c.codec = "dvvideo", c.status = "ok";
  c.files = {"bottom-1.dv"};
  c.frames_csv = "bottom-1.frames.csv";
  c.frames_written = kDvFrames;
  m.cameras.push_back(c);
  ASSERT_TRUE(rec::WriteManifest((node / "manifest.json").string(), m));
  {
    std::ofstream csv(node / "bottom-1.frames.csv");
    csv << rec::FramesCsvHeader() << '\n';
    for (int k = 0; k < kDvFrames; ++k) {
      rec::FrameRecord r;
      r.index = k;
      r.sequence = static_cast<std::uint64_t>(k);
      r.device_ns = kInvalidTimeNs;
      r.host_ns = r.session_ns = 1000000000LL + 40000000LL * k;
      r.uncertainty_ns = 0;
      csv << rec::FormatFrameRecord(r);
    }
  }
  auto take = rec::TakeReader::Open(node.string());
  ASSERT_TRUE(take.ok()) << take.error().ToString();
  auto cam = take->OpenCamera("bottom-1", rec::DecodeTo::kGray);
  ASSERT_TRUE(cam.ok()) << cam.error().ToString();
  MediaSource source(node.string(), "bottom-1");
  rec::DecodedFrame f;
  MediaFrame g;
  for (int k = 0; k < kDvFrames; ++k) {
    auto more = (*cam)->Next(f);
    ASSERT_TRUE(more.ok()) << "frame " << k << ": " << more.error().ToString();
    ASSERT_TRUE(*more) << "frame " << k;
    EXPECT_EQ(f.record.index, k);
    ASSERT_EQ(f.width, 720);
    ASSERT_EQ(f.height, 576);
    ASSERT_TRUE(source.Next(g));
    cv::Mat luma;
    cv::cvtColor(g.bgr, luma, cv::COLOR_BGR2GRAY);
    const cv::Mat ours(576, 720, CV_8UC1, f.data.data());
    // OpenCV's BGR -> gray vs the decoder's own Y plane: BT.601 rounding apart.
    EXPECT_LT(cv::norm(ours, luma, cv::NORM_L1) / (720.0 * 576.0), 3.0) << "frame " << k;
  }
  auto end = (*cam)->Next(f);
  ASSERT_TRUE(end.ok()) << end.error().ToString();
  EXPECT_FALSE(*end);
}

}  // namespace
}  // namespace swimcap::processing::deinterlace
