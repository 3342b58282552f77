// aravis backend: GigE Vision / USB3 Vision cameras through libaravis 0.8.
//
// Threads: Aravis runs its own receive thread per stream, filling the buffers we push
// (the pool) and queueing finished ones. Our grab thread pops them, turns each into a
// Frame (copy, metadata, accounting), pushes the buffer back and calls the sink, and is
// the only thread that talks to the sink. The heartbeat thread of ArvGvDevice emits
// "control-lost"; our handler only sets an atomic the grab thread turns into a
// kDisconnected event.
#include <arv.h>
#include <gio/gio.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <mutex>
#include <numeric>
#include <thread>

#include <fmt/format.h>

#include "capture/backends/aravis/aravis_support.h"
#include "capture/backends/support/backend_log.h"
#include "capture/camera.h"

namespace swimcap::capture::aravis {

namespace {

spdlog::logger& Log() {
  static const auto logger = backends::MakeBackendLogger("capture.aravis");
  return *logger;
}

// Aravis' device list is process-global and not documented as thread-safe.
std::mutex& AravisListMutex() {
  static std::mutex mutex;
  return mutex;
}

/// Takes ownership of a GError and turns it into our Error. `code` is what the failure
/// means for the request (e.g. a refused packet size is an invalid argument), except that a
/// camera which did not answer or is not ours to control is unavailable whatever was asked:
/// the caller may retry those once the camera is back.
Error TakeGError(GError* error, ErrorCode code, const std::string& what) {
  std::string message = error != nullptr && error->message != nullptr ? error->message : "unknown error";
  if (error != nullptr && error->domain == ARV_DEVICE_ERROR &&
      (error->code == ARV_DEVICE_ERROR_TIMEOUT || error->code == ARV_DEVICE_ERROR_TRANSFER_ERROR ||
       error->code == ARV_DEVICE_ERROR_NOT_CONNECTED || error->code == ARV_DEVICE_ERROR_NOT_CONTROLLER)) {
    code = ErrorCode::kUnavailable;
  }
  if (error != nullptr) g_error_free(error);
  return Error{code, fmt::format("aravis: {}: {}", what, message)};
}

std::string OrEmpty(const char* s) { return s != nullptr ? s : ""; }

/// Frame rate as a rational: keep the request if the camera granted it, else millihertz.
void RateFromCamera(double fps, const Format& requested, int* num, int* den) {
  const double asked = static_cast<double>(requested.rate_num) / requested.rate_den;
  if (requested.rate_num > 0 && requested.rate_den > 0 && std::fabs(fps - asked) < 1e-3) {
    *num = requested.rate_num;
    *den = requested.rate_den;
    return;
  }
  long n = std::lround(fps * 1000.0);
  long d = 1000;
  const long g = std::gcd(n, d);
  if (g > 0) { n /= g; d /= g; }
  *num = static_cast<int>(n);
  *den = static_cast<int>(d);
}

/// Formats a camera offers: each supported pixel format at its current size and rate.
std::vector<Format> ReadFormats(ArvCamera* camera) {
  std::vector<Format> formats;
  GError* error = nullptr;
  gint x = 0, y = 0, width = 0, height = 0;
  arv_camera_get_region(camera, &x, &y, &width, &height, &error);
  if (error != nullptr) { g_clear_error(&error); return formats; }
  double fps = 0;
  if (arv_camera_is_frame_rate_available(camera, nullptr)) {
    fps = arv_camera_get_frame_rate(camera, &error);
    g_clear_error(&error);
  }
  guint n = 0;
  gint64* available = arv_camera_dup_available_pixel_formats(camera, &n, &error);
  g_clear_error(&error);
  for (guint i = 0; available != nullptr && i < n; ++i) {
    auto pf = FromArvPixelFormat(static_cast<ArvPixelFormat>(available[i]));
    if (!pf) continue;
    Format f;
    f.pixel_format = *pf;
    f.width = width;
    f.height = height;
    Format asked;
    asked.rate_num = 0;
    if (fps > 0) RateFromCamera(fps, asked, &f.rate_num, &f.rate_den);
    formats.push_back(f);
  }
  g_free(available);
  return formats;
}

bool IsLoopbackCamera(ArvCamera* camera) {
  ArvDevice* device = arv_camera_get_device(camera);
  if (!ARV_IS_GV_DEVICE(device)) return false;
  GSocketAddress* address = arv_gv_device_get_device_address(ARV_GV_DEVICE(device));
  if (address == nullptr || !G_IS_INET_SOCKET_ADDRESS(address)) return false;
  GInetAddress* inet = g_inet_socket_address_get_address(G_INET_SOCKET_ADDRESS(address));
  return inet != nullptr && g_inet_address_get_is_loopback(inet);
}

enum class State { kClosed, kOpened, kStreaming };

class AravisCamera final : public Camera {
 public:
  AravisCamera(DeviceInfo info, AravisOptions options)
      : info_(std::move(info)), options_(options) {}
  ~AravisCamera() override { Close(); }

