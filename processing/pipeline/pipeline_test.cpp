// Unit tests of the pipeline's pieces: pipeline.toml mapping and its errors, stage records
// and the skip decision, progress output (text and JSON lines), the captured stage log,
// the worker pool, base64.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "processing/io/input_error.h"
#include "processing/pipeline/captured_log.h"
#include "processing/pipeline/pipeline_options.h"
#include "processing/pipeline/progress_reporter.h"
#include "processing/pipeline/report_html.h"
#include "processing/pipeline/stage_record.h"
#include "processing/pipeline/worker_pool.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class TempDir {
 public:
  TempDir() {
    char tmpl[] = "/tmp/pipeline_test.XXXXXX";
    path_ = ::mkdtemp(tmpl);
  }
  ~TempDir() { fs::remove_all(path_); }
  const std::string& path() const { return path_; }
  std::string File(const std::string& name, const std::string& text) const {
    const std::string p = path_ + "/" + name;
    fs::create_directories(fs::path(p).parent_path());
    std::ofstream(p) << text;
    return p;
  }

 private:
  std::string path_;
};

std::string ErrorOf(const std::string& text) {
  try {
    ParsePipelineConfig(text, "pool/pipeline.toml", "/data/pool");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(PipelineConfig, DefaultsAndRelativePaths) {
  const PipelineOptions o = ParsePipelineConfig(R"(
[take]
rig = "rig.yaml"
empty = "../empty"
[take.cameras]
"n1/cam0" = "lat-1"
[hull]
voxel = 0.005
[truth]
dir = "truth"
[segment.modes]
"bottom-1" = "bottom"
)",
                                                "pipeline.toml", "/data/pool");
  EXPECT_EQ(o.take.rig, "/data/pool/rig.yaml");
  EXPECT_EQ(o.take.empty, "/data/empty");
  EXPECT_EQ(o.truth.dir, "/data/pool/truth");
  EXPECT_EQ(o.take.camera_names.at("n1/cam0"), "lat-1");
  EXPECT_DOUBLE_EQ(o.hull.voxel, 0.005);
  EXPECT_EQ(o.timing.field_interval, Milliseconds(40));
  EXPECT_EQ(o.fields.mode, FieldMode::kBob);
  EXPECT_EQ(o.track.chain, "swim-right");
  EXPECT_EQ(o.track.init, "auto");
  EXPECT_EQ(o.segment.modes.at("bottom-1"), "bottom");
}

TEST(PipelineConfig, ErrorsNameFileLineAndKey) {
  const std::string base = "[take]\nrig = \"r.yaml\"\nempty = \"e\"\n";
  EXPECT_THAT(ErrorOf(base + "[hull]\nvoxle = 0.01\n"),
              AllOf(HasSubstr("pool/pipeline.toml:5"), HasSubstr("unknown key 'hull.voxle'"), HasSubstr("voxel")));
  EXPECT_THAT(ErrorOf(base + "[hull]\nvoxel = 2.0\n"), AllOf(HasSubstr(":5"), HasSubstr("hull.voxel")));
  EXPECT_THAT(ErrorOf(base + "[timing]\nfield_interval = 20\n"), HasSubstr("timing.field_interval"));
  EXPECT_THAT(ErrorOf(base + "[fields]\nmode = \"blend\"\n"), AllOf(HasSubstr("fields.mode"), HasSubstr("bob")));
  EXPECT_THAT(ErrorOf(base + "[segment.modes]\n\"lat-1\" = \"side\"\n"), HasSubstr("segment.modes.lat-1"));
  EXPECT_THAT(ErrorOf(base + "[track]\ninit = \"truth\"\n"), AllOf(HasSubstr("track.init"), HasSubstr("[truth]")));
  EXPECT_THAT(ErrorOf(base + "[track]\nreacquire_prescreen = -1\n"), HasSubstr("track.reacquire_prescreen"));
  EXPECT_THAT(ErrorOf(base + "[track]\npelvis_head_joints = 1\n"), HasSubstr("track.pelvis_head_joints"));
  EXPECT_THAT(ErrorOf("[take]\nrig = \"r.yaml\"\n"), HasSubstr("take.empty"));
  EXPECT_THAT(ErrorOf("[take\n"), HasSubstr("pool/pipeline.toml:1"));
  EXPECT_EQ(ErrorOf(base), "");
}

TEST(PipelineConfig, ExampleFileParses) {
  const char* source = std::getenv("SWIMCAP_SOURCE_DIR");
  ASSERT_NE(source, nullptr);
  const PipelineOptions o = ReadPipelineConfig(std::string(source) + "/deploy/config/pipeline.example.toml");
  EXPECT_EQ(o.report.overlays, 3);
  EXPECT_EQ(o.track.reacquire_prescreen, 6);
  EXPECT_TRUE(o.track.match_pelvis_head);
  EXPECT_TRUE(o.track.pelvis_head_joints);
  EXPECT_TRUE(o.truth.dir.empty());
}

TEST(Stages, NamesRoundTrip) {
  for (Stage s : kAllStages) EXPECT_EQ(ParseStage(StageName(s)), s);
  EXPECT_FALSE(ParseStage("carve").has_value());
}

TEST(StageRecord, SkipOnlyWhenNothingChanged) {
  TempDir dir;
  const std::string input = dir.File("take/cam.frames.csv", "index\n0\n");
  const std::string output = dir.File("take/processed/timing/sets.csv", "set\n0\n");
  StageRecord r;
  r.stage = "timing";
  r.status = "done";
  r.software_version = SoftwareVersion();
  r.options = {{"field_interval_ns", 40000000}};
  r.inputs.push_back(StampFile(input, dir.path() + "/take"));
  r.outputs.push_back(StampFile(output, dir.path() + "/take"));
  EXPECT_EQ(r.inputs[0].path, "cam.frames.csv");  // relative to the take
  EXPECT_EQ(r.inputs[0].size, 8);
  EXPECT_EQ(r.inputs[0].sha256.size(), 64u);
  WriteStageRecord(r, dir.path() + "/take/processed/timing");
  const std::optional<StageRecord> back = ReadStageRecord(dir.path() + "/take/processed/timing");
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->OutputsDigest(), r.OutputsDigest());
  const std::string root = dir.path() + "/take";
  EXPECT_EQ(WhyRerun(*back, r, root), "");

  StageRecord other = r;
  other.options["field_interval_ns"] = 20000000;
  EXPECT_EQ(WhyRerun(*back, other, root), "options changed");
  other = r;
  other.software_version = "9.9.9";
  EXPECT_THAT(WhyRerun(*back, other, root), HasSubstr("software version"));
  other = r;
  other.upstream = {{"timing", "abc"}};
  EXPECT_THAT(WhyRerun(*back, other, root), HasSubstr("earlier stage"));

  // Same content rewritten (new mtime): still unchanged, the hash says so.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  dir.File("take/cam.frames.csv", "index\n0\n");
  EXPECT_EQ(WhyRerun(*back, r, root), "");
  // Different content of the same size: rerun.
  dir.File("take/cam.frames.csv", "index\n1\n");
  EXPECT_THAT(WhyRerun(*back, r, root), HasSubstr("input changed: cam.frames.csv"));
  dir.File("take/cam.frames.csv", "index\n0\n");
  fs::remove(output);
  EXPECT_THAT(WhyRerun(*back, r, root), HasSubstr("output missing"));

  StageRecord running = r;
  running.status = "running";
  EXPECT_THAT(WhyRerun(running, r, root), HasSubstr("did not finish"));
}

