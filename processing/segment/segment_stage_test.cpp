// RunSegmentStage over recorded-take node folders (manifest.json + frames.csv + FFV1 media,
// made here with ffmpeg): a dark box moving 8 px per field (filmed at 50 fields/s and
// interlaced bottom field first, as PAL) in front of a noisy background, an empty take of
// the same background. Frames, field-native fields and bobbed fields must put the box where
// it was at each field's instant; a frame range writes only those frames; a selection of
// pictures gives the same masks under its output numbers; bad input is named.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/recording/sidecar/frames_csv.h"
#include "capture/recording/sidecar/manifest.h"
#include "common/time.h"
#include "processing/io/input_error.h"
#include "processing/segment/segment_stage.h"

namespace swimcap::processing::segment {
namespace {

namespace fs = std::filesystem;
namespace rec = capture::recording;

constexpr int kFrames = 8;

class SegmentStageTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("swimcap_segstage_" + std::to_string(::getpid()));
    fs::create_directories(dir_ / "empty" / "node");
    fs::create_directories(dir_ / "swim" / "node");
    // Grey on grey: 4:2:0 chroma spans both fields of a frame, so a coloured box would leave
    // its chroma in the other field's rows; neutral colours keep the fields apart.
    const std::string bg = "color=c=0x808080:size=320x240:rate=50,noise=alls=4:allf=t";
    const std::string cmd =
        "ffmpeg -v error -y -f lavfi -i '" + bg + "' -vf interlace=scan=bff:lowpass=off -frames:v 12 -c:v ffv1 -pix_fmt yuv420p " +
        (dir_ / "empty" / "node" / "lat-1.mkv").string() + " && ffmpeg -v error -y -f lavfi -i '" + bg +
        "' -f lavfi -i color=c=0x202020:size=60x40:rate=50 -filter_complex \"[0][1]overlay=x='20+400*t':y=100,"
        "interlace=scan=bff:lowpass=off\" -frames:v " + std::to_string(kFrames) + " -c:v ffv1 -pix_fmt yuv420p " +
        (dir_ / "swim" / "node" / "lat-1.mkv").string();
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    WriteNode(dir_ / "empty" / "node", 12);
    WriteNode(dir_ / "swim" / "node", kFrames);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static void WriteNode(const fs::path& node, int frames) {
    rec::Manifest m;
    m.take = "t";
    m.node = "node";
    m.state = "stopped";
    rec::ManifestCamera c;
    c.name = "lat-1";
    c.backend = "sim";
    c.format = {"yuv420p", 320, 240, 25, 1, "bottom-first"};
    c.container = "matroska", c.codec = "ffv1", c.status = "ok";
    c.files = {"lat-1.mkv"};
    c.frames_csv = "lat-1.frames.csv";
    c.frames_written = static_cast<std::uint64_t>(frames);
    m.cameras.push_back(c);
    ASSERT_TRUE(rec::WriteManifest((node / "manifest.json").string(), m));
    std::ofstream csv(node / "lat-1.frames.csv");
    csv << rec::FramesCsvHeader() << '\n';
    for (int i = 0; i < frames; ++i) {
      rec::FrameRecord r;
      r.index = i;
      r.sequence = static_cast<std::uint64_t>(i);
      r.device_ns = kInvalidTimeNs;
      r.host_ns = r.session_ns = 1000000000LL + 40000000LL * i;
      r.uncertainty_ns = 0;
      csv << rec::FormatFrameRecord(r);
    }
  }

  SegmentStageOptions Options(const std::string& out) const {
    SegmentStageOptions o;
    o.input = (dir_ / "swim" / "node").string();
    o.background = (dir_ / "empty" / "node").string();
    o.camera = "lat-1";
    o.out_dir = (dir_ / out).string();
    return o;
  }

  /// Box centre x and area of a mask file.
  static std::pair<double, double> Box(const fs::path& png) {
    const cv::Mat m = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
    EXPECT_FALSE(m.empty()) << png;
    const cv::Moments mo = cv::moments(m, true);
    return {mo.m00 > 0 ? mo.m10 / mo.m00 : -1, mo.m00};
  }

