// A free-running simulated camera whose frames are stamped through a node's LocalClock, so
// the networked tests know every frame's true capture instant (TESTING.md "Ground truth").
// Frames come on a grid of true CLOCK_MONOTONIC instants (phase + k * period, the camera's
// own crystal), host_time = LocalClock(instant) as a kernel buffer timestamp would be, and
// the payload is a small Mono8 image with the sequence number drawn in (so previews and
// media files show which frame is which). Every frame produced is appended to a truth CSV
//   sequence,true_session_ns,host_ns
// (true session time = CLOCK_MONOTONIC: all namespaces share one clock and the session
// timebase is the server's CLOCK_MONOTONIC). The rendered sim backend (capture/sim) is the
// rich camera; this one is cheap enough for three nodes on two shared cores.
#pragma once

#include <atomic>
#include <cstdio>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "capture/camera.h"
#include "client/clocksync/local_clock.h"

namespace swimcap::session {

struct SimClockCameraOptions {
  std::string id = "cam0";
  int width = 160;
  int height = 120;
  int rate_num = 25;
  int rate_den = 1;
  Duration phase{0};          ///< offset of the frame grid from multiples of the period
  std::string truth_path;     ///< truth CSV ("" = none)
};

class SimClockCamera final : public capture::Camera {
 public:
  SimClockCamera(SimClockCameraOptions options, const clocksync::LocalClock* clock);
  ~SimClockCamera() override;

  const capture::DeviceInfo& info() const override { return info_; }
  Status Open(const capture::Format& format) override;
  Status Start(capture::FrameSink* sink) override;
  Status Stop() override;
  void Close() override;
  capture::CameraStats stats() const override;
  capture::Format format() const override { return format_; }

  /// A copy of the newest frame delivered (for previews).
  std::optional<capture::Frame> LastFrame() const;

 private:
  void Loop(capture::FrameSink* sink);

  SimClockCameraOptions options_;
  const clocksync::LocalClock* clock_;
  capture::DeviceInfo info_;
  capture::Format format_;
  enum class State { kClosed, kOpened, kStreaming } state_ = State::kClosed;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> delivered_{0};
  std::uint64_t next_sequence_ = 0;
  std::FILE* truth_ = nullptr;
  mutable std::mutex last_mutex_;
  std::optional<capture::Frame> last_;
};

}  // namespace swimcap::session
