// The hull stage on field-native silhouettes: each camera's silhouette of a frame is one
// field (or a full frame) as a field table says, carved with that field's camera model;
// the hulls equal the straightforward carver's on the same field models, carvers are
// reused per combination of fields, and bad tables and wrong sizes are named.
#include "processing/hull/hull_stage.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/sim/rigs.h"
#include "processing/hull/hull_test_scenes.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::hull {
namespace {

namespace fs = std::filesystem;

class HullStageField : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("swimcap_hull_stage_{}", ::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    rig_ = sim::Pool6Rig();
    ASSERT_TRUE(WriteRigFile(rig_, (dir_ / "rig.yaml").string()));
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Camera c's field in frame f: frames 0 and 1 two different mixes of top, bottom and
  // full frames, frame 2 every camera's bottom field, frame 3 the mix of frame 1 again.
  static Field FieldOf(int c, int f) {
    if (f == 2) return Field::kBottom;
    const int code = (c + (f == 3 ? 1 : f)) % 3;
    return code == 0 ? Field::kTop : code == 1 ? Field::kBottom : Field::kFrame;
  }

  fs::path dir_;
  Rig rig_;
};

TEST_F(HullStageField, MixedFieldsEqualTheStraightforwardCarverOnFieldModels) {
  const int n_frames = 4;
  std::ofstream table(dir_ / "fields.csv");
  table << "camera,frame,field\n";
  HullOptions hull;
  hull.voxel_size = 0.03;
  hull.roi_margin = 0;
  hull.threads = 2;
  std::vector<std::size_t> expected;
  for (int f = 0; f < n_frames; ++f) {
    const body::PosedPrimitives solid = testing::SwimmerAt(Milliseconds(200 + 200 * f));
    std::vector<CameraModel> models;
    std::vector<cv::Mat> sils;
    for (std::size_t c = 0; c < rig_.cameras.size(); ++c) {
      const CameraModel& camera = rig_.cameras[c];
      const Field field = FieldOf(static_cast<int>(c), f);
      models.push_back(camera.ForField(field));
      sils.push_back(testing::SplatSilhouette(models.back(), solid));
      fs::create_directories(dir_ / "sil" / camera.name);
      ASSERT_TRUE(cv::imwrite((dir_ / "sil" / camera.name / fmt::format("frame_{:06}.png", f)).string(), sils.back()));
      table << camera.name << ',' << f << ',' << (field == Field::kTop ? "top" : field == Field::kBottom ? "bottom" : "frame")
            << '\n';
    }
    const VoxelGrid grid = VoxelGrid::Covering(*rig_.volume, hull.voxel_size);
    const Occupancy naive = NaiveCarve(models, grid, sils, 0, hull.min_views, VoxelRange::All(grid));
    std::size_t voxels = 0;
    for (std::uint8_t v : naive) voxels += v;
    expected.push_back(voxels);
  }
  table.close();
  HullStageOptions o;
  o.rig_path = (dir_ / "rig.yaml").string();
  o.silhouettes_dir = (dir_ / "sil").string();
  o.out_dir = (dir_ / "out").string();
  o.hull = hull;
  o.surface.smoothing_iterations = 0;
  o.write_points = false;
  o.field_table = (dir_ / "fields.csv").string();
  const HullStageSummary summary = RunHullStage(o, nullptr);
  EXPECT_EQ(summary.frames, n_frames);
  EXPECT_EQ(summary.carvers_built, 3);  // frame 3 reuses frame 1's carver
  EXPECT_EQ(summary.frames_with_empty_hull, 0);
  std::ifstream csv(dir_ / "out" / "hull.csv");
  std::string line;
  std::getline(csv, line);
  for (int f = 0; f < n_frames; ++f) {
    ASSERT_TRUE(std::getline(csv, line)) << "frame " << f;
    std::istringstream row(line);
    std::string frame, voxels;
    std::getline(row, frame, ',');
    std::getline(row, voxels, ',');
    EXPECT_EQ(std::stoi(frame), f);
    EXPECT_GT(expected[f], 100u);
    EXPECT_EQ(std::stoul(voxels), expected[f]) << "frame " << f;
  }

  // A frame the table does not cover: the table and the camera/frame named.
  {
    std::ofstream short_table(dir_ / "short.csv");
    std::ifstream full(dir_ / "fields.csv");
    std::string l;
    while (std::getline(full, l))
      if (l.find("," + std::to_string(n_frames - 1) + ",") == std::string::npos) short_table << l << '\n';
  }
  o.field_table = (dir_ / "short.csv").string();
  try {
    RunHullStage(o, nullptr);
    ADD_FAILURE() << "missing table rows accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), o.field_table);
    EXPECT_EQ(e.field(), fmt::format("camera {} frame {}", rig_.cameras[0].name, n_frames - 1));
  }
  // A full-frame silhouette where the table says top field.
  o.field_table = (dir_ / "fields.csv").string();
  const CameraModel& first = rig_.cameras[0];
  const std::string path = (dir_ / "sil" / first.name / "frame_000000.png").string();
  ASSERT_EQ(FieldOf(0, 0), Field::kTop);
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(first.intrinsics.height, first.intrinsics.width, CV_8UC1, cv::Scalar(0))));
  try {
    RunHullStage(o, nullptr);
    ADD_FAILURE() << "full frame accepted as a field";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(std::string(e.what()).find(fmt::format("the top field of rig camera '{}' is {}x{}", first.name,
                                                     first.intrinsics.width, first.intrinsics.height / 2)),
              std::string::npos)
        << e.what();
  }
  // A table with hull.field set as well is refused.
  o.hull.field = Field::kTop;
  EXPECT_THROW(o.Check(), OptionsError);
}

