// Records from test-pattern cameras (capture/testpattern) and checks every frame is
// accounted for: frames.csv vs media (through libavformat and the TakeReader) vs manifest.
#include <sys/mount.h>
#include <unistd.h>

#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "capture/recording/take_reader.h"
#include "capture/recording/take_recorder.h"
#include "capture/testpattern/testpattern_camera.h"

namespace swimcap::capture::recording {
namespace {

namespace fs = std::filesystem;

class RecorderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("swimcap_rec_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  struct Cam {
    std::string name;
    Format format;
    DeviceOptions device;
    CameraRecorderOptions options;
  };

  /// Streams, records [T0, T0 + seconds), finishes.
  Result<TakeResult> Record(const std::vector<Cam>& cams, Duration seconds, const std::string& take = "t1",
                            std::string root = "") {
    if (root.empty()) root = root_.string();
    cameras_.clear();
    std::vector<TakeCamera> take_cams;
    for (const auto& c : cams) {
      SWIMCAP_ASSIGN_OR_RETURN(auto cam, testpattern::CreateTestPatternCamera("0", c.device));
      SWIMCAP_RETURN_IF_ERROR(cam->Open(c.format));
      take_cams.push_back(TakeCamera{c.name, cam.get(), c.options});
      cameras_.push_back(std::move(cam));
    }
    TakeOptions opts;
    opts.output_root = root;
    opts.take = take;
    opts.node = "node1";
    opts.expected_seconds = ToSeconds(seconds);
    opts.reserve_bytes = 1 << 20;
    TakeRecorder rec(opts, std::move(take_cams), &clock_);
    SWIMCAP_RETURN_IF_ERROR(rec.Arm());
    const SessionTime t0 = clock_.ToSession(NowMonotonic() + Milliseconds(100)).time;
    SWIMCAP_RETURN_IF_ERROR(rec.Start(t0));
    SWIMCAP_RETURN_IF_ERROR(rec.Stop(t0 + seconds));
    const MonotonicTime deadline = clock_.ToLocal(t0 + seconds) + Seconds(2);
    while (!rec.AllDone() && NowMonotonic() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return rec.Finish();
  }

  std::string Folder(const std::string& take = "t1") const { return (root_ / take / "node1").string(); }

  IdentityClockMapping clock_;
  std::vector<std::unique_ptr<Camera>> cameras_;
  fs::path root_;
};

const Format kSmall{PixelFormat::kYuv420p, 160, 120, 25, 1, FieldOrder::kBottomFirst};

std::uint64_t Count(const FramesCsv& csv, FrameStatus status) {
  std::uint64_t n = 0;
  for (const auto& r : csv.records) {
    if (r.status == status) n += r.count;
  }
  return n;
}

TEST_F(RecorderTest, EveryFrameOfATakeIsWrittenWithItsTimes) {
  auto result = Record({{"cam0", kSmall, {}, {}}, {"cam1", Format{PixelFormat::kMono8, 64, 64, 50, 1, FieldOrder::kProgressive}, {}, {}}},
                       Seconds(2));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  EXPECT_EQ(result->manifest.state, "stopped");
  auto take = TakeReader::Open(Folder());
  ASSERT_TRUE(take.ok()) << take.error().ToString();
  EXPECT_EQ(take->manifest(), result->manifest);
  EXPECT_EQ(take->cameras(), (std::vector<std::string>{"cam0", "cam1"}));
  const std::int64_t expected[] = {50, 100};
  for (int i = 0; i < 2; ++i) {
    const ManifestCamera& mc = take->manifest().cameras[i];
    SCOPED_TRACE(mc.name);
    EXPECT_EQ(mc.status, "ok");
    EXPECT_EQ(mc.codec, "ffv1");
    EXPECT_NEAR(static_cast<double>(mc.frames_written), static_cast<double>(expected[i]), 1.0);
    EXPECT_EQ(mc.drops, ManifestDrops{});
    ASSERT_EQ(mc.files.size(), 1u);
    auto media = CountMediaFrames(Folder() + "/" + mc.files[0]);
    ASSERT_TRUE(media.ok()) << media.error().ToString();
    EXPECT_EQ(static_cast<std::uint64_t>(*media), mc.frames_written);
    auto cam = take->OpenCamera(mc.name, DecodeTo::kGray);
    ASSERT_TRUE(cam.ok()) << cam.error().ToString();
    EXPECT_EQ((*cam)->frames().records.size(), mc.frames_written);
    DecodedFrame f;
    std::int64_t n = 0, prev_session = 0;
    while (true) {
      auto more = (*cam)->Next(f);
      ASSERT_TRUE(more.ok()) << more.error().ToString();
      if (!*more) break;
      EXPECT_EQ(f.record.index, n);
      EXPECT_EQ(f.width, i == 0 ? 160 : 64);
      EXPECT_EQ(f.data.size(), static_cast<std::size_t>(f.width * f.height));
      // PTS is session time (Matroska keeps milliseconds).
      EXPECT_NEAR(static_cast<double>(f.pts_us), static_cast<double>(f.record.session_ns / 1000), 1000.0);
      EXPECT_GE(f.record.session_ns, take->manifest().start_session_ns);
      EXPECT_LT(f.record.session_ns, take->manifest().stop_session_ns);
      if (n > 0) {
        EXPECT_GT(f.record.session_ns, prev_session);
      }
      prev_session = f.record.session_ns;
      EXPECT_NE(f.record.device_ns, kInvalidTimeNs);
      ++n;
    }
    EXPECT_EQ(static_cast<std::uint64_t>(n), mc.frames_written);
  }
}

TEST_F(RecorderTest, LosslessRoundTripOfTheTestPattern) {
  CameraRecorderOptions raw;
  raw.media.codec = VideoCodec::kRawvideo;
  auto result = Record({{"ffv1", kSmall, {}, {}}, {"raw", kSmall, {}, raw}}, Milliseconds(400));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  auto take = TakeReader::Open(Folder());
  ASSERT_TRUE(take.ok());
  auto a = take->OpenCamera("ffv1", DecodeTo::kYuv420p);
  auto b = take->OpenCamera("raw", DecodeTo::kYuv420p);
  ASSERT_TRUE(a.ok() && b.ok());
  DecodedFrame fa, fb;
  ASSERT_TRUE(*(*b)->Next(fb));
  // Both cameras cycle the same 8 pattern steps (sequence mod 8): find fb's step in the
  // FFV1 stream; lossless means the exact bytes.
  bool compared = false;
  for (int i = 0; i < 9 && !compared; ++i) {
    ASSERT_TRUE(*(*a)->Next(fa));
    if (fa.record.sequence % 8 == fb.record.sequence % 8) {
      EXPECT_EQ(fa.data.size(), FrameBytes(kSmall));
      EXPECT_EQ(fa.data, fb.data);
      compared = true;
    }
  }
  EXPECT_TRUE(compared);
  EXPECT_EQ(take->manifest().Find("raw")->codec, "rawvideo");
}

TEST_F(RecorderTest, DeviceDropsAndDamageAreAccountedFor) {
  auto result = Record({{"cam0", kSmall, {{"drop_every", "10"}, {"damage_every", "7"}}, {}}}, Seconds(2));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  auto take = TakeReader::Open(Folder());
  ASSERT_TRUE(take.ok());
  const ManifestCamera& mc = take->manifest().cameras[0];
  auto csv = take->ReadFrames("cam0");
  ASSERT_TRUE(csv.ok());
  EXPECT_EQ(Count(*csv, FrameStatus::kDroppedDevice), mc.drops.device);
  EXPECT_EQ(Count(*csv, FrameStatus::kDamaged), mc.drops.damaged);
  EXPECT_NEAR(static_cast<double>(mc.drops.device), 5.0, 1.0);  // 1 in 10 of 50
  EXPECT_GE(mc.drops.damaged, 5u);
  // Written (incl. damaged) + lost = the take's duration x rate.
  EXPECT_NEAR(static_cast<double>(mc.frames_written + mc.drops.device), 50.0, 1.0);
  // A gap line names the missing sequence numbers: the next frame's sequence follows it.
  for (std::size_t i = 0; i + 1 < csv->records.size(); ++i) {
    if (csv->records[i].status == FrameStatus::kDroppedDevice) {
      EXPECT_EQ(csv->records[i].sequence + csv->records[i].count, csv->records[i + 1].sequence);
      EXPECT_EQ(csv->records[i].host_ns, kInvalidTimeNs);
    }
  }
  EXPECT_EQ(*CountMediaFrames(Folder() + "/cam0.mkv"), static_cast<std::int64_t>(mc.frames_written));
}

TEST_F(RecorderTest, QueueOverflowDropsWithAReasonAndNeverBlocksTheGrabThread) {
  CameraRecorderOptions tiny;
  tiny.queue.max_frames = 2;
  // 25 frames arrive at once every second: the writer cannot keep a 2-frame queue free.
  auto result = Record({{"cam0", Format{PixelFormat::kYuv420p, 320, 240, 25, 1, FieldOrder::kProgressive},
                         {{"burst", "25"}}, tiny}},
                       Seconds(2));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  auto take = TakeReader::Open(Folder());
  ASSERT_TRUE(take.ok());
  const ManifestCamera& mc = take->manifest().cameras[0];
  auto csv = take->ReadFrames("cam0");
  ASSERT_TRUE(csv.ok());
  // How many of a burst the writer takes before the 2-frame queue fills depends on the
  // scheduler (TSan: 6 of 50 dropped once, release ~20): some must be, each accounted for.
  EXPECT_GT(mc.drops.queue_full, 0u);
  EXPECT_EQ(Count(*csv, FrameStatus::kDroppedQueueFull), mc.drops.queue_full);
  EXPECT_NEAR(static_cast<double>(mc.frames_written + mc.drops.queue_full), 50.0, 1.0);
  for (const auto& r : csv->records) {
    if (r.status == FrameStatus::kDroppedQueueFull) {
      EXPECT_NE(r.session_ns, kInvalidTimeNs);  // times kept
    }
  }
  EXPECT_EQ(*CountMediaFrames(Folder() + "/cam0.mkv"), static_cast<std::int64_t>(mc.frames_written));
}

TEST_F(RecorderTest, DisconnectMidStreamKeepsWhatWasRecorded) {
  auto result = Record({{"cam0", kSmall, {{"fail_after", "20"}}, {}}, {"cam1", kSmall, {}, {}}}, Seconds(2));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  auto take = TakeReader::Open(Folder());
  ASSERT_TRUE(take.ok());
  const ManifestCamera* bad = take->manifest().Find("cam0");
  const ManifestCamera* good = take->manifest().Find("cam1");
  EXPECT_EQ(bad->status, "error");
  EXPECT_NE(bad->error.find("disconnected"), std::string::npos) << bad->error;
  EXPECT_EQ(good->status, "ok");
  EXPECT_LE(bad->frames_written, 20u);
  EXPECT_GE(bad->frames_written, 15u);  // the take starts 100 ms after streaming
  EXPECT_EQ(*CountMediaFrames(Folder() + "/cam0.mkv"), static_cast<std::int64_t>(bad->frames_written));
  EXPECT_NEAR(static_cast<double>(good->frames_written), 50.0, 1.0);
}

TEST_F(RecorderTest, SplitFilesContinueTheFrameIndex) {
  CameraRecorderOptions split;
  split.split_every = Seconds(1);
  auto result = Record({{"cam0", kSmall, {}, split}}, Milliseconds(2500));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  auto take = TakeReader::Open(Folder());
  ASSERT_TRUE(take.ok());
  const ManifestCamera& mc = take->manifest().cameras[0];
  ASSERT_EQ(mc.files, (std::vector<std::string>{"cam0.000.mkv", "cam0.001.mkv", "cam0.002.mkv"}));
  std::int64_t media = 0;
  for (const auto& f : mc.files) media += *CountMediaFrames(Folder() + "/" + f);
  EXPECT_EQ(media, static_cast<std::int64_t>(mc.frames_written));
  EXPECT_EQ(*CountMediaFrames(Folder() + "/cam0.000.mkv"), 25);
  auto cam = take->OpenCamera("cam0", DecodeTo::kGray);
  ASSERT_TRUE(cam.ok());
  DecodedFrame f;
  std::int64_t n = 0;
  while (*(*cam)->Next(f)) {
    EXPECT_EQ(f.record.index, n++);
  }
  EXPECT_EQ(n, media);
}

TEST_F(RecorderTest, DvIsWrittenAsRawDifAndDecodes) {
  auto result = Record({{"dv0", Format{PixelFormat::kDv, 720, 576, 25, 1, FieldOrder::kBottomFirst}, {}, {}}}, Seconds(1));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  auto take = TakeReader::Open(Folder());
  ASSERT_TRUE(take.ok());
  const ManifestCamera& mc = take->manifest().cameras[0];
  EXPECT_EQ(mc.container, "dv");
  EXPECT_EQ(mc.files, std::vector<std::string>{"dv0.dv"});
  EXPECT_EQ(fs::file_size(Folder() + "/dv0.dv"), mc.frames_written * 144000u);
  EXPECT_EQ(*CountMediaFrames(Folder() + "/dv0.dv"), static_cast<std::int64_t>(mc.frames_written));
  auto cam = take->OpenCamera("dv0", DecodeTo::kGray);
  ASSERT_TRUE(cam.ok());
  DecodedFrame f;
  auto more = (*cam)->Next(f);
  ASSERT_TRUE(more.ok()) << more.error().ToString();
  ASSERT_TRUE(*more);
  EXPECT_EQ(f.width, 720);
  EXPECT_EQ(f.height, 576);
}

TEST_F(RecorderTest, MjpegIsPassedThrough) {
  auto result = Record({{"usb0", Format{PixelFormat::kMjpeg, 320, 240, 30, 1, FieldOrder::kProgressive}, {}, {}}},
                       Seconds(1));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  auto take = TakeReader::Open(Folder());
  ASSERT_TRUE(take.ok());
  const ManifestCamera& mc = take->manifest().cameras[0];
  EXPECT_EQ(mc.codec, "mjpeg");
  EXPECT_NEAR(static_cast<double>(mc.frames_written), 30.0, 1.0);
  EXPECT_EQ(*CountMediaFrames(Folder() + "/usb0.mkv"), static_cast<std::int64_t>(mc.frames_written));
  auto cam = take->OpenCamera("usb0", DecodeTo::kYuv420p);
  ASSERT_TRUE(cam.ok());
  DecodedFrame f;
  auto more = (*cam)->Next(f);
  ASSERT_TRUE(more.ok()) << more.error().ToString();
  ASSERT_TRUE(*more);
  EXPECT_EQ(f.width, 320);
  EXPECT_EQ(f.data.size(), 320u * 240u * 3u / 2u);
}

TEST_F(RecorderTest, LowSpaceThresholdStopsCleanly) {
  CameraRecorderOptions picky;
  picky.low_space_bytes = 1ull << 62;  // more than any disk: trips at the first commit
  auto result = Record({{"cam0", kSmall, {}, picky}}, Seconds(3));
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  EXPECT_EQ(result->manifest.state, "failed");
  const ManifestCamera& mc = result->manifest.cameras[0];
  EXPECT_EQ(mc.status, "error");
  EXPECT_NE(mc.error.find("low-space threshold"), std::string::npos) << mc.error;
  // Stopped after the first 1 s commit, with the file finished properly: media == csv.
  EXPECT_GT(mc.frames_written, 0u);
  EXPECT_LT(mc.frames_written, 50u);
  auto csv = ReadFramesCsv(Folder() + "/cam0.frames.csv");
  ASSERT_TRUE(csv.ok());
  EXPECT_EQ(Count(*csv, FrameStatus::kWritten), mc.frames_written);
  EXPECT_EQ(*CountMediaFrames(Folder() + "/cam0.mkv"), static_cast<std::int64_t>(mc.frames_written));
}

TEST_F(RecorderTest, RefusesAnExistingTakeAndBadNames) {
  ASSERT_TRUE(Record({{"cam0", kSmall, {}, {}}}, Milliseconds(200)).ok());
  auto again = Record({{"cam0", kSmall, {}, {}}}, Milliseconds(200));
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, ErrorCode::kAlreadyExists);
  auto bad = Record({{"cam0", kSmall, {}, {}}}, Milliseconds(200), "../escape");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidArgument);
  auto dup = Record({{"c", kSmall, {}, {}}, {"c", kSmall, {}, {}}}, Milliseconds(200), "t2");
  ASSERT_FALSE(dup.ok());
}

