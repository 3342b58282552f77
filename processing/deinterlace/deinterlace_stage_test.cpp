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

#include "capture/recording/sidecar/frames_csv.h"
#include "capture/recording/sidecar/manifest.h"
#include "common/time.h"
#include "processing/deinterlace/deinterlace_stage.h"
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

}  // namespace
}  // namespace swimcap::processing::deinterlace