  const DeviceInfo& info() const override { return info_; }
  Format format() const override { return format_; }

  CameraStats stats() const override {
    CameraStats s;
    s.frames_delivered = delivered_.load();
    s.frames_dropped_device = dropped_.load();
    s.frames_damaged = damaged_.load();
    return s;
  }

  Status Open(const Format& requested) override {
    if (state_ != State::kClosed) {
      return MakeError(ErrorCode::kState, "aravis {}: Open() while already open", info_.id);
    }
    GError* error = nullptr;
    camera_ = arv_camera_new(info_.id.c_str(), &error);
    if (camera_ == nullptr) {
      return TakeGError(error, ErrorCode::kUnavailable, fmt::format("opening camera '{}'", info_.id));
    }
    if (auto st = Configure(requested); !st) {
      ReleaseCamera();
      return st;
    }
    control_lost_.store(false);
    control_lost_handler_ = g_signal_connect(arv_camera_get_device(camera_), "control-lost",
                                             G_CALLBACK(&AravisCamera::OnControlLost), this);
    state_ = State::kOpened;
    Log().info("{}: opened {} (payload {} bytes, {} ids)", info_.id, format_.ToString(),
               payload_, extended_ids_ ? "64-bit" : "16-bit");
    return OkStatus();
  }

  Status Start(FrameSink* sink) override {
    if (state_ != State::kOpened) {
      return MakeError(ErrorCode::kState, "aravis {}: Start() needs an opened, stopped camera",
                       info_.id);
    }
    if (sink == nullptr) {
      return MakeError(ErrorCode::kInvalidArgument, "aravis {}: Start() without a sink", info_.id);
    }
    if (control_lost_.load()) {
      return MakeError(ErrorCode::kUnavailable,
                       "aravis {}: control of the camera was lost; Close() and Open() again",
                       info_.id);
    }
    GError* error = nullptr;
    stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &error);
    if (stream_ == nullptr) {
      return TakeGError(error, ErrorCode::kUnavailable, fmt::format("{}: creating stream", info_.id));
    }
    if (ARV_IS_GV_STREAM(stream_)) {
      auto probe = ProbeSocketBuffer(options_.socket_buffer_bytes);
      if (!probe) {
        Log().warn("{}: {}", info_.id, probe.error().message);
      } else if (probe->warning) {
        Log().warn("{}: {}", info_.id, *probe->warning);
      } else {
        Log().info("{}: receive socket buffer {} bytes (net.core.rmem_max {})", info_.id,
                   probe->granted, probe->rmem_max);
      }
      g_object_set(stream_, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED,
                   "socket-buffer-size", options_.socket_buffer_bytes, "packet-resend",
                   options_.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS
                                          : ARV_GV_STREAM_PACKET_RESEND_NEVER,
                   nullptr);
      if (options_.packet_timeout_us) {
        g_object_set(stream_, "packet-timeout", static_cast<guint>(*options_.packet_timeout_us), nullptr);
      }
      if (options_.frame_retention_us) {
        g_object_set(stream_, "frame-retention", static_cast<guint>(*options_.frame_retention_us),
                     nullptr);
      }
    }
    for (int i = 0; i < options_.buffers; ++i) {
      arv_stream_push_buffer(stream_, arv_buffer_new_allocate(payload_));
    }
    accounting_ = BufferAccounting(extended_ids_, arv_camera_is_gv_device(camera_));
    arv_camera_start_acquisition(camera_, &error);
    if (error != nullptr) {
      g_clear_object(&stream_);
      return TakeGError(error, ErrorCode::kUnavailable, fmt::format("{}: starting acquisition", info_.id));
    }
    sink_ = sink;
    stop_.store(false);
    disconnect_reported_ = false;
    state_ = State::kStreaming;
    grab_thread_ = std::thread([this] { GrabLoop(); });
    return OkStatus();
  }

