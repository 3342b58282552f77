// A session node's view of one configured camera: wraps the backend's Camera (any backend
// from the registry: sim, aravis, v4l2, dv1394, testpattern) and sits between it and the
// recorder's FrameSink.
//
//  - Node clock: every frame's host_time goes through the node's LocalClock. Production
//    nodes have the identity clock (a pass-through); tests inject an offset/drift there, the
//    same clock the clock-sync exchange stamps with, exactly as a laptop's crystal would
//    affect both (client/clocksync/local_clock.h).
//  - Live counts for StatusReport.cameras (on the grab thread, lock-free): frames delivered,
//    device sequence gaps, damaged frames, and a measured frame rate.
//  - The newest frame at most every `preview_every` (a copy, for PreviewRequests).
// The core sees the camera only through capture/camera.h: no backend header is included.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "capture/camera.h"
#include "capture/recording/clock_mapping.h"
#include "client/clocksync/local_clock.h"

namespace swimcap::session {

struct ObservedCounts {
  std::uint64_t frames_captured = 0;  ///< delivered by the camera since it was opened
  std::uint64_t device_gaps = 0;      ///< frames missing in the device sequence (sum of dropped_before)
  std::uint64_t damaged = 0;          ///< frames the backend flagged kFrameDamaged
  double fps = 0;                     ///< measured over the last ~2 s; 0 when not streaming
  /// Frames handed to the recorder since BeginTake() whose session time (by the take's
  /// mapping) lies in [T0, T1): what the take should hold once everything is on disk.
  std::uint64_t take_frames = 0;
  std::string last_error;             ///< last error/disconnect event of the camera ("" = none)
  bool lost = false;                  ///< disconnected / control lost: needs Reopen()
  std::uint64_t reopens = 0;          ///< successful Reopen()s
};

class ObservedCamera final : public capture::Camera, private capture::FrameSink {
 public:
  /// `name` is the node config's camera name (file names, StatusReport camera_id).
  ObservedCamera(std::string name, std::unique_ptr<capture::Camera> camera, const clocksync::LocalClock* clock,
                 Duration preview_every = Milliseconds(200));
  ~ObservedCamera() override;

  const std::string& name() const { return name_; }
  /// The wrapped camera's DeviceInfo (backend device id: what manifest.json records). The
  /// session protocol calls the camera by name() (Hello Device.id, StatusReport camera_id).
  const capture::DeviceInfo& info() const override { return camera_->info(); }
  Status Open(const capture::Format& format) override;
  Status Start(capture::FrameSink* sink) override;
  Status Stop() override;
  void Close() override;
  capture::CameraStats stats() const override { return camera_->stats(); }
  capture::Format format() const override { return camera_->format(); }

  /// Closes and opens the camera again with the format of the last Open() (or, for a camera
  /// opened before it was wrapped, its current format) after a disconnect or a lost control
  /// channel; clears lost() on success.
  Status Reopen();
  /// A disconnect/lost-control event came, or Start() failed as unavailable: the camera
  /// cannot stream until Reopen() succeeds.
  bool lost() const { return lost_.load(); }

  ObservedCounts counts() const;
  /// Take window for ObservedCounts::take_frames: counting starts at SetTakeStart(t0) and
  /// ends at t1 (SetTakeStop); `mapping` must outlive the take. EndTake() stops counting.
  void BeginTake(const capture::recording::ClockMapping* mapping);
  void SetTakeStart(SessionTime t0) { take_t0_ns_.store(t0.ns()); }
  void SetTakeStop(SessionTime t1) { take_t1_ns_.store(t1.ns()); }
  void EndTake() { take_mapping_.store(nullptr); }
  /// A copy of a recent frame (at most `preview_every` old while streaming).
  std::optional<capture::Frame> LastFrame() const;

 private:
  void OnFrame(capture::Frame&& frame) override;
  void OnEvent(const capture::CameraEvent& event) override;

  const std::string name_;
  std::unique_ptr<capture::Camera> camera_;
  const clocksync::LocalClock* clock_;
  const Duration preview_every_;
  std::atomic<capture::FrameSink*> sink_{nullptr};

  std::atomic<std::uint64_t> captured_{0};
  std::atomic<std::uint64_t> gaps_{0};
  std::atomic<std::uint64_t> damaged_{0};
  std::atomic<const capture::recording::ClockMapping*> take_mapping_{nullptr};
  std::atomic<std::int64_t> take_t0_ns_{kInvalidTimeNs};
  std::atomic<std::int64_t> take_t1_ns_{kInvalidTimeNs};
  std::atomic<std::uint64_t> take_frames_{0};
  std::atomic<bool> lost_{false};
  std::atomic<std::uint64_t> reopens_{0};
  std::optional<capture::Format> open_format_;  ///< of the last successful Open()
  // Frame-rate window (grab thread writes, readers take the mutex).
  mutable std::mutex rate_mutex_;
  MonotonicTime window_start_;
  std::uint64_t window_frames_ = 0;
  double fps_ = 0;
  MonotonicTime last_frame_time_;
  std::string last_error_;

  mutable std::mutex last_mutex_;
  std::optional<capture::Frame> last_;
  MonotonicTime last_copy_;
};

}  // namespace swimcap::session
