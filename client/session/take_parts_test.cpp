// A node process restarted during a take is armed again for the same take: TakeRecorder
// with continue_in_parts closes what the ended process left as interrupted (counts from
// its committed frames.csv lines) and records into <take>/<node>/part2, part3, ... The
// chaos matrix (tests/chaos/chaos.py kill -9 client) proves it end to end; this pins the
// folder rules and the interrupted manifest, and that a failed ARM leaves no media file
// ffprobe cannot open.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "capture/recording/sidecar/frames_csv.h"
#include "capture/recording/take_recorder.h"
#include "capture/testpattern/testpattern_camera.h"

namespace swimcap::capture::recording {
namespace {

namespace fs = std::filesystem;

class TakePartsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("swimcap_parts_" + std::to_string(::getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
    auto cam = testpattern::CreateTestPatternCamera("0", {});
    ASSERT_TRUE(cam.ok()) << cam.error().ToString();
    camera_ = std::move(*cam);
    ASSERT_TRUE(camera_->Open(Format{PixelFormat::kMono8, 64, 48, 25, 1, FieldOrder::kProgressive}).ok());
  }
  void TearDown() override { fs::remove_all(root_); }

  std::unique_ptr<TakeRecorder> Recorder(bool parts) {
    TakeOptions o;
    o.output_root = root_.string();
    o.take = "001_t";
    o.node = "n1";
    o.reserve_bytes = 1 << 20;
    o.continue_in_parts = parts;
    CameraRecorderOptions c;
    c.sync_interval = Milliseconds(100);
    return std::make_unique<TakeRecorder>(o, std::vector<TakeCamera>{{"cam", camera_.get(), c}}, &clock_);
  }
  /// Arms, keeps ~0.6 s, and returns with the take still recording.
  void RecordSome(TakeRecorder& rec) {
    ASSERT_TRUE(rec.Arm().ok());
    ASSERT_TRUE(rec.Start(clock_.ToSession(NowMonotonic()).time).ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(600));
  }
  static std::string Read(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  std::string NodeFolder() const { return (root_ / "001_t" / "n1").string(); }

  IdentityClockMapping clock_;
  std::unique_ptr<Camera> camera_;
  fs::path root_;
};

TEST_F(TakePartsTest, RestartedNodeContinuesInPartFoldersAndClosesTheInterruptedOne) {
  // Process 1 records; its end is simulated by putting back the start manifest (state
  // "recording": the final one was never written) and a half-written frames.csv line.
  std::string start_manifest;
  {
    auto rec = Recorder(true);
    RecordSome(*rec);
    start_manifest = Read(NodeFolder() + "/manifest.json");
    ASSERT_NE(start_manifest.find("\"recording\""), std::string::npos);
    ASSERT_TRUE(rec->Stop(clock_.ToSession(NowMonotonic()).time).ok());
    ASSERT_TRUE(rec->Finish().ok());
  }
  std::ofstream(NodeFolder() + "/manifest.json", std::ios::trunc) << start_manifest;
  auto csv = ReadFramesCsv(NodeFolder() + "/cam.frames.csv");
  ASSERT_TRUE(csv.ok()) << csv.error().ToString();
  std::uint64_t committed = 0;
  for (const auto& r : csv->records) committed += InMedia(r.status) ? 1 : 0;
  ASSERT_GT(committed, 3u);
  std::ofstream(NodeFolder() + "/cam.frames.csv", std::ios::app) << "17,writ";  // torn by the kill

  // Without parts (swimcap-client record): still refused.
  EXPECT_EQ(Recorder(false)->Arm().error().code, ErrorCode::kAlreadyExists);

  // Process 2, armed again for the same take.
  auto rec2 = Recorder(true);
  RecordSome(*rec2);
  EXPECT_EQ(rec2->part(), 2);
  EXPECT_EQ(rec2->folder(), NodeFolder() + "/part2");
  EXPECT_EQ(rec2->node_folder(), NodeFolder());
  ASSERT_EQ(rec2->earlier_parts().size(), 1u);
  const TakePart& p1 = rec2->earlier_parts()[0];
  EXPECT_EQ(p1.number, 1);
  EXPECT_TRUE(p1.closed_now);
  EXPECT_EQ(p1.manifest.state, "failed");
  ASSERT_EQ(p1.manifest.cameras.size(), 1u);
  const ManifestCamera& c1 = p1.manifest.cameras[0];
  EXPECT_EQ(c1.status, "error");
  EXPECT_EQ(c1.error.rfind("interrupted: ", 0), 0u) << c1.error;
  EXPECT_NE(c1.error.find("part2"), std::string::npos) << c1.error;
  EXPECT_EQ(c1.frames_written, committed);
  EXPECT_EQ(c1.files, std::vector<std::string>{"cam.mkv"});
  EXPECT_NE(c1.first_session_ns, kInvalidTimeNs);
  EXPECT_GE(c1.last_session_ns, c1.first_session_ns);
  // What is on disk says the same; the media file and frames.csv were not touched.
  auto on_disk = ReadManifest(NodeFolder() + "/manifest.json");
  ASSERT_TRUE(on_disk.ok()) << on_disk.error().ToString();
  EXPECT_EQ(*on_disk, p1.manifest);
  EXPECT_NE(Read(NodeFolder() + "/cam.frames.csv").find("17,writ"), std::string::npos);
  EXPECT_TRUE(fs::exists(NodeFolder() + "/part2/cam.mkv"));
  EXPECT_TRUE(fs::exists(NodeFolder() + "/part2/manifest.json"));
  ASSERT_TRUE(rec2->Stop(clock_.ToSession(NowMonotonic()).time).ok());
  auto r2 = rec2->Finish();
  ASSERT_TRUE(r2.ok());
  EXPECT_EQ(r2->manifest.state, "stopped");
  EXPECT_GT(r2->cameras[0].frames_written, 3u);

  // Process 3: part2 ended cleanly and part 1 is already closed: both are left alone.
  auto rec3 = Recorder(true);
  RecordSome(*rec3);
  EXPECT_EQ(rec3->part(), 3);
  ASSERT_EQ(rec3->earlier_parts().size(), 2u);
  EXPECT_FALSE(rec3->earlier_parts()[0].closed_now);
  EXPECT_FALSE(rec3->earlier_parts()[1].closed_now);
  EXPECT_EQ(rec3->earlier_parts()[1].number, 2);
  EXPECT_EQ(rec3->earlier_parts()[1].manifest.state, "stopped");
  ASSERT_TRUE(rec3->Stop(clock_.ToSession(NowMonotonic()).time).ok());
  ASSERT_TRUE(rec3->Finish().ok());
  const auto parts = ListTakeParts(NodeFolder());
  ASSERT_EQ(parts.size(), 3u);
  EXPECT_EQ(parts[2].folder, NodeFolder() + "/part3");
}

TEST_F(TakePartsTest, OnlyRecordingManifestsAreClosed) {
  auto rec = Recorder(false);
  RecordSome(*rec);
  ASSERT_TRUE(rec->Stop(clock_.ToSession(NowMonotonic()).time).ok());
  ASSERT_TRUE(rec->Finish().ok());
  auto closed = CloseInterruptedPart(NodeFolder(), "interrupted: test");
  ASSERT_TRUE(closed.ok()) << closed.error().ToString();
  EXPECT_FALSE(*closed);
  EXPECT_EQ(ReadManifest(NodeFolder() + "/manifest.json")->state, "stopped");
  auto missing = CloseInterruptedPart((root_ / "nope").string(), "interrupted: test");
  EXPECT_FALSE(missing.ok());
}

/// A camera whose control was lost: opens, but Start() fails as unavailable (the aravis
/// backend after a control-lost signal).
class LostCamera final : public Camera {
 public:
  const DeviceInfo& info() const override { return info_; }
  Status Open(const Format& format) override {
    format_ = format;
    return OkStatus();
  }
  Status Start(FrameSink*) override {
    return MakeError(ErrorCode::kUnavailable, "lost: control of the camera was lost; Close() and Open() again");
  }
  Status Stop() override { return OkStatus(); }
  void Close() override {}
  CameraStats stats() const override { return {}; }
  Format format() const override { return format_; }

 private:
  DeviceInfo info_{"lost0", "lost", "Lost", "test", "0", {}};
  Format format_;
};

// A failed ARM must not leave media files no reader can open: recorders that kept no frame
// remove their header-only file, and the manifest lists none and says why.
TEST_F(TakePartsTest, FailedArmLeavesNoUnreadableMediaFile) {
  LostCamera lost;
  ASSERT_TRUE(lost.Open(Format{PixelFormat::kMono8, 64, 48, 25, 1, FieldOrder::kProgressive}).ok());
  TakeOptions o;
  o.output_root = root_.string();
  o.take = "002_t";
  o.node = "n1";
  o.reserve_bytes = 1 << 20;
  TakeRecorder rec(o, {{"good", camera_.get(), {}}, {"lost", &lost, {}}}, &clock_);
  Status st = rec.Arm();
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("camera lost"), std::string::npos) << st.error().message;
  const fs::path folder = root_ / "002_t" / "n1";
  for (const auto& e : fs::directory_iterator(folder)) {
    const std::string f = e.path().filename().string();
    EXPECT_FALSE(f.ends_with(".mkv") || f.ends_with(".dv")) << f << " left behind by the failed ARM";
  }
  auto m = ReadManifest((folder / "manifest.json").string());
  ASSERT_TRUE(m.ok()) << m.error().ToString();
  EXPECT_EQ(m->state, "failed");
  ASSERT_EQ(m->cameras.size(), 2u);
  for (const auto& c : m->cameras) {
    EXPECT_TRUE(c.files.empty()) << c.name;
    EXPECT_EQ(c.frames_written, 0u) << c.name;
    EXPECT_NE(c.error.find("no frame was kept; the empty media file was removed"), std::string::npos)
        << c.name << ": " << c.error;
  }
  // Their frames.csv (header only) stay: every camera of the take has its record.
  EXPECT_TRUE(fs::exists(folder / "good.frames.csv"));
}

}  // namespace
}  // namespace swimcap::capture::recording
