#include "client/session/sim_clock_camera.h"

#include <ctime>

#include <fmt/format.h>

namespace swimcap::session {
namespace {

// 3x5 digit glyphs, one bit per pixel, rows top to bottom.
constexpr std::uint16_t kDigits[10] = {0x7B6F, 0x2C97, 0x73E7, 0x73CF, 0x5BC9,
                                       0x79CF, 0x79EF, 0x7249, 0x7BEF, 0x7BCF};

void DrawNumber(std::vector<std::uint8_t>& img, int width, int height, std::uint64_t n) {
  const std::string text = std::to_string(n);
  const int scale = std::max(1, height / 24);
  int x0 = 4;
  for (char ch : text) {
    const std::uint16_t glyph = kDigits[ch - '0'];
    for (int r = 0; r < 5; ++r) {
      for (int c = 0; c < 3; ++c) {
        if (!((glyph >> (14 - (r * 3 + c))) & 1)) continue;
        for (int dy = 0; dy < scale; ++dy) {
          for (int dx = 0; dx < scale; ++dx) {
            const int x = x0 + c * scale + dx, y = 4 + r * scale + dy;
            if (x < width && y < height) img[static_cast<std::size_t>(y * width + x)] = 255;
          }
        }
      }
    }
    x0 += 4 * scale;
  }
}

}  // namespace

SimClockCamera::SimClockCamera(SimClockCameraOptions options, const clocksync::LocalClock* clock)
    : options_(std::move(options)), clock_(clock) {
  info_.backend = "sim-clock";
  info_.id = options_.id;
  info_.model = "swimcap timing sim camera";
  info_.vendor = "swimcap";
  info_.serial = options_.id;
  capture::Format f;
  f.pixel_format = capture::PixelFormat::kMono8;
  f.width = options_.width;
  f.height = options_.height;
  f.rate_num = options_.rate_num;
  f.rate_den = options_.rate_den;
  f.field_order = capture::FieldOrder::kProgressive;
  info_.formats = {f};
  format_ = f;
}

SimClockCamera::~SimClockCamera() {
  (void)Stop();
  Close();
}

Status SimClockCamera::Open(const capture::Format& format) {
  if (state_ != State::kClosed) return MakeError(ErrorCode::kState, "camera {}: already open", options_.id);
  SWIMCAP_RETURN_IF_ERROR(format.Check());
  if (format.pixel_format != capture::PixelFormat::kMono8) {
    return MakeError(ErrorCode::kUnsupported, "camera {}: only mono8", options_.id);
  }
  format_ = format;
  if (!options_.truth_path.empty() && truth_ == nullptr) {
    truth_ = std::fopen(options_.truth_path.c_str(), "a");
    if (truth_ == nullptr) {
      return MakeError(ErrorCode::kIo, "camera {}: cannot open truth file {}", options_.id, options_.truth_path);
    }
    std::fputs("sequence,true_session_ns,host_ns\n", truth_);
  }
  state_ = State::kOpened;
  return OkStatus();
}

Status SimClockCamera::Start(capture::FrameSink* sink) {
  if (state_ != State::kOpened) return MakeError(ErrorCode::kState, "camera {}: not opened", options_.id);
  stop_ = false;
  state_ = State::kStreaming;
  thread_ = std::thread([this, sink] { Loop(sink); });
  return OkStatus();
}

Status SimClockCamera::Stop() {
  if (state_ != State::kStreaming) return OkStatus();
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (truth_) std::fflush(truth_);
  state_ = State::kOpened;
  return OkStatus();
}

void SimClockCamera::Close() {
  if (state_ == State::kStreaming) (void)Stop();
  if (truth_) std::fclose(truth_);
  truth_ = nullptr;
  state_ = State::kClosed;
}

capture::CameraStats SimClockCamera::stats() const {
  capture::CameraStats s;
  s.frames_delivered = delivered_.load();
  return s;
}

std::optional<capture::Frame> SimClockCamera::LastFrame() const {
  std::lock_guard lock(last_mutex_);
  return last_;
}

void SimClockCamera::Loop(capture::FrameSink* sink) {
  const std::int64_t period = format_.FramePeriod().count();
  const std::int64_t phase = options_.phase.count() % period;
  // The camera's grid: instants phase + k * period on the true clock; the sequence keeps
  // counting across Stop/Start (a free-running camera that was merely not read).
  const std::int64_t now = NowMonotonic().ns();
  std::int64_t k = (now - phase) / period + 1;
  MonotonicTime last_flush = NowMonotonic();
  while (!stop_) {
    const std::int64_t instant = phase + k * period;
    timespec ts{static_cast<time_t>(instant / 1000000000), static_cast<long>(instant % 1000000000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    if (stop_) break;
    capture::Frame frame;
    frame.format = format_;
    frame.metadata.sequence = next_sequence_++;
    const MonotonicTime truth = MonotonicTime::FromNs(instant);
    frame.metadata.host_time = clock_->FromMonotonic(truth);
    frame.metadata.device_time = DeviceTime::FromNs(instant);
    frame.metadata.flags = capture::kFrameHostTimeKernel;
    frame.data.assign(static_cast<std::size_t>(format_.width * format_.height),
                      static_cast<std::uint8_t>(32 + (k % 64)));
    DrawNumber(frame.data, format_.width, format_.height, frame.metadata.sequence);
    if (truth_) {
      std::fprintf(truth_, "%llu,%lld,%lld\n", static_cast<unsigned long long>(frame.metadata.sequence),
                   static_cast<long long>(instant), static_cast<long long>(frame.metadata.host_time.ns()));
      if (NowMonotonic() - last_flush > Milliseconds(500)) {
        std::fflush(truth_);
        last_flush = NowMonotonic();
      }
    }
    {
      std::lock_guard lock(last_mutex_);
      last_ = frame;
    }
    delivered_++;
    sink->OnFrame(std::move(frame));
    // Skip grid points we overslept (counted as device gaps by the recorder's sequence).
    const std::int64_t after = NowMonotonic().ns();
    k += 1;
    while (phase + k * period < after - period) {
      ++k;
      ++next_sequence_;
    }
  }
}

}  // namespace swimcap::session
