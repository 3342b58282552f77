// The camera interface every backend implements, and the backend registry.
//
// Lifecycle (explicit state machine, every call checks it):
//   Closed --Open(format)--> Opened --Start(sink)--> Streaming --Stop()--> Opened --Close()--> Closed
// A backend owns one grab thread per camera while Streaming. The grab thread calls the
// FrameSink; a sink must never block it (the recorder's sink only enqueues into a bounded
// queue and counts what it drops).
//
// Backends register themselves by name (STYLE.md habit 5) with
// SWIMCAP_REGISTER_CAMERA_BACKEND; the core never includes a backend header.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::capture {

enum class PixelFormat : std::uint8_t {
  kMono8,
  kRgb24,
  kBgr24,
  kYuv420p,  ///< planar 4:2:0 (the sim's raw output, FFV1 input)
  kYuyv422,  ///< packed 4:2:2 (V4L2 YUYV)
  kUyvy422,  ///< packed 4:2:2 (V4L2 UYVY, many capture cards)
  kMjpeg,    ///< compressed, passed through untouched (USB webcams)
  kDv,       ///< DV DIF frames, passed through untouched (FireWire converters)
};
const char* PixelFormatName(PixelFormat format);
Result<PixelFormat> ParsePixelFormat(const std::string& name);

enum class FieldOrder : std::uint8_t {
  kProgressive,
  kTopFirst,     ///< top field captured first
  kBottomFirst,  ///< bottom field captured first (PAL DV)
  kUnknown,
};
const char* FieldOrderName(FieldOrder order);
/// Accepts the names FieldOrderName gives, and "tff"/"bff".
Result<FieldOrder> ParseFieldOrder(const std::string& name);

/// MJPEG and DV payloads have a variable size and are passed through untouched.
bool IsCompressed(PixelFormat format);

struct Format {
  PixelFormat pixel_format = PixelFormat::kMono8;
  int width = 0;
  int height = 0;
  int rate_num = 25;  ///< frames per second as a rational: rate_num / rate_den
  int rate_den = 1;
  FieldOrder field_order = FieldOrder::kProgressive;

  Duration FramePeriod() const;
  /// Positive size and rate; even width for packed 4:2:2.
  Status Check() const;
  std::string ToString() const;  ///< "yuv420p 720x576 25/1 fps bottom-first"
  bool operator==(const Format&) const = default;
};

/// Payload bytes of one uncompressed frame (tightly packed planes, chroma rounded up);
/// 0 for compressed formats (MJPEG, DV) and for a non-positive size.
std::size_t FrameBytes(const Format& format);

struct DeviceInfo {
  std::string backend;  ///< registry name: "sim", "aravis", "v4l2", "dv1394"
  std::string id;       ///< stable id within the backend (serial, by-id path, GUID)
  std::string model;
  std::string vendor;
  std::string serial;
  std::vector<Format> formats;  ///< formats the device offers (may be a representative set)
};

/// Per-frame flags (bit set). A frame says where it came from (STYLE.md habit 2).
enum FrameFlag : std::uint32_t {
  kFrameDroppedBefore = 1u << 0,  ///< frames are missing before this one (see dropped_before)
  kFrameDamaged = 1u << 1,        ///< incomplete or corrupt (missing packets, DV errors)
  kFrameDuplicate = 1u << 2,      ///< same device sequence seen again
  kFrameHostTimeKernel = 1u << 3, ///< host_time is the kernel's buffer timestamp
};

struct FrameMetadata {
  /// Device sequence number normalized to 64 bits (wrap-safe), 0 for the first frame.
  std::uint64_t sequence = 0;
  /// The camera's own clock, if it has one (GigE timestamp, sim clock); else invalid.
  DeviceTime device_time;
  /// CLOCK_MONOTONIC of this host: kernel buffer timestamp where the driver gives one
  /// (flag kFrameHostTimeKernel), else the earliest point user space saw the frame.
  MonotonicTime host_time;
  std::uint32_t flags = 0;
  /// Frames missing between the previous delivered frame and this one (device gaps).
  std::uint32_t dropped_before = 0;
  FieldOrder field_order = FieldOrder::kProgressive;
};

struct Frame {
  FrameMetadata metadata;
  Format format;
  std::vector<std::uint8_t> data;  ///< payload exactly as the format says
};

enum class CameraEventType : std::uint8_t { kDisconnected, kError, kStalled, kRecovered };
struct CameraEvent {
  CameraEventType type;
  std::string message;
  MonotonicTime when;
};

/// Receives frames and events on the camera's grab thread. Must not block.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void OnFrame(Frame&& frame) = 0;
  virtual void OnEvent(const CameraEvent& event) = 0;
};

struct CameraStats {
  std::uint64_t frames_delivered = 0;
  std::uint64_t frames_dropped_device = 0;  ///< gaps in the device sequence
  std::uint64_t frames_damaged = 0;
};

/// Backend- and device-specific settings from the node config's camera table, e.g.
/// {"packet_size": "1400"}. Backends reject keys they do not know, naming them.
using DeviceOptions = std::map<std::string, std::string>;

class Camera {
 public:
  virtual ~Camera() = default;
  virtual const DeviceInfo& info() const = 0;
  virtual Status Open(const Format& format) = 0;
  virtual Status Start(FrameSink* sink) = 0;
  virtual Status Stop() = 0;
  virtual void Close() = 0;
  virtual CameraStats stats() const = 0;
  /// The format actually negotiated by Open() (may differ in rate or field order).
  virtual Format format() const = 0;
};

class CameraBackend {
 public:
  virtual ~CameraBackend() = default;
  virtual std::string name() const = 0;
  /// Devices present now. An empty list is not an error.
  virtual Result<std::vector<DeviceInfo>> Enumerate(const DeviceOptions& options) = 0;
  virtual Result<std::unique_ptr<Camera>> Create(const std::string& device_id,
                                                 const DeviceOptions& options) = 0;
};

/// Process-wide registry of backends (filled by static registration).
class BackendRegistry {
 public:
  using Factory = std::function<std::unique_ptr<CameraBackend>()>;
  static BackendRegistry& Instance();
  void Register(const std::string& name, Factory factory);
  std::vector<std::string> Names() const;
  Result<std::unique_ptr<CameraBackend>> Create(const std::string& name) const;

 private:
  std::map<std::string, Factory> factories_;
};

}  // namespace swimcap::capture

/// In a backend's .cpp: SWIMCAP_REGISTER_CAMERA_BACKEND("sim", SimBackend);
/// Backend libraries are linked whole-archive so the registrar is never dropped.
#define SWIMCAP_REGISTER_CAMERA_BACKEND(name, Class)                                        \
  namespace {                                                                                \
  const bool swimcap_backend_registered_##Class = [] {                                       \
    ::swimcap::capture::BackendRegistry::Instance().Register(                                \
        name, [] { return std::unique_ptr<::swimcap::capture::CameraBackend>(new Class()); }); \
    return true;                                                                             \
  }();                                                                                       \
  }
