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
#include "processing/pipeline/truth.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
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

/// Frame sets 0..5 over lat-1 and bottom-1: lat-1 alternates fields, bottom-1 misses set 4.
FrameSetTable Sets() {
  FrameSetTable t;
  t.cameras = {"lat-1", "bottom-1"};
  for (int i = 0; i < 6; ++i) {
    timing::FrameSet s;
    s.index = i;
    s.cameras.push_back({10 + i, i % 2, Duration(0)});
    s.cameras.push_back({i == 4 ? -1 : 20 + i / 2, 1, Duration(0)});
    t.sets.push_back(s);
  }
  return t;
}

TEST(SegmentStageOptionsFor, InterlacedCamerasAreSegmentedFieldNativeByDefault) {
  const PipelineOptions options = ParsePipelineConfig(kBase, "pipeline.toml", "/data");
  StageContext ctx = Context(options);
  ctx.first_set = 1;
  ctx.last_set = 5;
  for (TakeCamera& c : ctx.cameras) c.node_dir = "/data/take/n1";
  EXPECT_TRUE(SegmentsFieldNative(ctx, capture::FieldOrder::kBottomFirst));
  EXPECT_TRUE(SegmentsFieldNative(ctx, capture::FieldOrder::kTopFirst));
  EXPECT_FALSE(SegmentsFieldNative(ctx, capture::FieldOrder::kProgressive));
  const segment::SegmentStageOptions o =
      SegmentStageOptionsFor(ctx, ctx.cameras[1], ctx.cameras[1], capture::FieldOrder::kBottomFirst, Sets());
  EXPECT_EQ(o.pictures, segment::Pictures::kFields);
  // Picture 2 x frame + field -> the sets in range that use it; set 4 has no field.
  const std::map<std::int64_t, std::vector<std::int64_t>> want{{41, {1}}, {43, {2, 3}}, {45, {5}}};
  EXPECT_EQ(o.select, want);
  EXPECT_EQ(SegmentOptionsJson(ctx).at("field_native"), true);
  // Progressive: whole frames.
  const segment::SegmentStageOptions p =
      SegmentStageOptionsFor(ctx, ctx.cameras[0], ctx.cameras[0], capture::FieldOrder::kProgressive, Sets());
  EXPECT_EQ(p.pictures, segment::Pictures::kFrames);
  EXPECT_EQ(p.select.begin()->first, 11);
  // The hull carves each field with its own camera model: the field table is segment's.
  EXPECT_EQ(HullStageOptionsFor(ctx).field_table, "/data/take/processed/segment/fields.csv");
}

TEST(SegmentStageOptionsFor, FieldNativeOffSegmentsBobbedFieldsAndTheHullFullFrames) {
  const PipelineOptions options =
      ParsePipelineConfig(std::string(kBase) + "[segment]\nfield_native = false\n", "pipeline.toml", "/data");
  StageContext ctx = Context(options);
  for (TakeCamera& c : ctx.cameras) c.node_dir = "/data/take/n1";
  EXPECT_FALSE(SegmentsFieldNative(ctx, capture::FieldOrder::kBottomFirst));
  const segment::SegmentStageOptions o =
      SegmentStageOptionsFor(ctx, ctx.cameras[1], ctx.cameras[1], capture::FieldOrder::kBottomFirst, Sets());
  EXPECT_EQ(o.pictures, segment::Pictures::kBob);
  EXPECT_EQ(HullStageOptionsFor(ctx).field_table, "");
  EXPECT_EQ(SegmentOptionsJson(ctx).at("field_native"), false);
}

TEST(MaskField, FieldOfASetFromTheFieldOrder) {
  const timing::FieldRef first{7, 0, Duration(0)}, second{7, 1, Duration(0)}, none{-1, 0, Duration(0)};
  EXPECT_EQ(MaskField(first, capture::FieldOrder::kBottomFirst, true), Field::kBottom);
  EXPECT_EQ(MaskField(second, capture::FieldOrder::kBottomFirst, true), Field::kTop);
  EXPECT_EQ(MaskField(first, capture::FieldOrder::kTopFirst, true), Field::kTop);
  EXPECT_EQ(MaskField(second, capture::FieldOrder::kTopFirst, true), Field::kBottom);
  EXPECT_EQ(MaskField(none, capture::FieldOrder::kBottomFirst, true), Field::kFrame);
  EXPECT_EQ(MaskField(second, capture::FieldOrder::kBottomFirst, false), Field::kFrame);
}

