// The v4l2 backend through the registry. What needs no device runs everywhere; streaming
// needs a /dev/video* capture node and skips loudly without one (this machine has none:
// no hardware, no vivid/v4l2loopback modules).
#include <glob.h>

#include <chrono>
#include <condition_variable>
#include <mutex>

#include <gtest/gtest.h>

#include "capture/camera.h"

namespace swimcap::capture {
namespace {

std::unique_ptr<CameraBackend> Backend() {
  auto b = BackendRegistry::Instance().Create("v4l2");
  EXPECT_TRUE(b.ok()) << b.error().ToString();
  return b.ok() ? std::move(*b) : nullptr;
}

TEST(V4l2Backend, EnumerateListsWhatExists) {
  auto backend = Backend();
  ASSERT_NE(backend, nullptr);
  auto devices = backend->Enumerate({});
  ASSERT_TRUE(devices.ok()) << devices.error().ToString();  // none present is not an error
  for (const auto& d : *devices) {
    EXPECT_EQ(d.backend, "v4l2");
    EXPECT_FALSE(d.id.empty());
  }
  EXPECT_FALSE(backend->Enumerate({{"bogus", "1"}}).ok());
}

TEST(V4l2Backend, MissingNodeIsNotFound) {
  auto backend = Backend();
  ASSERT_NE(backend, nullptr);
  auto camera = backend->Create("/dev/video-swimcap-none", {});
  ASSERT_FALSE(camera.ok());
  EXPECT_EQ(camera.error().code, ErrorCode::kNotFound);
  EXPECT_NE(camera.error().message.find("/dev/video-swimcap-none"), std::string::npos);
  // A node that exists but is not V4L2 is refused by QUERYCAP.
  auto not_v4l2 = backend->Create("/dev/null", {});
  ASSERT_FALSE(not_v4l2.ok());
  EXPECT_NE(not_v4l2.error().message.find("QUERYCAP"), std::string::npos);
  EXPECT_FALSE(backend->Create("/dev/null", {{"buffers", "x"}}).ok());
}

class Sink : public FrameSink {
 public:
  void OnFrame(Frame&& frame) override {
    std::lock_guard lock(mutex_);
    frames_.push_back(frame.metadata);
    cv_.notify_all();
  }
  void OnEvent(const CameraEvent&) override {}
  bool Wait(std::size_t n) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, std::chrono::seconds(10), [&] { return frames_.size() >= n; });
  }
  std::vector<FrameMetadata> frames() {
    std::lock_guard lock(mutex_);
    return frames_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<FrameMetadata> frames_;
};

TEST(V4l2Backend, StreamsFromARealDevice) {
  auto backend = Backend();
  ASSERT_NE(backend, nullptr);
  auto devices = backend->Enumerate({});
  ASSERT_TRUE(devices.ok());
  if (devices->empty()) {
    GTEST_SKIP() << "no V4L2 capture device (/dev/video*) on this machine: streaming, mmap, "
                    "DQBUF timestamps and sequence numbers are untested here";
  }
  const DeviceInfo& info = devices->front();
  ASSERT_FALSE(info.formats.empty()) << info.id << " offers no supported format";
  auto camera = backend->Create(info.id, {});
  ASSERT_TRUE(camera.ok()) << camera.error().ToString();
  ASSERT_TRUE((*camera)->Open(info.formats.front()).ok());
  Sink sink;
  ASSERT_TRUE((*camera)->Start(&sink).ok());
  const bool got = sink.Wait(20);
  EXPECT_TRUE((*camera)->Stop().ok());
  ASSERT_TRUE(got);
  const auto frames = sink.frames();
  for (std::size_t i = 1; i < frames.size(); ++i) {
    EXPECT_GT(frames[i].sequence, frames[i - 1].sequence);
    EXPECT_EQ(frames[i].sequence - frames[i - 1].sequence - 1, frames[i].dropped_before);
    EXPECT_GE(frames[i].host_time, frames[i - 1].host_time);
  }
  (*camera)->Close();
}

}  // namespace
}  // namespace swimcap::capture
