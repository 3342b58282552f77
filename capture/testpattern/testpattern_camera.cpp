#include "capture/testpattern/testpattern_camera.h"

#include <time.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cstring>
#include <mutex>
#include <thread>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/imgutils.h>
}

#include <fmt/format.h>

namespace swimcap::capture::testpattern {

namespace {

struct Faults {
  std::uint64_t devices = 2;
  std::uint64_t drop_every = 0;
  std::uint64_t damage_every = 0;
  std::uint64_t fail_after = 0;
  std::uint64_t burst = 0;
};

Result<Faults> ParseOptions(const DeviceOptions& options) {
  Faults f;
  for (const auto& [key, value] : options) {
    std::uint64_t* target = nullptr;
    if (key == "devices") target = &f.devices;
    else if (key == "drop_every") target = &f.drop_every;
    else if (key == "damage_every") target = &f.damage_every;
    else if (key == "fail_after") target = &f.fail_after;
    else if (key == "burst") target = &f.burst;
    else {
      return MakeError(ErrorCode::kInvalidArgument,
                       "testpattern: unknown device option '{}' (known: devices, drop_every, "
                       "damage_every, fail_after, burst)",
                       key);
    }
    auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), *target);
    if (ec != std::errc() || ptr != value.data() + value.size() || value.empty()) {
      return MakeError(ErrorCode::kInvalidArgument, "testpattern: option '{}' = '{}' is not a non-negative integer",
                       key, value);
    }
  }
  return f;
}

void FillYuv420p(std::uint8_t* y, std::uint8_t* u, std::uint8_t* v, int w, int h, int n) {
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) y[r * w + c] = static_cast<std::uint8_t>(((c + 4 * n) / 16 % 2) ? 200 : 40 + r % 64);
  }
  const int cw = (w + 1) / 2, ch = (h + 1) / 2;
  for (int i = 0; i < cw * ch; ++i) {
    u[i] = static_cast<std::uint8_t>(128 + (i % cw) / 8);
    v[i] = static_cast<std::uint8_t>(128 - (i / cw) / 8);
  }
}

/// Encodes one synthetic frame with libavcodec (DV or MJPEG).
Result<std::vector<std::uint8_t>> EncodeFrame(AVCodecID id, const Format& format, int n) {
  const AVCodec* codec = avcodec_find_encoder(id);
  if (!codec) return MakeError(ErrorCode::kUnsupported, "testpattern: no {} encoder in this FFmpeg", avcodec_get_name(id));
  AVCodecContext* ctx = avcodec_alloc_context3(codec);
  const AVPixelFormat pix = id == AV_CODEC_ID_DVVIDEO ? AV_PIX_FMT_YUV420P : AV_PIX_FMT_YUVJ420P;
  ctx->width = format.width;
  ctx->height = format.height;
  ctx->pix_fmt = pix;
  ctx->time_base = AVRational{format.rate_den, format.rate_num};
  ctx->framerate = AVRational{format.rate_num, format.rate_den};
  ctx->field_order = format.field_order == FieldOrder::kBottomFirst ? AV_FIELD_BB
                     : format.field_order == FieldOrder::kTopFirst  ? AV_FIELD_TT
                                                                    : AV_FIELD_PROGRESSIVE;
  if (id == AV_CODEC_ID_DVVIDEO && format.field_order != FieldOrder::kProgressive) {
    ctx->flags |= AV_CODEC_FLAG_INTERLACED_DCT;
  }
  std::vector<std::uint8_t> out;
  Status error;
  if (avcodec_open2(ctx, codec, nullptr) < 0) {
    avcodec_free_context(&ctx);
    return MakeError(ErrorCode::kUnsupported, "testpattern: cannot encode {} at {}", avcodec_get_name(id),
                     format.ToString());
  }
  AVFrame* frame = av_frame_alloc();
  frame->format = pix;
  frame->width = format.width;
  frame->height = format.height;
  av_frame_get_buffer(frame, 0);
  std::vector<std::uint8_t> planes(FrameBytes(Format{PixelFormat::kYuv420p, format.width, format.height, 25, 1, FieldOrder::kProgressive}));
  const int w = format.width, h = format.height;
  std::uint8_t* y = planes.data();
  std::uint8_t* u = y + static_cast<std::size_t>(w) * h;
  std::uint8_t* v = u + static_cast<std::size_t>((w + 1) / 2) * ((h + 1) / 2);
  FillYuv420p(y, u, v, w, h, n);
  for (int r = 0; r < h; ++r) std::memcpy(frame->data[0] + r * frame->linesize[0], y + r * w, w);
  for (int r = 0; r < (h + 1) / 2; ++r) {
    std::memcpy(frame->data[1] + r * frame->linesize[1], u + r * ((w + 1) / 2), (w + 1) / 2);
    std::memcpy(frame->data[2] + r * frame->linesize[2], v + r * ((w + 1) / 2), (w + 1) / 2);
  }
  frame->pts = n;
  frame->interlaced_frame = format.field_order != FieldOrder::kProgressive;
  frame->top_field_first = format.field_order == FieldOrder::kTopFirst;
  AVPacket* pkt = av_packet_alloc();
  if (avcodec_send_frame(ctx, frame) >= 0 && avcodec_receive_packet(ctx, pkt) >= 0) {
    out.assign(pkt->data, pkt->data + pkt->size);
  }
  av_packet_free(&pkt);
  av_frame_free(&frame);
  avcodec_free_context(&ctx);
  if (out.empty()) return MakeError(ErrorCode::kInternal, "testpattern: {} encoder produced nothing", avcodec_get_name(id));
  return out;
}