TEST(HullFieldTable, ParsesAndNamesBadLines) {
  const FieldTable table =
      ParseFieldTable("camera,frame,field\r\nlat1,0,top\n# comment\nlat1, 1 ,bottom\nbot,0,frame\n\n", "t.csv");
  ASSERT_EQ(table.size(), 3u);
  EXPECT_EQ(table.at({"lat1", 0}), Field::kTop);
  EXPECT_EQ(table.at({"lat1", 1}), Field::kBottom);
  EXPECT_EQ(table.at({"bot", 0}), Field::kFrame);
  auto field_of_error = [](const std::string& text) {
    try {
      ParseFieldTable(text, "t.csv");
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), "t.csv");
      return e.field();
    }
    return std::string("accepted");
  };
  EXPECT_TRUE(ParseFieldTable("", "t.csv").empty());  // the stage then names every frame missing
  EXPECT_EQ(field_of_error("camera,field,frame\n"), "line 1: column 'frame'");
  EXPECT_EQ(field_of_error("camera,frame,field\nlat1,0\n"), "line 2");
  EXPECT_EQ(field_of_error("camera,frame,field\nlat1,0,top,x\n"), "line 2");
  EXPECT_EQ(field_of_error("camera,frame,field\n,0,top\n"), "line 2: column 'camera'");
  EXPECT_EQ(field_of_error("camera,frame,field\nlat1,-1,top\n"), "line 2: column 'frame'");
  EXPECT_EQ(field_of_error("camera,frame,field\nlat1,1x,top\n"), "line 2: column 'frame'");
  EXPECT_EQ(field_of_error("camera,frame,field\nlat1,99999999999,top\n"), "line 2: column 'frame'");
  EXPECT_EQ(field_of_error("camera,frame,field\nlat1,0,odd\n"), "line 2: column 'field'");
  EXPECT_EQ(field_of_error("camera,frame,field\nlat1,0,top\nlat1,0,bottom\n"), "line 3");
  EXPECT_THROW(ReadFieldTable("/nonexistent/fields.csv"), InputError);
}

}  // namespace
}  // namespace swimcap::processing::hull
