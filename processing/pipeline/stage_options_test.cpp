// How pipeline.toml reaches the stage APIs the steps call (stage_options.h), and the
// rewrite that keeps per-run wall times out of the stage outputs (MoveColumnsToSummary).
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "processing/io/input_error.h"
#include "processing/pipeline/stage_options.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class TempDir {
 public:
  TempDir() {
    char tmpl[] = "/tmp/stage_options_test.XXXXXX";
    path_ = ::mkdtemp(tmpl);
  }
  ~TempDir() { fs::remove_all(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// A context over a take with cameras lat-1 and bottom-1 of a rig that also has lat-2.
StageContext Context(const PipelineOptions& options) {
  StageContext ctx;
  ctx.take_dir = "/data/take";
  ctx.processed_dir = ctx.main_processed_dir = "/data/take/processed";
  ctx.options = &options;
  for (const char* name : {"lat-1", "lat-2", "bottom-1"}) {
    CameraModel m;
    m.name = name;
    ctx.rig.cameras.push_back(m);
  }
  for (const char* name : {"lat-1", "bottom-1"}) {
    TakeCamera c;
    c.node = "n1";
    c.camera = name;
    c.rig_name = name;
    ctx.cameras.push_back(c);
  }
  ctx.first_set = 3;
  ctx.last_set = 17;
  return ctx;
}

const char* kBase = "[take]\nrig = \"rig.yaml\"\nempty = \"empty\"\n";

TEST(HullStageOptionsFor, EveryHullKeyReachesTheHullStage) {
  const PipelineOptions options = ParsePipelineConfig(std::string(kBase) + R"(
[hull]
voxel = 0.02
min_agree = 3
min_views = 4
roi_margin = 0.25
threads = 3
smooth = 7
keep_largest = false
rule = "footprint"
)",
                                                      "pipeline.toml", "/data");
  const StageContext ctx = Context(options);
  const hull::HullStageOptions o = HullStageOptionsFor(ctx);
  EXPECT_EQ(o.rig_path, "/data/rig.yaml");
  EXPECT_EQ(o.silhouettes_dir, "/data/take/processed/segment");
  EXPECT_EQ(o.out_dir, "/data/take/processed/hull");
  EXPECT_DOUBLE_EQ(o.hull.voxel_size, 0.02);
  EXPECT_EQ(o.hull.min_agree, 3);
  EXPECT_EQ(o.hull.min_views, 4);
  EXPECT_DOUBLE_EQ(o.hull.roi_margin, 0.25);
  EXPECT_EQ(o.hull.threads, 3);
  EXPECT_EQ(o.surface.smoothing_iterations, 7);
  EXPECT_FALSE(o.keep_largest_component);
  EXPECT_EQ(o.hull.rule, hull::OccupancyRule::kFootprint);
  EXPECT_EQ(o.hull.exclude_cameras, std::vector<std::string>{"lat-2"});
  EXPECT_EQ(o.first_frame, 3);
  EXPECT_EQ(o.last_frame, 17);
  // The rule is part of the stage record's options: changing it reruns the hull.
  EXPECT_EQ(HullOptionsJson(ctx).at("rule"), "footprint");
}

TEST(HullStageOptionsFor, DefaultsAndBadRule) {
  const PipelineOptions options = ParsePipelineConfig(kBase, "pipeline.toml", "/data");
  const hull::HullStageOptions o = HullStageOptionsFor(Context(options));
  EXPECT_EQ(o.hull.rule, hull::OccupancyRule::kCentre);
  EXPECT_TRUE(o.keep_largest_component);
  EXPECT_EQ(o.surface.smoothing_iterations, 4);
  try {
    ParsePipelineConfig(std::string(kBase) + "[hull]\nrule = \"corner\"\n", "pool/pipeline.toml", "/data");
    FAIL() << "an unknown rule was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("pool/pipeline.toml:5"), HasSubstr("hull.rule"), HasSubstr("footprint")));
  }
}

TEST(MoveColumnsToSummary, WallTimesLeaveTheFileAndReachTheSummary) {
  TempDir dir;
  const std::string path = dir.path() + "/hull.csv";
  std::ofstream(path) << "frame,voxels,carve_ms,mesh_ms,roi\n0,10,4.5,1.0,full\n1,12,2.5,3.0,tracked\n";
  const nlohmann::json s = MoveColumnsToSummary(path, {"carve_ms", "mesh_ms"});
  EXPECT_EQ(ReadAll(path), "frame,voxels,roi\n0,10,full\n1,12,tracked\n");
  EXPECT_DOUBLE_EQ(s.at("carve_ms").at("mean").get<double>(), 3.5);
  EXPECT_DOUBLE_EQ(s.at("carve_ms").at("max").get<double>(), 4.5);
  EXPECT_DOUBLE_EQ(s.at("mesh_ms").at("max").get<double>(), 3.0);
  // The same table from another run (other times) is now byte for byte the same.
  const std::string again = dir.path() + "/again.csv";
  std::ofstream(again) << "frame,voxels,carve_ms,mesh_ms,roi\n0,10,9.0,0.5,full\n1,12,7.0,0.1,tracked\n";
  MoveColumnsToSummary(again, {"carve_ms", "mesh_ms"});
  EXPECT_EQ(ReadAll(again), ReadAll(path));
}

TEST(MoveColumnsToSummary, BadTablesAreNamed) {
  TempDir dir;
  const std::string path = dir.path() + "/track.csv";
  std::ofstream(path) << "frame,rms_mm\n0,3.0\n";
  EXPECT_THAT([&] { MoveColumnsToSummary(path, {"ms"}); },
              ::testing::ThrowsMessage<InputError>(AllOf(HasSubstr("track.csv"), HasSubstr("no column 'ms'"))));
  std::ofstream(path, std::ios::trunc) << "frame,ms\n0,x\n";
  EXPECT_THAT([&] { MoveColumnsToSummary(path, {"ms"}); },
              ::testing::ThrowsMessage<InputError>(AllOf(HasSubstr("line 2"), HasSubstr("expected a number"))));
  std::ofstream(path, std::ios::trunc) << "frame,ms\n0\n";
  EXPECT_THAT([&] { MoveColumnsToSummary(path, {"ms"}); }, ::testing::ThrowsMessage<InputError>(HasSubstr("line 2")));
  EXPECT_THAT([&] { MoveColumnsToSummary(dir.path() + "/none.csv", {"ms"}); },
              ::testing::ThrowsMessage<InputError>(HasSubstr("cannot read")));
}

}  // namespace
}  // namespace swimcap::processing::pipeline