TEST_F(RecorderTest, NotEnoughSpaceIsRefusedBeforeTheTake) {
  TakeOptions opts;
  auto cam = testpattern::CreateTestPatternCamera("0", {});
  ASSERT_TRUE(cam.ok());
  ASSERT_TRUE((*cam)->Open(kSmall).ok());
  opts.output_root = root_.string();
  opts.take = "huge";
  opts.node = "node1";
  opts.expected_seconds = 1e12;  // no disk has room for this
  TakeRecorder rec(opts, {TakeCamera{"cam0", cam->get(), {}}}, &clock_);
  Status st = rec.Arm();
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().code, ErrorCode::kNoSpace);
  EXPECT_NE(st.error().message.find("MiB free"), std::string::npos) << st.error().message;
  EXPECT_FALSE(fs::exists(root_ / "huge" / "node1"));
}

// Disk full mid-take on a real small file system: everything before stays valid.
TEST_F(RecorderTest, DiskFullMidTakeKeepsPreviousDataValid) {
  if (::geteuid() != 0) GTEST_SKIP() << "SKIP: mounting a tmpfs needs root";
  const fs::path mnt = root_ / "small";
  fs::create_directories(mnt);
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=8m") != 0) {
    GTEST_SKIP() << "SKIP: cannot mount tmpfs: " << std::strerror(errno);
  }
  struct Unmount {
    std::string path;
    ~Unmount() { ::umount2(path.c_str(), MNT_DETACH); }
  } unmount{mnt.string()};
  // Raw PAL-sized frames (622 kB at 25 fps, 15 MB/s) fill 8 MiB in well under a second.
  CameraRecorderOptions raw;
  raw.media.codec = VideoCodec::kRawvideo;
  raw.low_space_bytes = 0;  // let it hit ENOSPC for real
  raw.sync_interval = Milliseconds(200);
  std::vector<TakeCamera> take_cams;
  auto cam = testpattern::CreateTestPatternCamera("0", {});
  ASSERT_TRUE(cam.ok());
  const Format pal{PixelFormat::kYuv420p, 720, 576, 25, 1, FieldOrder::kBottomFirst};
  ASSERT_TRUE((*cam)->Open(pal).ok());
  TakeOptions opts;
  opts.output_root = mnt.string();
  opts.take = "full";
  opts.node = "node1";
  opts.expected_seconds = 0.1;  // pass the pre-take check: the test is about mid-take
  opts.reserve_bytes = 0;
  TakeRecorder rec(opts, {TakeCamera{"cam0", cam->get(), raw}}, &clock_);
  ASSERT_TRUE(rec.Arm().ok());
  const SessionTime t0 = clock_.ToSession(NowMonotonic()).time;
  ASSERT_TRUE(rec.Start(t0).ok());
  ASSERT_TRUE(rec.Stop(t0 + Seconds(3)).ok());
  const MonotonicTime deadline = NowMonotonic() + Seconds(5);
  while (!rec.AllDone() && NowMonotonic() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_TRUE(rec.AllDone()) << "the writer must stop on ENOSPC, not wait for T1";
  auto result = rec.Finish();
  // The final manifest may not fit any more; the start manifest must still be valid JSON.
  const std::string folder = (mnt / "full" / "node1").string();
  auto manifest = ReadManifest(folder + "/manifest.json");
  ASSERT_TRUE(manifest.ok()) << manifest.error().ToString();
  if (result.ok()) {
    EXPECT_EQ(result->manifest.state, "failed");
    EXPECT_NE(result->cameras[0].error.find("no-space"), std::string::npos) << result->cameras[0].error;
  }
  auto csv = ReadFramesCsv(folder + "/cam0.frames.csv");
  ASSERT_TRUE(csv.ok()) << csv.error().ToString();
  const std::int64_t in_csv = static_cast<std::int64_t>(Count(*csv, FrameStatus::kWritten));
  auto media = CountMediaFrames(folder + "/cam0.mkv");
  ASSERT_TRUE(media.ok()) << media.error().ToString();
  EXPECT_GT(in_csv, 0);
  EXPECT_GE(*media, in_csv) << "frames.csv must never claim a frame the media lacks";
  EXPECT_LE(*media, in_csv + 6) << "at most one commit interval (5 frames) beyond frames.csv";
}

}  // namespace
}  // namespace swimcap::capture::recording