  Status Stop() override {
    if (state_ != State::kStreaming) {
      return MakeError(ErrorCode::kState, "aravis {}: Stop() while not streaming", info_.id);
    }
    stop_.store(true);
    if (grab_thread_.joinable()) grab_thread_.join();
    Status result = OkStatus();
    GError* error = nullptr;
    arv_camera_stop_acquisition(camera_, &error);
    if (error != nullptr) {
      // Expected after a disconnect; the frames are already accounted for.
      Error e = TakeGError(error, ErrorCode::kUnavailable, fmt::format("{}: stopping acquisition", info_.id));
      Log().warn("{}", e.message);
      if (!control_lost_.load()) result = e;
    }
    if (ARV_IS_GV_STREAM(stream_)) {
      guint64 resent = 0, missing = 0;
      arv_gv_stream_get_statistics(ARV_GV_STREAM(stream_), &resent, &missing);
      Log().info("{}: stream stopped: {}; packets resent={} missing={}", info_.id,
                 accounting_.Summary(), resent, missing);
    } else {
      Log().info("{}: stream stopped: {}", info_.id, accounting_.Summary());
    }
    g_clear_object(&stream_);
    sink_ = nullptr;
    state_ = State::kOpened;
    return result;
  }

  void Close() override {
    if (state_ == State::kStreaming) (void)Stop();
    ReleaseCamera();
    state_ = State::kClosed;
  }

 private:
  static void OnControlLost(ArvDevice* /*device*/, gpointer self) {
    auto* camera = static_cast<AravisCamera*>(self);
    camera->control_lost_at_ns_.store(NowMonotonic().ns());
    camera->control_lost_.store(true);
  }

  void ReleaseCamera() {
    if (camera_ != nullptr && control_lost_handler_ != 0) {
      g_signal_handler_disconnect(arv_camera_get_device(camera_), control_lost_handler_);
    }
    control_lost_handler_ = 0;
    g_clear_object(&camera_);
  }