/// The frame payload for pattern step n in any format.
Result<std::vector<std::uint8_t>> MakePattern(const Format& format, int n) {
  if (format.pixel_format == PixelFormat::kDv) return EncodeFrame(AV_CODEC_ID_DVVIDEO, format, n);
  if (format.pixel_format == PixelFormat::kMjpeg) return EncodeFrame(AV_CODEC_ID_MJPEG, format, n);
  std::vector<std::uint8_t> data(FrameBytes(format));
  const int w = format.width, h = format.height;
  switch (format.pixel_format) {
    case PixelFormat::kYuv420p: {
      std::uint8_t* y = data.data();
      std::uint8_t* u = y + static_cast<std::size_t>(w) * h;
      std::uint8_t* v = u + static_cast<std::size_t>((w + 1) / 2) * ((h + 1) / 2);
      FillYuv420p(y, u, v, w, h, n);
      break;
    }
    default: {
      // Packed formats: a diagonal ramp moving with n (every byte varies).
      const std::size_t row = data.size() / static_cast<std::size_t>(h);
      for (int r = 0; r < h; ++r) {
        for (std::size_t c = 0; c < row; ++c) data[r * row + c] = static_cast<std::uint8_t>(c / 3 + r + 4 * n);
      }
    }
  }
  return data;
}

class TestPatternCamera final : public Camera {
 public:
  TestPatternCamera(DeviceInfo info, Faults faults) : info_(std::move(info)), faults_(faults) {}
  ~TestPatternCamera() override {
    (void)Stop();
  }

  const DeviceInfo& info() const override { return info_; }

  Status Open(const Format& format) override {
    std::lock_guard lock(mutex_);
    if (state_ != State::kClosed) return MakeError(ErrorCode::kState, "testpattern {}: already open", info_.id);
    SWIMCAP_RETURN_IF_ERROR(format.Check());
    if (format.pixel_format == PixelFormat::kDv &&
        !(format.width == 720 && (format.height == 576 || format.height == 480))) {
      return MakeError(ErrorCode::kUnsupported, "testpattern {}: DV needs 720x576 (PAL) or 720x480 (NTSC), got {}x{}",
                       info_.id, format.width, format.height);
    }
    // A cycle of distinct frames, made once: the grab loop only copies.
    constexpr int kCycle = 8;
    patterns_.clear();
    for (int n = 0; n < kCycle; ++n) {
      SWIMCAP_ASSIGN_OR_RETURN(auto data, MakePattern(format, n));
      patterns_.push_back(std::move(data));
    }
    format_ = format;
    state_ = State::kOpened;
    return OkStatus();
  }

  Status Start(FrameSink* sink) override {
    std::lock_guard lock(mutex_);
    if (state_ != State::kOpened) return MakeError(ErrorCode::kState, "testpattern {}: start needs an opened camera", info_.id);
    if (!sink) return MakeError(ErrorCode::kInvalidArgument, "testpattern {}: no sink", info_.id);
    stop_ = false;
    state_ = State::kStreaming;
    thread_ = std::thread([this, sink] { GrabLoop(sink); });
    return OkStatus();
  }

  Status Stop() override {
    std::thread t;
    {
      std::lock_guard lock(mutex_);
      if (state_ != State::kStreaming) return OkStatus();
      stop_ = true;
      t = std::move(thread_);
      state_ = State::kOpened;
    }
    if (t.joinable()) t.join();
    return OkStatus();
  }

  void Close() override {
    (void)Stop();
    std::lock_guard lock(mutex_);
    state_ = State::kClosed;
    patterns_.clear();
  }

  CameraStats stats() const override {
    CameraStats s;
    s.frames_delivered = delivered_.load();
    s.frames_dropped_device = dropped_.load();
    s.frames_damaged = damaged_.load();
    return s;
  }

  Format format() const override {
    std::lock_guard lock(mutex_);
    return format_;
  }

 private:
  enum class State { kClosed, kOpened, kStreaming };