TEST(FieldMaskToFrame, EachFrameRowTakesItsFieldRow) {
  // Field rows r = 0, 1, 2 hold 10, 20, 30; a 6-row frame.
  cv::Mat field(3, 2, CV_8UC1);
  for (int r = 0; r < 3; ++r) field.row(r).setTo(10 * (r + 1));
  const cv::Mat top = FieldMaskToFrame(field, Field::kTop, 6);  // frame rows 0, 2, 4
  const cv::Mat bottom = FieldMaskToFrame(field, Field::kBottom, 6);  // frame rows 1, 3, 5
  ASSERT_EQ(top.size(), cv::Size(2, 6));
  ASSERT_EQ(bottom.size(), cv::Size(2, 6));
  const int want_top[] = {10, 10, 20, 20, 30, 30}, want_bottom[] = {10, 10, 10, 20, 20, 30};
  for (int y = 0; y < 6; ++y) {
    EXPECT_EQ(top.at<std::uint8_t>(y, 1), want_top[y]) << "row " << y;
    EXPECT_EQ(bottom.at<std::uint8_t>(y, 0), want_bottom[y]) << "row " << y;
  }
  EXPECT_EQ(FieldMaskToFrame(field, Field::kFrame, 6).rows, 3);  // full-frame masks unchanged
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

// The sim's motion offset in <camera>.faults.json: absent (files from before it) is 0, a
// value is read, a bad one is an error naming the file and the field.
TEST(TruthFiles, MotionOffsetIsReadFromFaultsJson) {
  TempDir dir;
  const std::string path = dir.path() + "/lat-1.faults.json";
  std::ofstream(path) << R"({"epoch_ns": 5, "period_ns": 40000000})";
  EXPECT_EQ(ReadTruthMotionOffset(path), 0);
  EXPECT_EQ(ReadTruthEpoch(path), 5);
  std::ofstream(path) << R"({"epoch_ns": 5, "motion_offset_ns": -4900000000})";
  EXPECT_EQ(ReadTruthMotionOffset(path), -4900000000LL);
  std::ofstream(path) << R"({"epoch_ns": 5, "motion_offset_ns": "late"})";
  try {
    ReadTruthMotionOffset(path);
    FAIL() << "a non-integer motion_offset_ns was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr(path), HasSubstr("motion_offset_ns")));
  }
  // The truth stage's own record of it; a truth folder without one is from before it.
  EXPECT_EQ(ReadTruthStageMotionOffset(dir.path()), 0);
  std::ofstream(dir.path() + "/motion.json") << R"({"motion": "crawl", "motion_offset_ns": 7})";
  EXPECT_EQ(ReadTruthStageMotionOffset(dir.path()), 7);
}

// A node restarted during a take: the rest of the take is in part2 with the device
// sequence from 0 again, and the sim's record holds both starts. Every recorded frame gets
// its own start's truth (matched on sequence and device time), a frame of neither is an
// error naming the part's frames.csv and the frame.
TEST(TruthFiles, FramesOfARestartedNodeMatchTheirOwnStart) {
  timing::CameraParts parts;
  parts.frames_csv = {"take/n1/lat-1.frames.csv", "take/n1/part2/lat-1.frames.csv"};
  std::vector<TruthFrame> truth;
  auto frame_of = [](std::int64_t k) {  // world frame k, 40 ms apart
    TruthFrame f;
    f.delivered = true;
    f.device_time_ns = 40'000'000 * k;
    f.true_capture_ns = 1'000'000'000 + 40'000'000 * k;
    f.true_second_field_ns = f.true_capture_ns + 20'000'000;
    f.scene_time_ns = 40'000'000 * k;
    return f;
  };
  auto add_start = [&](std::int64_t first, int frames) {
    for (int s = 0; s < frames; ++s) {
      TruthFrame f = frame_of(first + s);
      f.sequence = static_cast<std::uint64_t>(s);
      truth.push_back(f);
    }
  };
  add_start(10, 6);  // first process: world frames 10..15
  add_start(40, 5);  // restarted: world frames 40..44, sequence from 0
  auto record = [](std::int64_t index, std::uint64_t sequence, std::int64_t k) {
    capture::recording::FrameRecord r;
    r.index = index;
    r.sequence = sequence;
    r.device_ns = 40'000'000 * k;
    return r;
  };
  parts.part_begin = {0, 4};
  parts.frames = {record(0, 0, 10), record(1, 1, 11), record(2, 2, 12), record(3, 3, 13),
                  record(4, 0, 40), record(5, 1, 41), record(6, 2, 42)};
  capture::recording::FrameRecord dropped = record(-1, 3, 43);
  dropped.status = capture::recording::FrameStatus::kDroppedDevice;
  parts.frames.push_back(dropped);  // no picture: no truth needed
  const std::vector<RecordedFrameTruth> matched = MatchRecordedFrames(parts, truth, "truth/lat-1.truth.csv");
  ASSERT_EQ(matched.size(), 7u);
  const std::int64_t world[] = {10, 11, 12, 13, 40, 41, 42};
  for (std::size_t i = 0; i < matched.size(); ++i) {
    EXPECT_EQ(matched[i].frame, static_cast<std::int64_t>(i));
    EXPECT_EQ(matched[i].truth.true_capture_ns, frame_of(world[i]).true_capture_ns) << i;
  }
  parts.frames.push_back(record(7, 9, 49));  // a frame the record does not have
  EXPECT_THAT([&] { MatchRecordedFrames(parts, truth, "truth/lat-1.truth.csv"); },
              ::testing::ThrowsMessage<InputError>(AllOf(HasSubstr("take/n1/part2/lat-1.frames.csv"),
                                                         HasSubstr("frame 7"), HasSubstr("sequence 9"),
                                                         HasSubstr("truth/lat-1.truth.csv"))));
}

}  // namespace
}  // namespace swimcap::processing::pipeline