TEST(StageRecord, MalformedRecordNamesTheField) {
  TempDir dir;
  dir.File("s/stage.json", R"({"stage":"hull","status":"done","software_version":"x","first_set":0,"last_set":1,
                               "inputs":[{"path":"a","size":"big","mtime_ns":0}],"outputs":[],"upstream":{}})");
  try {
    ReadStageRecord(dir.path() + "/s");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("stage.json"), HasSubstr("inputs[0].size")));
  }
  dir.File("t/stage.json", "{not json");
  EXPECT_THROW(ReadStageRecord(dir.path() + "/t"), InputError);
  EXPECT_FALSE(ReadStageRecord(dir.path() + "/none").has_value());
}

std::string Capture(ProgressMode mode, const std::function<void(ProgressReporter&)>& body) {
  std::FILE* f = std::tmpfile();
  {
    ProgressReporter p(mode, f, false);
    body(p);
  }
  std::rewind(f);
  std::string out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
  std::fclose(f);
  return out;
}

TEST(ProgressReporter, JsonLines) {
  const std::string out = Capture(ProgressMode::kJson, [](ProgressReporter& p) {
    p.Plan({"timing", "hull"});
    p.StageSkip("timing", "unchanged");
    p.StageStart("hull", 8, "hulls");
    for (int i = 0; i < 8; ++i) p.Advance();
    p.Log("frame 3: phantom volume");
    p.StageDone("hull", 1.5);
    p.StageFail("segment", "lat-2", 17, "bad picture");
    p.Done(2.0);
  });
  std::vector<nlohmann::json> events;
  std::stringstream ss(out);
  std::string line;
  while (std::getline(ss, line)) {
    events.push_back(nlohmann::json::parse(line));  // every line is one JSON object
  }
  ASSERT_GE(events.size(), 8u);
  EXPECT_EQ(events.front()["event"], "plan");
  EXPECT_EQ(events[1]["event"], "stage_skip");
  EXPECT_EQ(events[2]["event"], "stage_start");
  EXPECT_EQ(events[2]["total"], 8);
  bool saw_end = false;
  for (const auto& e : events) {
    if (e["event"] == "progress" && e["done"] == 8) {
      saw_end = true;
      EXPECT_DOUBLE_EQ(e["overall"].get<double>(), 1.0);  // 1 skipped + 1 complete of 2
    }
    if (e["event"] == "stage_fail") {
      EXPECT_EQ(e["camera"], "lat-2");
      EXPECT_EQ(e["frame"], 17);
    }
  }
  EXPECT_TRUE(saw_end);
  EXPECT_EQ(events.back()["event"], "done");
}