  void GrabLoop(FrameSink* sink) {
    const Duration period = format_.FramePeriod();
    const MonotonicTime start = NowMonotonic() + period;
    std::uint64_t seq = 0;         // device sequence of the next frame
    std::uint64_t delivered = 0;
    std::uint32_t pending_drops = 0;
    const std::uint64_t burst = faults_.burst > 0 ? faults_.burst : 1;
    while (!stop_) {
      // Wait for the last frame of this burst to be "captured".
      const MonotonicTime due = start + period * static_cast<std::int64_t>(seq + burst - 1);
      while (!stop_) {
        const Duration left = due - NowMonotonic();
        if (left <= Duration(0)) break;
        const Duration nap = std::min(left, Milliseconds(20));
        timespec ts{static_cast<time_t>(nap.count() / 1000000000), static_cast<long>(nap.count() % 1000000000)};
        ::nanosleep(&ts, nullptr);
      }
      if (stop_) break;
      for (std::uint64_t b = 0; b < burst && !stop_; ++b, ++seq) {
        if (faults_.drop_every > 0 && (seq + 1) % faults_.drop_every == 0) {
          ++pending_drops;  // lost in the "device": the next frame reports the gap
          ++dropped_;
          continue;
        }
        if (faults_.fail_after > 0 && delivered >= faults_.fail_after) {
          sink->OnEvent(CameraEvent{CameraEventType::kDisconnected,
                                    fmt::format("testpattern {}: simulated disconnect after {} frames", info_.id, delivered),
                                    NowMonotonic()});
          return;
        }
        Frame frame;
        frame.format = format_;
        frame.data = patterns_[seq % patterns_.size()];
        FrameMetadata& md = frame.metadata;
        md.sequence = seq;
        md.device_time = DeviceTime::FromNs(static_cast<std::int64_t>(seq) * period.count());
        md.host_time = start + period * static_cast<std::int64_t>(seq);
        md.field_order = format_.field_order;
        md.dropped_before = pending_drops;
        if (pending_drops > 0) md.flags |= kFrameDroppedBefore;
        pending_drops = 0;
        if (faults_.damage_every > 0 && (seq + 1) % faults_.damage_every == 0) {
          md.flags |= kFrameDamaged;
          ++damaged_;
        }
        sink->OnFrame(std::move(frame));
        ++delivered;
        ++delivered_;
      }
    }
  }

  DeviceInfo info_;
  const Faults faults_;
  mutable std::mutex mutex_;
  State state_ = State::kClosed;
  Format format_;
  std::vector<std::vector<std::uint8_t>> patterns_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> delivered_{0}, dropped_{0}, damaged_{0};
};

DeviceInfo MakeInfo(const std::string& id) {
  DeviceInfo info;
  info.backend = "testpattern";
  info.id = id;
  info.model = "Test pattern";
  info.vendor = "swimcap";
  info.serial = "TP-" + id;
  info.formats = {
      Format{PixelFormat::kYuv420p, 720, 576, 25, 1, FieldOrder::kBottomFirst},
      Format{PixelFormat::kDv, 720, 576, 25, 1, FieldOrder::kBottomFirst},
      Format{PixelFormat::kMono8, 512, 512, 50, 1, FieldOrder::kProgressive},
      Format{PixelFormat::kMjpeg, 640, 480, 30, 1, FieldOrder::kProgressive},
  };
  return info;
}

class TestPatternBackend final : public CameraBackend {
 public:
  std::string name() const override { return "testpattern"; }
  Result<std::vector<DeviceInfo>> Enumerate(const DeviceOptions& options) override {
    SWIMCAP_ASSIGN_OR_RETURN(Faults faults, ParseOptions(options));
    std::vector<DeviceInfo> devices;
    for (std::uint64_t i = 0; i < faults.devices; ++i) devices.push_back(MakeInfo(std::to_string(i)));
    return devices;
  }
  Result<std::unique_ptr<Camera>> Create(const std::string& device_id, const DeviceOptions& options) override {
    return CreateTestPatternCamera(device_id, options);
  }
};

}  // namespace

Result<std::unique_ptr<Camera>> CreateTestPatternCamera(const std::string& device_id, const DeviceOptions& options) {
  SWIMCAP_ASSIGN_OR_RETURN(Faults faults, ParseOptions(options));
  std::uint64_t index = 0;
  auto [ptr, ec] = std::from_chars(device_id.data(), device_id.data() + device_id.size(), index);
  if (ec != std::errc() || ptr != device_id.data() + device_id.size() || device_id.empty()) {
    return MakeError(ErrorCode::kNotFound, "testpattern: no device '{}' (ids are 0, 1, ...)", device_id);
  }
  return std::unique_ptr<Camera>(new TestPatternCamera(MakeInfo(device_id), faults));
}

SWIMCAP_REGISTER_CAMERA_BACKEND("testpattern", TestPatternBackend)

}  // namespace swimcap::capture::testpattern