  Status Configure(const Format& requested) {
    GError* error = nullptr;
    const bool gv = arv_camera_is_gv_device(camera_);
    if (gv) {
      const bool loopback = IsLoopbackCamera(camera_);
      // On loopback the packet socket sees nothing (no link-layer capture of lo traffic
      // the way Aravis filters it), so the plain socket is the only one that works.
      if (options_.packet_socket == AravisOptions::PacketSocket::kOff || loopback) {
        arv_camera_gv_set_stream_options(camera_, ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
        Log().info("{}: packet socket disabled ({})", info_.id,
                   loopback ? "camera on loopback" : "packet_socket=off");
      }
      if (options_.packet_size > 0) {
        arv_camera_gv_set_packet_size(camera_, options_.packet_size, &error);
        if (error != nullptr) {
          return TakeGError(error, ErrorCode::kInvalidArgument,
                            fmt::format("{}: packet_size {}", info_.id, options_.packet_size));
        }
      } else {
        const guint size = arv_camera_gv_auto_packet_size(camera_, &error);
        if (error != nullptr) {
          Log().warn("{}", TakeGError(error, ErrorCode::kUnavailable, "packet size negotiation").message);
          error = nullptr;
        } else {
          Log().info("{}: negotiated packet size {}", info_.id, size);
        }
      }
    }
    SWIMCAP_ASSIGN_OR_RETURN(ArvPixelFormat arv_format, ToArvPixelFormat(requested.pixel_format));
    arv_camera_set_pixel_format(camera_, arv_format, &error);
    if (error != nullptr) {
      return TakeGError(error, ErrorCode::kUnsupported,
                        fmt::format("{}: pixel format {}", info_.id, PixelFormatName(requested.pixel_format)));
    }
    if (requested.width > 0 && requested.height > 0) {
      arv_camera_set_region(camera_, 0, 0, requested.width, requested.height, &error);
      if (error != nullptr) {
        return TakeGError(error, ErrorCode::kUnsupported,
                          fmt::format("{}: size {}x{}", info_.id, requested.width, requested.height));
      }
    }
    gint x = 0, y = 0, width = 0, height = 0;
    arv_camera_get_region(camera_, &x, &y, &width, &height, &error);
    if (error != nullptr) return TakeGError(error, ErrorCode::kUnavailable, fmt::format("{}: reading region", info_.id));
    if (requested.width > 0 && (width != requested.width || height != requested.height)) {
      return MakeError(ErrorCode::kUnsupported, "aravis {}: asked for {}x{}, camera set {}x{}",
                       info_.id, requested.width, requested.height, width, height);
    }
    Format negotiated = requested;
    negotiated.width = width;
    negotiated.height = height;
    negotiated.field_order = FieldOrder::kProgressive;  // machine-vision sensors
    if (arv_camera_is_frame_rate_available(camera_, nullptr)) {
      if (requested.rate_num > 0 && requested.rate_den > 0) {
        arv_camera_set_frame_rate(camera_, static_cast<double>(requested.rate_num) / requested.rate_den,
                                  &error);
        if (error != nullptr) {
          return TakeGError(error, ErrorCode::kUnsupported,
                            fmt::format("{}: frame rate {}/{}", info_.id, requested.rate_num, requested.rate_den));
        }
      }
      const double fps = arv_camera_get_frame_rate(camera_, &error);
      if (error != nullptr) return TakeGError(error, ErrorCode::kUnavailable, fmt::format("{}: reading frame rate", info_.id));
      RateFromCamera(fps, requested, &negotiated.rate_num, &negotiated.rate_den);
    } else {
      Log().warn("{}: camera has no frame-rate control; it runs at its own rate", info_.id);
    }
    if (options_.exposure_us) {
      if (!arv_camera_is_exposure_time_available(camera_, nullptr)) {
        return MakeError(ErrorCode::kUnsupported, "aravis {}: option exposure_us set but the camera "
                         "has no exposure time control", info_.id);
      }
      arv_camera_set_exposure_time(camera_, *options_.exposure_us, &error);
      if (error != nullptr) {
        return TakeGError(error, ErrorCode::kInvalidArgument,
                          fmt::format("{}: exposure_us {}", info_.id, *options_.exposure_us));
      }
    }
    extended_ids_ = false;
    if (arv_camera_is_feature_available(camera_, "GevGVSPExtendedIDMode", nullptr)) {
      const char* mode = arv_camera_get_string(camera_, "GevGVSPExtendedIDMode", &error);
      g_clear_error(&error);
      extended_ids_ = mode != nullptr && std::strcmp(mode, "On") == 0;
    }
    arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
    if (error != nullptr) return TakeGError(error, ErrorCode::kUnsupported, fmt::format("{}: continuous acquisition", info_.id));
    payload_ = arv_camera_get_payload(camera_, &error);
    if (error != nullptr) return TakeGError(error, ErrorCode::kUnavailable, fmt::format("{}: reading payload size", info_.id));
    if (payload_ < FrameBytes(negotiated)) {
      return MakeError(ErrorCode::kInternal, "aravis {}: payload {} bytes is smaller than {} ({} bytes)",
                       info_.id, payload_, negotiated.ToString(), FrameBytes(negotiated));
    }
    format_ = negotiated;
    return OkStatus();
  }

  void Emit(CameraEventType type, std::string message, MonotonicTime when = NowMonotonic()) {
    CameraEvent event{type, std::move(message), when};
    Log().warn("{}: {}", info_.id, event.message);
    sink_->OnEvent(event);
  }

  // Aravis 0.8 writes a buffer's frame id and timestamps only when the frame's leader
  // packet arrives; zeroed here, a buffer whose next frame loses its leader comes back with
  // id 0 (BufferAccounting discards it as no-leader) instead of the id and times of the
  // frame it held before (seen under packet loss: a 16-buffers-old id between two frames).
  void Requeue(ArvBuffer* buffer) {
    arv_buffer_set_frame_id(buffer, 0);
    arv_buffer_set_timestamp(buffer, 0);
    arv_buffer_set_system_timestamp(buffer, 0);
    arv_stream_push_buffer(stream_, buffer);
  }

  void GrabLoop() {
    const Duration stall_after = Milliseconds(options_.stall_timeout_ms);
    const std::size_t frame_bytes = FrameBytes(format_);
    MonotonicTime last_frame = NowMonotonic();
    bool stalled = false;
    while (!stop_.load()) {
      if (control_lost_.load() && !disconnect_reported_) {
        disconnect_reported_ = true;
        // The event carries when Aravis gave up, not when this thread noticed.
        Emit(CameraEventType::kDisconnected,
             fmt::format("control of camera lost (no heartbeat answer); {} frames delivered",
                         accounting_.delivered()),
             MonotonicTime::FromNs(control_lost_at_ns_.load()));
      }
      ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream_, 100000);  // 100 ms
      if (buffer == nullptr) {
        if (!stalled && !disconnect_reported_ && NowMonotonic() - last_frame > stall_after) {
          stalled = true;
          Emit(CameraEventType::kStalled,
               fmt::format("no frame for {}", FormatDuration(NowMonotonic() - last_frame)));
        }
        continue;
      }
      const auto now = backends::SampleClockPair();
      const ArvBufferStatus status = arv_buffer_get_status(buffer);
      const std::uint64_t frame_id = arv_buffer_get_frame_id(buffer);
      auto outcome = accounting_.Account(status, frame_id,
                                         arv_buffer_get_timestamp(buffer),
                                         arv_buffer_get_system_timestamp(buffer), now);
      if (outcome.disposition == BufferDisposition::kDiscard) {
        Requeue(buffer);
        continue;
      }
      Frame frame;
      frame.metadata = outcome.metadata;
      frame.format = format_;
      size_t size = 0;
      const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(buffer, &size));
      const std::size_t copy = std::min(size, frame_bytes);
      frame.data.assign(data, data + copy);
      if (copy < frame_bytes) {
        // Never hand out a short image as if it were whole.
        frame.data.resize(frame_bytes, 0);
        if ((frame.metadata.flags & kFrameDamaged) == 0) {
          frame.metadata.flags |= kFrameDamaged;
          damaged_.fetch_add(1);
        }
      }
      Requeue(buffer);
      if (outcome.discontinuity) {
        Emit(CameraEventType::kError,
             fmt::format("frame id {} is out of order (stale or corrupt id, or the camera "
                         "restarted counting); frame flagged damaged",
                         frame_id));
      }
      if (stalled) {
        stalled = false;
        Emit(CameraEventType::kRecovered, "frames arriving again");
      }
      last_frame = MonotonicTime::FromNs(now.monotonic_ns);
      delivered_.store(accounting_.delivered());
      damaged_.fetch_add(outcome.disposition == BufferDisposition::kDamaged ? 1 : 0);
      dropped_.store(accounting_.dropped());
      sink_->OnFrame(std::move(frame));
    }
  }

