// ObservedCamera over a real backend (testpattern through the registry): the node clock is
// applied to host times, live counts (captured, gaps, damaged, fps, take window) are right,
// preview frames are kept, events are passed on.
#include "client/session/observed_camera.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <mutex>
#include <thread>
#include <vector>

namespace swimcap::session {
namespace {

struct Collect final : capture::FrameSink {
  void OnFrame(capture::Frame&& frame) override {
    std::lock_guard lock(mu);
    frames.push_back(frame.metadata);
    seen_at.push_back(NowMonotonic());
  }
  void OnEvent(const capture::CameraEvent& event) override {
    std::lock_guard lock(mu);
    events.push_back(event.message);
  }
  std::mutex mu;
  std::vector<capture::FrameMetadata> frames;
  std::vector<MonotonicTime> seen_at;
  std::vector<std::string> events;
};

std::unique_ptr<capture::Camera> TestPattern(const capture::DeviceOptions& options) {
  auto backend = capture::BackendRegistry::Instance().Create("testpattern");
  EXPECT_TRUE(backend.ok());
  auto cam = (*backend)->Create("0", options);
  EXPECT_TRUE(cam.ok()) << cam.error().ToString();
  return std::move(*cam);
}

const capture::Format kFormat{capture::PixelFormat::kMono8, 64, 48, 50, 1, capture::FieldOrder::kProgressive};

TEST(ObservedCamera, AppliesTheNodeClockAndCounts) {
  clocksync::LocalClockOptions lo;
  lo.offset = Milliseconds(37);
  lo.drift_ppm = 0;
  const clocksync::LocalClock clock(lo);
  ObservedCamera cam("lat-1", TestPattern({{"drop_every", "10"}, {"damage_every", "7"}}), &clock);
  EXPECT_EQ(cam.name(), "lat-1");
  EXPECT_EQ(cam.info().id, "0");
  EXPECT_EQ(cam.info().backend, "testpattern");
  ASSERT_TRUE(cam.Open(kFormat).ok());
  Collect sink;
  capture::recording::IdentityClockMapping mapping;
  cam.BeginTake(&mapping);
  ASSERT_TRUE(cam.Start(&sink).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  // Take window [now + 100 ms, now + 500 ms) on the node's clock = session (identity mapping).
  const SessionTime t0 = SessionTime::FromNs(clock.Now().ns()) + Milliseconds(100);
  cam.SetTakeStart(t0);
  cam.SetTakeStop(t0 + Milliseconds(400));
  std::this_thread::sleep_for(std::chrono::milliseconds(1300));
  ASSERT_TRUE(cam.Stop().ok());
  const ObservedCounts c = cam.counts();
  std::lock_guard lock(sink.mu);
  ASSERT_GT(sink.frames.size(), 50u);
  EXPECT_EQ(c.frames_captured, sink.frames.size());
  // The backend stamps its scheduled CLOCK_MONOTONIC instant and delivers it then; through
  // the node clock the stamp reads 37 ms ahead of when the sink saw it (minus delivery delay:
  // the median, so a loaded machine's late frames do not matter).
  std::vector<Duration> ahead;
  for (std::size_t i = 0; i < sink.frames.size(); ++i) ahead.push_back(sink.frames[i].host_time - sink.seen_at[i]);
  std::sort(ahead.begin(), ahead.end());
  EXPECT_GT(ahead[ahead.size() / 2], Milliseconds(25));
  EXPECT_LE(ahead.back(), Milliseconds(37));
  std::uint64_t gaps = 0, damaged = 0, in_window = 0;
  for (const auto& m : sink.frames) {
    gaps += m.dropped_before;
    damaged += (m.flags & capture::kFrameDamaged) ? 1 : 0;
    const SessionTime s = SessionTime::FromNs(m.host_time.ns());
    in_window += (s >= t0 && s < t0 + Milliseconds(400)) ? 1 : 0;
  }
  EXPECT_GT(gaps, 0u);
  EXPECT_EQ(c.device_gaps, gaps);
  EXPECT_GT(damaged, 0u);
  EXPECT_EQ(c.damaged, damaged);
  EXPECT_EQ(c.take_frames, in_window);
  EXPECT_GE(in_window, 15u);  // 400 ms at 50 fps, one in ten lost: 18
  EXPECT_LE(in_window, 20u);
  EXPECT_EQ(c.fps, 0) << "a stopped camera reads 0 fps";
  auto last = cam.LastFrame();
  ASSERT_TRUE(last.has_value());
  EXPECT_EQ(last->format, kFormat);
  EXPECT_EQ(last->data.size(), capture::FrameBytes(kFormat));
}

TEST(ObservedCamera, MeasuresTheRateWhileStreamingAndPassesEventsOn) {
  const clocksync::LocalClock clock;
  ObservedCamera cam("c", TestPattern({{"fail_after", "60"}}), &clock);
  ASSERT_TRUE(cam.Open(kFormat).ok());
  Collect sink;
  ASSERT_TRUE(cam.Start(&sink).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(900));
  const ObservedCounts running = cam.counts();
  EXPECT_NEAR(running.fps, 50.0, 8.0);
  EXPECT_TRUE(running.last_error.empty());
  std::this_thread::sleep_for(std::chrono::milliseconds(900));  // past 60 frames: disconnect
  const ObservedCounts ended = cam.counts();
  EXPECT_FALSE(ended.last_error.empty());
  EXPECT_EQ(ended.take_frames, 0u) << "no take window: nothing counted";
  (void)cam.Stop();
  std::lock_guard lock(sink.mu);
  ASSERT_FALSE(sink.events.empty());
  EXPECT_EQ(sink.events.back(), ended.last_error);
}

}  // namespace
}  // namespace swimcap::session
