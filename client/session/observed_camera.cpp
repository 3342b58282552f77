#include "client/session/observed_camera.h"

#include <utility>

#include <fmt/format.h>

namespace swimcap::session {

ObservedCamera::ObservedCamera(std::string name, std::unique_ptr<capture::Camera> camera,
                               const clocksync::LocalClock* clock, Duration preview_every)
    : name_(std::move(name)), camera_(std::move(camera)), clock_(clock), preview_every_(preview_every) {}

ObservedCamera::~ObservedCamera() {
  (void)camera_->Stop();
  camera_->Close();
}

Status ObservedCamera::Open(const capture::Format& format) {
  Status st = camera_->Open(format);
  if (st) {
    open_format_ = format;
    lost_.store(false);
  }
  return st;
}

Status ObservedCamera::Reopen() {
  // The format of our last Open(), else the one the camera was opened with before it was
  // handed to us (the node opens cameras, then wraps them).
  const capture::Format format = open_format_ ? *open_format_ : camera_->format();
  (void)camera_->Stop();
  camera_->Close();
  Status st = camera_->Open(format);
  if (!st) return st.error().Context(fmt::format("camera '{}': reopen", name_));
  open_format_ = format;
  lost_.store(false);
  reopens_.fetch_add(1);
  std::lock_guard lock(rate_mutex_);
  last_error_.clear();
  return OkStatus();
}

Status ObservedCamera::Start(capture::FrameSink* sink) {
  if (sink == nullptr) return MakeError(ErrorCode::kInvalidArgument, "camera '{}': no sink", name_);
  sink_.store(sink);
  {
    std::lock_guard lock(rate_mutex_);
    window_start_ = MonotonicTime::Invalid();
    window_frames_ = 0;
    fps_ = 0;
  }
  Status st = camera_->Start(this);
  if (!st) {
    sink_.store(nullptr);
    if (st.error().code == ErrorCode::kUnavailable) lost_.store(true);
  }
  return st;
}

Status ObservedCamera::Stop() {
  Status st = camera_->Stop();
  std::lock_guard lock(rate_mutex_);
  fps_ = 0;
  return st;
}

void ObservedCamera::Close() { camera_->Close(); }

ObservedCounts ObservedCamera::counts() const {
  ObservedCounts c;
  c.frames_captured = captured_.load();
  c.device_gaps = gaps_.load();
  c.damaged = damaged_.load();
  c.take_frames = take_frames_.load();
  std::lock_guard lock(rate_mutex_);
  // A camera that stopped delivering reads as 0 fps, not its last rate.
  const bool stale = !last_frame_time_.valid() || NowMonotonic() - last_frame_time_ > Seconds(2);
  c.fps = stale ? 0 : fps_;
  c.last_error = last_error_;
  c.lost = lost_.load();
  c.reopens = reopens_.load();
  return c;
}

void ObservedCamera::BeginTake(const capture::recording::ClockMapping* mapping) {
  take_t0_ns_.store(kInvalidTimeNs);
  take_t1_ns_.store(kInvalidTimeNs);
  take_frames_.store(0);
  take_mapping_.store(mapping);
}

std::optional<capture::Frame> ObservedCamera::LastFrame() const {
  std::lock_guard lock(last_mutex_);
  return last_;
}

void ObservedCamera::OnFrame(capture::Frame&& frame) {
  // The node's clock: identity in production, the injected offset/drift in tests.
  if (!clock_->is_identity() && frame.metadata.host_time.valid()) {
    frame.metadata.host_time = clock_->FromMonotonic(frame.metadata.host_time);
  }
  captured_.fetch_add(1, std::memory_order_relaxed);
  if (frame.metadata.dropped_before > 0) gaps_.fetch_add(frame.metadata.dropped_before, std::memory_order_relaxed);
  if (frame.metadata.flags & capture::kFrameDamaged) damaged_.fetch_add(1, std::memory_order_relaxed);
  if (const auto* mapping = take_mapping_.load(); mapping != nullptr && frame.metadata.host_time.valid()) {
    const std::int64_t t0 = take_t0_ns_.load(), t1 = take_t1_ns_.load();
    if (t0 != kInvalidTimeNs) {
      const std::int64_t s = mapping->ToSession(frame.metadata.host_time).time.ns();
      if (s >= t0 && (t1 == kInvalidTimeNs || s < t1)) take_frames_.fetch_add(1, std::memory_order_relaxed);
    }
  }
  const MonotonicTime now = NowMonotonic();
  {
    std::lock_guard lock(rate_mutex_);
    if (!window_start_.valid()) {
      window_start_ = now;
      window_frames_ = 0;
    } else {
      ++window_frames_;
      const Duration span = now - window_start_;
      if (span >= Seconds(2)) {
        fps_ = static_cast<double>(window_frames_) / ToSeconds(span);
        window_start_ = now;
        window_frames_ = 0;
      } else if (fps_ == 0 && span >= Milliseconds(500)) {
        fps_ = static_cast<double>(window_frames_) / ToSeconds(span);  // first estimate, early
      }
    }
    last_frame_time_ = now;
  }
  if (!last_copy_.valid() || now - last_copy_ >= preview_every_) {
    last_copy_ = now;  // grab thread only
    capture::Frame copy = frame;
    std::lock_guard lock(last_mutex_);
    last_ = std::move(copy);
  }
  if (auto* sink = sink_.load()) sink->OnFrame(std::move(frame));
}

void ObservedCamera::OnEvent(const capture::CameraEvent& event) {
  if (event.type == capture::CameraEventType::kError || event.type == capture::CameraEventType::kDisconnected) {
    std::lock_guard lock(rate_mutex_);
    last_error_ = event.message;
  }
  if (event.type == capture::CameraEventType::kDisconnected) lost_.store(true);
  if (auto* sink = sink_.load()) sink->OnEvent(event);
}

}  // namespace swimcap::session