  DeviceInfo info_;
  AravisOptions options_;
  State state_ = State::kClosed;
  Format format_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  gulong control_lost_handler_ = 0;
  std::size_t payload_ = 0;
  bool extended_ids_ = false;
  FrameSink* sink_ = nullptr;
  std::thread grab_thread_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> control_lost_{false};
  std::atomic<std::int64_t> control_lost_at_ns_{0};
  bool disconnect_reported_ = false;  // grab thread only
  BufferAccounting accounting_{false};  // grab thread while streaming
  std::atomic<std::uint64_t> delivered_{0};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> damaged_{0};
};

DeviceInfo InfoAt(unsigned index) {
  DeviceInfo info;
  info.backend = "aravis";
  info.id = OrEmpty(arv_get_device_id(index));
  info.model = OrEmpty(arv_get_device_model(index));
  info.vendor = OrEmpty(arv_get_device_vendor(index));
  info.serial = OrEmpty(arv_get_device_serial_nbr(index));
  return info;
}

class AravisBackend final : public CameraBackend {
 public:
  std::string name() const override { return "aravis"; }

  Result<std::vector<DeviceInfo>> Enumerate(const DeviceOptions& options) override {
    bool probe_formats = true;
    for (const auto& [key, value] : options) {
      if (key == "probe_formats") {
        probe_formats = value != "off" && value != "false" && value != "0";
      } else {
        return MakeError(ErrorCode::kInvalidArgument,
                         "aravis enumerate: unknown option '{}' (known: probe_formats)", key);
      }
    }
    std::vector<DeviceInfo> devices;
    {
      std::lock_guard lock(AravisListMutex());
      arv_update_device_list();
      const unsigned n = arv_get_n_devices();
      for (unsigned i = 0; i < n; ++i) devices.push_back(InfoAt(i));
    }
    if (probe_formats) {
      // Best effort: a camera another process controls can still be listed.
      for (auto& info : devices) {
        GError* error = nullptr;
        ArvCamera* camera = arv_camera_new(info.id.c_str(), &error);
        if (camera == nullptr) {
          Log().debug("{}: formats not read: {}", info.id,
                      TakeGError(error, ErrorCode::kUnavailable, "open").message);
          continue;
        }
        info.formats = ReadFormats(camera);
        g_object_unref(camera);
      }
    }
    return devices;
  }