TEST(ProgressReporter, TextAndQuiet) {
  const std::string text = Capture(ProgressMode::kText, [](ProgressReporter& p) {
    p.Plan({"segment"});
    p.StageStart("segment", 4, "masks");
    p.Advance(4);
    p.StageDone("segment", 0.5);
  });
  EXPECT_THAT(text, HasSubstr("run: segment"));
  EXPECT_THAT(text, HasSubstr("4/4 masks"));
  EXPECT_THAT(text, HasSubstr("segment    done in 0.5 s"));
  EXPECT_EQ(Capture(ProgressMode::kQuiet, [](ProgressReporter& p) {
              p.Plan({"x"});
              p.StageStart("x", 1, "y");
              p.Advance();
            }),
            "");
  EXPECT_EQ(ProgressReporter::Bar(0.5, 10), "[#####.....]");
  EXPECT_EQ(ProgressReporter::FormatSeconds(65), "1:05");
  EXPECT_EQ(ProgressReporter::FormatSeconds(-1), "--");
}

TEST(CapturedLog, LinesReachTheCallback) {
  std::vector<std::string> lines;
  {
    CapturedLog log([&](const std::string& l) { lines.push_back(l); });
    std::fprintf(log.file(), "hull: 3/40\nhull: frame 7: EMPTY HULL\npartial");
    log.Close();
  }
  ASSERT_EQ(lines.size(), 3u);
  long done = 0, total = 0;
  EXPECT_TRUE(ParseProgressLine(lines[0], &done, &total));
  EXPECT_EQ(done, 3);
  EXPECT_EQ(total, 40);
  EXPECT_FALSE(ParseProgressLine(lines[1], &done, &total));
  EXPECT_EQ(lines[2], "partial");
}

TEST(WorkerPool, RunsEveryJobAndRethrowsTheFirstFailure) {
  std::atomic<int> sum{0};
  RunJobs(10, 3, [&](int i) { sum += i; });
  EXPECT_EQ(sum, 45);
  EXPECT_THROW(RunJobs(10, 2, [](int i) {
                 if (i == 4) throw std::runtime_error("job 4");
               }),
               std::runtime_error);
}

TEST(ReportHtml, Base64AndPage) {
  EXPECT_EQ(Base64({}), "");
  EXPECT_EQ(Base64({'f'}), "Zg==");
  EXPECT_EQ(Base64({'f', 'o'}), "Zm8=");
  EXPECT_EQ(Base64({'f', 'o', 'o', 'b', 'a', 'r'}), "Zm9vYmFy");
  HtmlPage page("Take <1>");
  page.Section("Timing", "<p>ok</p>");
  const std::string html = page.Render();
  EXPECT_THAT(html, HasSubstr("<title>Take &lt;1&gt;</title>"));
  EXPECT_THAT(html, HasSubstr("<h2>Timing</h2>"));
  EXPECT_THAT(html, ::testing::Not(HasSubstr("http")));  // nothing fetched from a network
}

}  // namespace
}  // namespace swimcap::processing::pipeline
