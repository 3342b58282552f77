// The aravis backend against a real GigE Vision peer: arv-fake-gv-camera-0.8 on 127.0.0.1,
// started and killed (by PID) by this test. As the project brief's TESTING.md found: plain
// socket, 4 MiB receive buffer and 1400-byte packets give complete 512x512 Mono8 frames at 50 fps;
// -r N drops N GVSP packets per thousand; SIGKILL mid-stream is a disconnect.
// Serialized with every other fake-camera test (CTest RESOURCE_LOCK fake_gige).
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "capture/camera.h"
#include "tests/backends/child_process.h"

// Under ThreadSanitizer (the `tsan` preset reruns this test): GLib's GMutex/GCond and
// GAsyncQueue synchronize with raw futex system calls TSan cannot see, so every hand-over
// between Aravis' threads (receive, heartbeat) and ours looks like a race inside
// GLib/GIO/GObject/Aravis. Those reports are suppressed; races in our own code, where no frame of
// these libraries is involved, are still reported. Read by TSan at start-up only.
extern "C" const char* __tsan_default_suppressions() {
  return "called_from_lib:libglib-2.0.so.0\n"
         "called_from_lib:libgio-2.0.so.0\n"
         "called_from_lib:libaravis-0.8.so.0\n"
         "race:libglib-2.0.so.0\n"
         "race:libgio-2.0.so.0\n"
         "race:libaravis-0.8.so.0\n"
         "race:libgobject-2.0.so.0\n"
         // GObject's type-system locks are taken and released on paths TSan does not
         // follow, so lock order against ours is misjudged.
         "deadlock:libgobject-2.0.so.0\n"
         "deadlock:libglib-2.0.so.0\n";
}

namespace swimcap::capture {
namespace {

using namespace std::chrono_literals;

struct SeenFrame {
  FrameMetadata metadata;
  std::size_t bytes = 0;
  std::uint8_t first_byte = 0;
};

class CollectingSink : public FrameSink {
 public:
  void OnFrame(Frame&& frame) override {
    std::lock_guard lock(mutex_);
    frames_.push_back({frame.metadata, frame.data.size(), frame.data.empty() ? std::uint8_t{0} : frame.data[0]});
    cv_.notify_all();
  }
  void OnEvent(const CameraEvent& event) override {
    std::lock_guard lock(mutex_);
    events_.push_back(event);
    cv_.notify_all();
  }
  bool WaitFrames(std::size_t n, std::chrono::seconds timeout) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return frames_.size() >= n; });
  }
  bool WaitEvent(CameraEventType type, std::chrono::seconds timeout) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] {
      for (const auto& e : events_) if (e.type == type) return true;
      return false;
    });
  }
  std::vector<SeenFrame> frames() {
    std::lock_guard lock(mutex_);
    return frames_;
  }
  std::vector<CameraEvent> events() {
    std::lock_guard lock(mutex_);
    return events_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<SeenFrame> frames_;
  std::vector<CameraEvent> events_;
};

/// Every gap is accounted for: dropped_before equals the sequence jump minus one, flags
/// agree with it, and sequences strictly increase except for frames flagged duplicate
/// (an out-of-order id keeps the previous sequence and is marked damaged too).
void ExpectNoSilentGaps(const std::vector<SeenFrame>& frames) {
  for (std::size_t i = 1; i < frames.size(); ++i) {
    const auto& prev = frames[i - 1].metadata;
    const auto& cur = frames[i].metadata;
    if (cur.flags & kFrameDuplicate) {
      EXPECT_EQ(cur.sequence, prev.sequence) << "frame " << i;
      EXPECT_TRUE(cur.flags & kFrameDamaged) << "frame " << i;
      continue;
    }
    ASSERT_GT(cur.sequence, prev.sequence) << "frame " << i;
    EXPECT_EQ(cur.sequence - prev.sequence - 1, cur.dropped_before) << "frame " << i;
    EXPECT_EQ((cur.flags & kFrameDroppedBefore) != 0, cur.dropped_before > 0) << "frame " << i;
  }
}