  static fs::path dir_;
};
fs::path SegmentStageTest::dir_;

TEST_F(SegmentStageTest, FieldNativeFieldsShowTheBoxAtEachFieldInstant) {
  SegmentStageOptions o = Options("fields");
  o.pictures = Pictures::kFields;
  const SegmentStageSummary s = RunSegmentStage(o, nullptr);
  EXPECT_EQ(s.masks, 2 * kFrames);
  EXPECT_EQ(s.learned, 24);  // both fields of the 12 empty frames, one model per parity
  for (int p = 0; p < 2 * kFrames; ++p) {
    const fs::path png = dir_ / "fields" / "lat-1" / fmt::format("field_{:06}.png", p);
    const cv::Mat m = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(m.rows, 120) << png;
    const auto [x, area] = Box(png);
    // Field p was filmed at 50 Hz instant p: the box's left edge at 20 + 8 p.
    EXPECT_NEAR(x, 20 + 8 * p + 30, 1.5) << png;
    EXPECT_NEAR(area, 60 * 20, 60 * 20 * 0.06) << png;
  }
  std::ifstream csv(dir_ / "fields" / "lat-1.area.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "picture,frame,field,area_px");
}

// Field-native learning spreads its pictures over the empty take for each parity: a
// limit equal to the empty take's frame count (once a step of exactly two pictures,
// which learned only parity 0 and failed with "no picture to learn") and one below it.
TEST_F(SegmentStageTest, FieldNativeLearningLimitsFeedBothParities) {
  for (const int limit : {12, 5, 7}) {
    SegmentStageOptions o = Options(fmt::format("fields_limit{}", limit));
    o.pictures = Pictures::kFields;
    o.max_learn = limit;
    SegmentStageSummary s;
    ASSERT_NO_THROW(s = RunSegmentStage(o, nullptr)) << "max_learn " << limit;
    EXPECT_EQ(s.learned, 2 * limit) << "max_learn " << limit;
    EXPECT_EQ(s.masks, 2 * kFrames);
  }
}

TEST_F(SegmentStageTest, BobbedFieldsAndFramesAndARange) {
  SegmentStageOptions o = Options("bob");
  o.pictures = Pictures::kBob;
  EXPECT_EQ(RunSegmentStage(o, nullptr).masks, 2 * kFrames);
  for (int p = 1; p + 1 < 2 * kFrames; ++p) {  // the bob's first and last fields lack a neighbour
    const auto [x, area] = Box(dir_ / "bob" / "lat-1" / fmt::format("field_{:06}.png", p));
    EXPECT_NEAR(x, 20 + 8 * p + 30, 2.5) << p;
    EXPECT_NEAR(area, 60 * 40, 60 * 40 * 0.12) << p;
  }
  o = Options("range");
  o.first_frame = 3;
  o.last_frame = 5;
  const SegmentStageSummary s = RunSegmentStage(o, nullptr);
  EXPECT_EQ(s.masks, 3);
  for (int f = 0; f < kFrames; ++f)
    EXPECT_EQ(fs::exists(dir_ / "range" / "lat-1" / fmt::format("frame_{:06}.png", f)), f >= 3 && f <= 5) << f;
  // Woven frames: the box of both fields, 8 px apart.
  const auto [x, area] = Box(dir_ / "range" / "lat-1" / "frame_000004.png");
  EXPECT_NEAR(x, 20 + 8 * 8.5 + 30, 2.5);
  EXPECT_GT(area, 60 * 40);
}

std::string FileBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST_F(SegmentStageTest, ASelectionSegmentsOnlyThosePicturesUnderTheirOutputNumbers) {
  SegmentStageOptions whole = Options("sel_whole");
  whole.pictures = Pictures::kBob;
  RunSegmentStage(whole, nullptr);
  // Field 5 is used by outputs 0 and 1 (two frame sets), field 9 by output 2.
  SegmentStageOptions o = Options("sel");
  o.pictures = Pictures::kBob;
  o.output_name = "side";
  o.select = {{5, {0, 1}}, {9, {2}}};
  std::vector<std::int64_t> reported;
  o.on_mask = [&](std::int64_t n) { reported.push_back(n); };
  const SegmentStageSummary s = RunSegmentStage(o, nullptr);
  EXPECT_EQ(s.masks, 3);
  EXPECT_EQ(reported, (std::vector<std::int64_t>{0, 1, 2}));
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir_ / "sel" / "side")) files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files, (std::vector<std::string>{"frame_000000.png", "frame_000001.png", "frame_000002.png"}));
  // The same masks as segmenting every field (the bob filter saw the same neighbours).
  const fs::path w = dir_ / "sel_whole" / "lat-1";
  EXPECT_EQ(FileBytes(dir_ / "sel" / "side" / "frame_000000.png"), FileBytes(w / "field_000005.png"));
  EXPECT_EQ(FileBytes(dir_ / "sel" / "side" / "frame_000001.png"), FileBytes(w / "field_000005.png"));
  EXPECT_EQ(FileBytes(dir_ / "sel" / "side" / "frame_000002.png"), FileBytes(w / "field_000009.png"));
  std::ifstream csv(dir_ / "sel" / "side.area.csv");
  std::string header, row;
  std::getline(csv, header);
  EXPECT_EQ(header, "output,picture,frame,field,area_px");
  std::getline(csv, row);
  EXPECT_EQ(row.rfind("0,5,2,1,", 0), 0u) << row;

  // A picture the recording does not have is named.
  o = Options("sel_bad");
  o.pictures = Pictures::kBob;
  o.select = {{3, {0}}, {2 * kFrames + 4, {1}}};
  try {
    RunSegmentStage(o, nullptr);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("1 of the 2 pictures asked for are not in the input"), std::string::npos)
        << e.what();
  }
  o.select = {{3, {}}};
  EXPECT_THROW(RunSegmentStage(o, nullptr), OptionsError);
}

TEST_F(SegmentStageTest, BadInputIsNamed) {
  SegmentStageOptions o = Options("bad");
  o.camera = "lat-9";
  try {
    RunSegmentStage(o, nullptr);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("manifest.json: cameras: no camera 'lat-9' (it has: lat-1)"), std::string::npos)
        << e.what();
  }
  o = Options("bad");
  o.background = (dir_ / "nothing").string();
  EXPECT_THROW(RunSegmentStage(o, nullptr), InputError);
  o = Options("bad");
  o.last_frame = 1, o.first_frame = 2;
  EXPECT_THROW(RunSegmentStage(o, nullptr), OptionsError);
  o = Options("bad");
  o.first_frame = 50;
  try {
    RunSegmentStage(o, nullptr);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no frame in the range"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace swimcap::processing::segment