  Result<std::unique_ptr<Camera>> Create(const std::string& device_id,
                                         const DeviceOptions& options) override {
    SWIMCAP_ASSIGN_OR_RETURN(AravisOptions parsed, ParseAravisOptions(options));
    std::optional<DeviceInfo> found;
    {
      std::lock_guard lock(AravisListMutex());
      auto find = [&] {
        const unsigned n = arv_get_n_devices();
        for (unsigned i = 0; i < n; ++i) {
          DeviceInfo info = InfoAt(i);
          if (info.id == device_id || (!info.serial.empty() && info.serial == device_id)) {
            found = std::move(info);
            return;
          }
        }
      };
      // The list from the last discovery first: a discovery round costs about a second.
      // A stale entry only means Open() reports the camera unreachable.
      find();
      if (!found) {
        arv_update_device_list();
        find();
      }
      const unsigned n = arv_get_n_devices();
      std::string known;
      if (!found) {
        for (unsigned i = 0; i < n; ++i) {
          if (!known.empty()) known += ", ";
          known += OrEmpty(arv_get_device_id(i));
        }
        return MakeError(ErrorCode::kNotFound, "aravis: no camera '{}' (found: {})", device_id,
                         known.empty() ? "none" : known);
      }
    }
    return std::unique_ptr<Camera>(new AravisCamera(std::move(*found), parsed));
  }
};

}  // namespace

}  // namespace swimcap::capture::aravis

namespace swimcap::capture::aravis {
SWIMCAP_REGISTER_CAMERA_BACKEND("aravis", AravisBackend)
}  // namespace swimcap::capture::aravis
