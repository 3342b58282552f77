// Pure pieces of the aravis backend (no camera needed): option parsing, pixel-format
// mapping, buffer-status accounting and the receive-socket-buffer check. Internal to
// capture/backends/aravis/; the core never includes it.
#pragma once

#include <arv.h>

#include <cstdint>
#include <optional>
#include <string>

#include "capture/backends/support/host_clock.h"
#include "capture/backends/support/sequence_tracker.h"
#include "capture/camera.h"
#include "common/result.h"

namespace swimcap::capture::aravis {

/// DeviceOptions keys of the aravis backend (docs/backends.md "aravis").
struct AravisOptions {
  /// "packet_size": GVSP packet size in bytes; 0 = negotiate with the camera
  /// (arv_camera_gv_auto_packet_size). Loopback and plain 1500-MTU links want 1400-1500.
  int packet_size = 0;
  /// "packet_socket": "auto" uses Aravis' packet (PF_PACKET) socket when the process may
  /// open one and the camera is not on loopback; "off" forces the plain UDP socket.
  enum class PacketSocket { kAuto, kOff } packet_socket = PacketSocket::kAuto;
  /// "socket_buffer_bytes": receive socket buffer (ARV_GV_STREAM_SOCKET_BUFFER_FIXED).
  /// The kernel caps it at net.core.rmem_max; the granted size is checked and logged.
  int socket_buffer_bytes = 4 << 20;
  /// "packet_resend": ask the camera to resend missing packets ("on"/"off").
  bool packet_resend = true;
  /// "buffers": buffers pushed to the stream (the pool the receive thread fills).
  int buffers = 16;
  /// "exposure_us": exposure time in microseconds where the camera has ExposureTime.
  std::optional<double> exposure_us;
  /// "packet_timeout_us" / "frame_retention_us": GVSP stream timeouts (Aravis defaults
  /// 20000 / 100000 when unset).
  std::optional<int> packet_timeout_us;
  std::optional<int> frame_retention_us;
  /// "stall_timeout_ms": no frame for this long while streaming -> kStalled event.
  int stall_timeout_ms = 2000;

  Status Check() const;
};

/// Parses and checks the options; unknown keys are an error that names them.
Result<AravisOptions> ParseAravisOptions(const DeviceOptions& options);

/// swimcap pixel format <-> GenICam PFNC (ArvPixelFormat). Unsupported ones are an error.
Result<ArvPixelFormat> ToArvPixelFormat(PixelFormat format);
Result<PixelFormat> FromArvPixelFormat(ArvPixelFormat format);

/// "success", "missing-packets", ... for logs and counters.
const char* BufferStatusName(ArvBufferStatus status);

/// What one buffer popped from the stream becomes.
enum class BufferDisposition {
  kComplete,  ///< deliver as a good frame
  kDamaged,   ///< deliver, flagged kFrameDamaged (incomplete or inconsistent payload)
  kDiscard,   ///< never a frame (aborted at stop, still filling): not delivered
};
BufferDisposition ClassifyBufferStatus(ArvBufferStatus status);

/// Per-stream accounting: turns (status, frame id, timestamps) into FrameMetadata and
/// counts every outcome, so no loss is silent.
class BufferAccounting {
 public:
  /// GigE Vision 1.x block ids are 16 bits and skip 0; extended ids are 64 bits.
  /// `gige`: the stream is GigE Vision, where frame id 0 is never a real frame's id.
  explicit BufferAccounting(bool extended_ids, bool gige = true)
      : tracker_(extended_ids ? 0 : 65535, extended_ids ? 0 : 1), gige_(gige) {}

  struct Outcome {
    BufferDisposition disposition = BufferDisposition::kComplete;
    FrameMetadata metadata;
    /// Frame id from the past or out of range (stale/corrupt, or the camera restarted
    /// counting): such a frame keeps the previous sequence and is flagged duplicate+damaged.
    bool discontinuity = false;
  };

  /// A GigE buffer with frame id 0 never got its leader packet: Aravis 0.8 sets a buffer's
  /// frame id and both timestamps only from the leader (arvgvstream.c
  /// _process_data_leader), so such a buffer carries no identity or time of its own (the
  /// grab loop zeroes them before it re-queues a buffer, or it would carry the values of
  /// the frame the buffer held before). It is discarded and counted (`no-leader`); the
  /// next frame's id gap counts it as a frame the device lost (dropped_before), so it has
  /// exactly one frames.csv line, never a second line under its neighbour's sequence.
  /// device_timestamp_ns: arv_buffer_get_timestamp (0 = camera has none).
  /// system_timestamp_ns: arv_buffer_get_system_timestamp, CLOCK_REALTIME (Aravis 0.8
  /// stamps it with g_get_real_time() when the leader arrives); `now` converts it.
  Outcome Account(ArvBufferStatus status, std::uint64_t frame_id,
                  std::uint64_t device_timestamp_ns, std::uint64_t system_timestamp_ns,
                  const backends::ClockPair& now);

  std::uint64_t count(ArvBufferStatus status) const;
  std::uint64_t delivered() const { return delivered_; }
  std::uint64_t damaged() const { return damaged_; }
  std::uint64_t dropped() const { return tracker_.total_dropped(); }
  std::uint64_t discarded() const { return discarded_; }
  /// GigE buffers that came back without a leader (frame id 0), among discarded().
  std::uint64_t no_leader() const { return no_leader_; }
  /// "success=98 missing-packets=2 ..." (non-zero counters only).
  std::string Summary() const;

 private:
  backends::SequenceTracker tracker_;
  std::uint64_t by_status_[10] = {};
  std::uint64_t delivered_ = 0;
  std::uint64_t damaged_ = 0;
  std::uint64_t discarded_ = 0;
  std::uint64_t no_leader_ = 0;
  std::uint64_t tracker_last_sequence_ = 0;
  bool gige_ = true;
};

/// Result of sizing a UDP receive buffer the way Aravis does (SO_RCVBUF, no FORCE).
struct SocketBufferCheck {
  int requested = 0;
  int granted = 0;     ///< usable bytes: getsockopt(SO_RCVBUF) / 2 (Linux doubles it)
  long rmem_max = -1;  ///< /proc/sys/net/core/rmem_max, -1 if unreadable
  /// Set when granted < requested: what to do about it, naming the sysctl.
  std::optional<std::string> warning;
};

/// Pure: the verdict for a request given what the kernel reported.
SocketBufferCheck JudgeSocketBuffer(int requested, int reported_by_getsockopt, long rmem_max);
/// Opens a throwaway UDP socket, asks for `requested`, reads back what was granted.
Result<SocketBufferCheck> ProbeSocketBuffer(int requested);

}  // namespace swimcap::capture::aravis