Format Mono512(int fps) {
  Format f;
  f.pixel_format = PixelFormat::kMono8;
  f.width = 512;
  f.height = 512;
  f.rate_num = fps;
  f.rate_den = 1;
  return f;
}

const DeviceOptions kLoopbackOptions = {
    {"packet_size", "1400"}, {"packet_socket", "off"}, {"socket_buffer_bytes", "4194304"}};

class AravisFakeCamera : public ::testing::Test {
 protected:
  void SetUp() override {
    if (access(SWIMCAP_ARV_FAKE_CAMERA, X_OK) != 0) {
      GTEST_SKIP() << "arv-fake-gv-camera-0.8 not installed (Debian aravis-tools): "
                   << SWIMCAP_ARV_FAKE_CAMERA;
    }
    serial_ = "SC" + std::to_string(getpid() % 100000);
    log_ = (std::filesystem::temp_directory_path() / ("swimcap-fake-gv-" + serial_ + ".log")).string();
    auto backend = BackendRegistry::Instance().Create("aravis");
    ASSERT_TRUE(backend.ok()) << backend.error().ToString();
    backend_ = std::move(*backend);
  }
  void TearDown() override {
    fake_.Kill();
    std::error_code ec;
    std::filesystem::remove(log_, ec);
  }

  void StartFakeCamera(int lost_per_thousand = 0) {
    std::vector<std::string> argv = {SWIMCAP_ARV_FAKE_CAMERA, "-i", "127.0.0.1", "-s", serial_};
    if (lost_per_thousand > 0) {
      argv.push_back("-r");
      argv.push_back(std::to_string(lost_per_thousand));
    }
    ASSERT_TRUE(fake_.Start(argv, log_)) << fake_.error();
    // Discovery is the readiness check: bounded wait for the camera to answer.
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    while (std::chrono::steady_clock::now() < deadline) {
      ASSERT_TRUE(fake_.Running()) << "fake camera exited; see " << log_;
      auto devices = backend_->Enumerate({{"probe_formats", "off"}});
      ASSERT_TRUE(devices.ok()) << devices.error().ToString();
      for (const auto& d : *devices) {
        if (d.serial == serial_) {
          device_id_ = d.id;
          return;
        }
      }
      std::this_thread::sleep_for(200ms);
    }
    FAIL() << "fake camera " << serial_ << " not discovered within 10 s";
  }

  std::unique_ptr<Camera> OpenCamera(const DeviceOptions& options, int fps) {
    auto camera = backend_->Create(device_id_, options);
    EXPECT_TRUE(camera.ok()) << camera.error().ToString();
    if (!camera.ok()) return nullptr;
    auto st = (*camera)->Open(Mono512(fps));
    EXPECT_TRUE(st.ok()) << st.error().ToString();
    if (!st.ok()) return nullptr;
    return std::move(*camera);
  }

  std::string serial_;
  std::string log_;
  std::string device_id_;
  std::unique_ptr<CameraBackend> backend_;
  swimcap::testing::ChildProcess fake_;
};

