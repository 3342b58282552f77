// Pure pieces of the v4l2 backend, testable without a kernel device: fourcc and field
// mapping, format selection from what the driver enumerates, field (de)interleaving,
// buffer timestamp interpretation and per-buffer accounting. Internal to
// capture/backends/v4l2/.
#pragma once

#include <linux/videodev2.h>

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "capture/backends/support/host_clock.h"
#include "capture/backends/support/sequence_tracker.h"
#include "capture/camera.h"
#include "common/result.h"

namespace swimcap::capture::v4l2 {

/// "YUYV", "MJPG"; non-printable bytes as '?'.
std::string FourccToString(std::uint32_t fourcc);
Result<PixelFormat> FromV4l2Fourcc(std::uint32_t fourcc);
Result<std::uint32_t> ToV4l2Fourcc(PixelFormat format);

/// Temporal field order of a V4L2 field layout. V4L2_FIELD_INTERLACED leaves it to the
/// video standard: 525-line (M/NTSC) sends the bottom field first, all others the top.
FieldOrder FieldOrderFromV4l2(std::uint32_t field, v4l2_std_id standard);
const char* V4l2FieldName(std::uint32_t field);

/// How a driver lays the two fields of a frame out in memory.
enum class FieldLayout {
  kProgressive,   ///< one progressive image (or interlaced content we cannot tell)
  kInterleaved,   ///< both fields, line by line (INTERLACED, INTERLACED_TB/BT)
  kSequential,    ///< both fields, one after the other (SEQ_TB/SEQ_BT): we interleave
  kAlternate,     ///< one field per buffer (ALTERNATE): we weave pairs into frames
  kSingleField,   ///< only the top or only the bottom field (TOP/BOTTOM)
};
FieldLayout FieldLayoutFromV4l2(std::uint32_t field);

/// One (fourcc, size, interval) the driver offers, from ENUM_FMT/FRAMESIZES/FRAMEINTERVALS.
struct Candidate {
  std::uint32_t fourcc = 0;
  int width = 0;
  int height = 0;
  /// Frame interval as a rational in seconds (V4L2 timeperframe): 1/25 for 25 fps.
  std::uint32_t interval_num = 0;
  std::uint32_t interval_den = 0;
};

/// Picks the candidate for a request: the pixel format must be offered (error lists what
/// is); then the exact size or, with width/height 0, the largest; then the interval nearest
/// the requested rate. Rate 0/x means "highest".
Result<Candidate> SelectCandidate(const std::vector<Candidate>& offered, const Format& requested);

/// SEQ_TB/SEQ_BT -> interleaved lines. `first_is_top`: SEQ_TB stores the top field first.
void InterleaveSequentialFields(std::span<const std::uint8_t> sequential, int bytes_per_line,
                                int height, bool first_is_top, std::span<std::uint8_t> out);
/// Weaves a top and a bottom field (each height/2 lines) into one frame.
void WeaveFields(std::span<const std::uint8_t> top, std::span<const std::uint8_t> bottom,
                 int bytes_per_line, int field_height, std::span<std::uint8_t> out);

/// Host time of a dequeued buffer (DESIGN.md: the kernel's stamp where it gives one).
struct BufferTime {
  MonotonicTime host_time;
  bool from_kernel = false;       ///< -> kFrameHostTimeKernel
  bool start_of_exposure = false; ///< V4L2_BUF_FLAG_TSTAMP_SRC_SOE, else end of frame
};
/// flags: v4l2_buffer.flags; seconds/microseconds: v4l2_buffer.timestamp; now: sampled at
/// dequeue. MONOTONIC stamps are used as they are; UNKNOWN (pre-3.10 drivers stamp with
/// gettimeofday) is taken as CLOCK_REALTIME and converted; COPY (an output buffer's stamp
/// copied through) and zero stamps are not capture times: the dequeue time is used.
BufferTime ResolveBufferTime(std::uint32_t flags, std::int64_t seconds, std::int64_t microseconds,
                             const backends::ClockPair& now);

/// V4L2_FIELD_ALTERNATE: one field per buffer, both fields of a frame with the same
/// `sequence` (V4L2 counts frames, not fields). Pairs them into woven frames; the frame
/// is timed, numbered and flagged by its first field in temporal order. A field whose
/// partner never came gives an incomplete frame (the other field's lines zero).
class FieldPairer {
 public:
  struct Field {
    std::uint32_t field = V4L2_FIELD_TOP;  ///< V4L2_FIELD_TOP or V4L2_FIELD_BOTTOM
    std::uint32_t sequence = 0;
    std::uint32_t flags = 0;               ///< v4l2_buffer.flags
    std::uint32_t bytesused = 0;
    BufferTime time;
    std::vector<std::uint8_t> data;        ///< field_height lines of bytes_per_line
  };
  struct Woven {
    Field first;                     ///< the field that numbers and times the frame (data moved out)
    std::vector<std::uint8_t> data;  ///< 2 * field_height lines
    bool complete = false;           ///< both fields present
    bool second_damaged = false;     ///< the second field has V4L2_BUF_FLAG_ERROR or is short
  };
  FieldPairer(int bytes_per_line, int field_height, bool top_first)
      : bytes_per_line_(bytes_per_line), field_height_(field_height), top_first_(top_first) {}
  void Push(Field field, std::vector<Woven>* out);
  void Flush(std::vector<Woven>* out);

 private:
  Woven Weave(Field first, const Field* second) const;
  int bytes_per_line_;
  int field_height_;
  bool top_first_;
  std::optional<Field> pending_;
};

/// Per-stream accounting of dequeued buffers: sequence gaps (32-bit, wrap-safe) as drops,
/// V4L2_BUF_FLAG_ERROR and short payloads as damage.
class BufferAccounting {
 public:
  BufferAccounting() : tracker_(std::uint64_t{1} << 32, 0) {}
  struct Outcome {
    FrameMetadata metadata;
    bool damaged = false;
    std::string damage;  ///< why (for the log)
  };
  /// expected_bytes: FrameBytes of the format, 0 for compressed formats (any size but 0).
  Outcome Account(std::uint32_t sequence, std::uint32_t flags, std::uint32_t bytesused,
                  std::size_t expected_bytes, const BufferTime& time, FieldOrder order);
  std::uint64_t delivered() const { return delivered_; }
  std::uint64_t damaged() const { return damaged_; }
  std::uint64_t dropped() const { return tracker_.total_dropped(); }

 private:
  backends::SequenceTracker tracker_;
  std::uint64_t delivered_ = 0;
  std::uint64_t damaged_ = 0;
};

/// DeviceOptions keys of the v4l2 backend (docs/backends.md "v4l2").
struct V4l2Options {
  int buffers = 8;                        ///< "buffers": mmap buffers (REQBUFS count)
  std::optional<int> input;               ///< "input": VIDIOC_S_INPUT index (capture cards)
  std::optional<v4l2_std_id> standard;    ///< "standard": pal | ntsc | secam (VIDIOC_S_STD)
  int stall_timeout_ms = 2000;            ///< "stall_timeout_ms": no frame -> kStalled
};
Result<V4l2Options> ParseV4l2Options(const DeviceOptions& options);

}  // namespace swimcap::capture::v4l2