TEST_F(AravisFakeCamera, DiscoveryFindsItWithFormats) {
  StartFakeCamera();
  auto devices = backend_->Enumerate({});
  ASSERT_TRUE(devices.ok()) << devices.error().ToString();
  const DeviceInfo* found = nullptr;
  for (const auto& d : *devices) if (d.serial == serial_) found = &d;
  ASSERT_NE(found, nullptr);
  EXPECT_EQ(found->backend, "aravis");
  EXPECT_FALSE(found->model.empty());
  EXPECT_NE(found->id.find(serial_), std::string::npos);
  bool mono512 = false;
  for (const auto& f : found->formats) {
    if (f.pixel_format == PixelFormat::kMono8 && f.width == 512 && f.height == 512) mono512 = true;
  }
  EXPECT_TRUE(mono512) << "fake camera should offer gray 512x512";

  auto missing = backend_->Create("no-such-camera", {});
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  auto bad = backend_->Create(device_id_, {{"packet_sise", "1400"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("packet_sise"), std::string::npos);
}

TEST_F(AravisFakeCamera, StreamsConsecutiveFramesWithMonotonicTimes) {
  StartFakeCamera();
  CollectingSink sink;  // outlives the camera (and its grab thread) on every path
  auto camera = OpenCamera(kLoopbackOptions, 50);
  ASSERT_NE(camera, nullptr);
  EXPECT_EQ(camera->format().width, 512);
  EXPECT_EQ(camera->format().rate_num, 50);
  ASSERT_TRUE(camera->Start(&sink).ok());
  EXPECT_FALSE(camera->Start(&sink).ok()) << "Start twice must be refused";
  // 160 frames: the fake camera's 16-bit block ids start near 65400, so the stream
  // crosses the 65535 -> 1 wrap, which must not count as a gap.
  const bool got = sink.WaitFrames(160, 30s);
  ASSERT_TRUE(camera->Stop().ok());
  ASSERT_TRUE(got) << "only " << sink.frames().size() << " frames in 30 s";
  auto frames = sink.frames();
  frames.resize(160);
  ExpectNoSilentGaps(frames);
  std::size_t complete = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& m = frames[i].metadata;
    EXPECT_EQ(frames[i].bytes, 512u * 512u);
    if ((m.flags & (kFrameDamaged | kFrameDroppedBefore)) == 0) ++complete;
    ASSERT_TRUE(m.host_time.valid());
    ASSERT_TRUE(m.device_time.valid());
    if (i > 0) {
      EXPECT_GT(m.host_time, frames[i - 1].metadata.host_time) << "frame " << i;
      EXPECT_GT(m.device_time, frames[i - 1].metadata.device_time) << "frame " << i;
    }
  }
  // The tuned plain socket delivers them all here; allow a few casualties of a loaded machine.
  EXPECT_GE(complete, 155u);
  EXPECT_EQ(frames.front().metadata.sequence, 0u);
  // Host times are CLOCK_MONOTONIC (converted from Aravis' realtime stamps): the last one
  // is in the recent past of our own monotonic clock. The camera paces itself at 50 fps
  // at most (slower when the machine is loaded: the fake camera is a user process), and
  // host and device clocks measure the same span.
  const Duration age = NowMonotonic() - frames.back().metadata.host_time;
  EXPECT_GE(age.count(), 0);
  EXPECT_LT(age, Seconds(5));
  const Duration host_span = frames.back().metadata.host_time - frames.front().metadata.host_time;
  const Duration device_span = frames.back().metadata.device_time - frames.front().metadata.device_time;
  const double period_ms = ToMilliseconds(host_span) /
      static_cast<double>(frames.back().metadata.sequence - frames.front().metadata.sequence);
  std::printf("mean host period %.3f ms, host span %s, device span %s\n", period_ms,
              FormatDuration(host_span).c_str(), FormatDuration(device_span).c_str());
  EXPECT_GE(period_ms, 19.0);
  EXPECT_NEAR(ToMilliseconds(host_span), ToMilliseconds(device_span), 0.05 * ToMilliseconds(device_span) + 20.0);
  const auto stats = camera->stats();
  EXPECT_GE(stats.frames_delivered, 160u);
  camera->Close();
}

TEST_F(AravisFakeCamera, PacketLossIsCountedNotSilent) {
  StartFakeCamera(/*lost_per_thousand=*/10);
  DeviceOptions options = kLoopbackOptions;
  options["packet_resend"] = "off";  // let every lost packet surface
  CollectingSink sink;
  auto camera = OpenCamera(options, 50);
  ASSERT_NE(camera, nullptr);
  ASSERT_TRUE(camera->Start(&sink).ok());
  const bool got = sink.WaitFrames(60, 20s);
  ASSERT_TRUE(camera->Stop().ok());
  ASSERT_TRUE(got) << "only " << sink.frames().size() << " frames in 20 s";
  const auto frames = sink.frames();
  ExpectNoSilentGaps(frames);
  std::uint64_t damaged = 0, dropped = 0;
  for (const auto& f : frames) {
    if (f.metadata.flags & kFrameDamaged) ++damaged;
    dropped += f.metadata.dropped_before;
    EXPECT_EQ(f.bytes, 512u * 512u) << "damaged frames keep their full size";
  }
  // 1% of ~190 packets per frame: most frames lose at least one packet.
  EXPECT_GT(damaged + dropped, frames.size() / 4) << "damaged " << damaged << " dropped " << dropped;
  const auto stats = camera->stats();
  EXPECT_EQ(stats.frames_damaged, damaged);
  EXPECT_EQ(stats.frames_delivered, frames.size());
  EXPECT_EQ(stats.frames_dropped_device, dropped);
  camera->Close();
}

TEST_F(AravisFakeCamera, KillIsADisconnectAndReopenWorks) {
  StartFakeCamera();
  CollectingSink sink;
  auto camera = OpenCamera(kLoopbackOptions, 50);
  ASSERT_NE(camera, nullptr);
  ASSERT_TRUE(camera->Start(&sink).ok());
  ASSERT_TRUE(sink.WaitFrames(20, 20s));
  const auto killed_at = NowMonotonic();
  fake_.Kill();
  const bool disconnected = sink.WaitEvent(CameraEventType::kDisconnected, 30s);
  const Duration latency = NowMonotonic() - killed_at;
  ASSERT_TRUE(disconnected) << "no disconnect event within 30 s of SIGKILL";
  std::printf("disconnect reported %s after SIGKILL\n", FormatDuration(latency).c_str());
  // Aravis' heartbeat gives up after a few seconds; the bound is generous for a busy box.
  EXPECT_LT(latency, Seconds(15));
  for (const auto& e : sink.events()) {
    if (e.type != CameraEventType::kDisconnected) continue;
    EXPECT_GE(e.when, killed_at) << "the event is stamped when control was lost";
    EXPECT_LE(e.when, NowMonotonic());
  }
  (void)camera->Stop();  // may report the lost camera; must not hang
  camera->Close();
  camera.reset();

  // The restarted camera answers discovery before it answers every register write in
  // time on a loaded machine; a node retries an unavailable camera, and so does this test
  // (a few attempts, each reported). Any other error fails at once.
  StartFakeCamera();
  CollectingSink sink2;
  std::unique_ptr<Camera> again;
  for (int attempt = 1; attempt <= 4 && again == nullptr; ++attempt) {
    auto created = backend_->Create(device_id_, kLoopbackOptions);
    ASSERT_TRUE(created.ok()) << created.error().ToString();
    auto st = (*created)->Open(Mono512(50));
    if (st.ok()) {
      again = std::move(*created);
      break;
    }
    ASSERT_EQ(st.error().code, ErrorCode::kUnavailable) << st.error().ToString();
    std::printf("reopen attempt %d: %s\n", attempt, st.error().ToString().c_str());
    std::this_thread::sleep_for(1s);
  }
  ASSERT_NE(again, nullptr) << "the restarted camera did not open in 4 attempts";
  ASSERT_TRUE(again->Start(&sink2).ok());
  EXPECT_TRUE(sink2.WaitFrames(20, 20s)) << "no frames after restart";
  EXPECT_TRUE(again->Stop().ok());
  again->Close();
  for (const auto& e : sink2.events()) {
    EXPECT_NE(e.type, CameraEventType::kDisconnected) << e.message;
  }
}

}  // namespace
}  // namespace swimcap::capture
