#include "capture/backends/v4l2/v4l2_support.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

#include <fmt/format.h>

namespace swimcap::capture::v4l2 {

namespace {

struct FourccEntry {
  std::uint32_t fourcc;
  PixelFormat format;
};
// First entry per PixelFormat is the one we ask drivers for.
constexpr FourccEntry kFourccs[] = {
    {V4L2_PIX_FMT_GREY, PixelFormat::kMono8},     {V4L2_PIX_FMT_RGB24, PixelFormat::kRgb24},
    {V4L2_PIX_FMT_BGR24, PixelFormat::kBgr24},    {V4L2_PIX_FMT_YUV420, PixelFormat::kYuv420p},
    {V4L2_PIX_FMT_YUYV, PixelFormat::kYuyv422},   {V4L2_PIX_FMT_UYVY, PixelFormat::kUyvy422},
    {V4L2_PIX_FMT_MJPEG, PixelFormat::kMjpeg},    {V4L2_PIX_FMT_JPEG, PixelFormat::kMjpeg},
    {V4L2_PIX_FMT_DV, PixelFormat::kDv},
};

Result<long> ParseInt(const std::string& key, const std::string& value, long min, long max) {
  long v = 0;
  const char* end = value.data() + value.size();
  auto [ptr, ec] = std::from_chars(value.data(), end, v);
  if (value.empty() || ec != std::errc() || ptr != end) {
    return MakeError(ErrorCode::kInvalidArgument, "v4l2 option '{}': '{}' is not an integer", key, value);
  }
  if (v < min || v > max) {
    return MakeError(ErrorCode::kInvalidArgument, "v4l2 option '{}': {} is outside [{}, {}]", key, v, min, max);
  }
  return v;
}

double IntervalSeconds(const Candidate& c) {
  return c.interval_den == 0 ? 0.0 : static_cast<double>(c.interval_num) / c.interval_den;
}

}  // namespace

std::string FourccToString(std::uint32_t fourcc) {
  std::string s(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xFF);
    if (c >= 0x20 && c < 0x7F) s[static_cast<std::size_t>(i)] = c;
  }
  return s;
}

Result<PixelFormat> FromV4l2Fourcc(std::uint32_t fourcc) {
  for (const auto& e : kFourccs) {
    if (e.fourcc == fourcc) return e.format;
  }
  return MakeError(ErrorCode::kUnsupported, "v4l2: pixel format {} is not supported",
                   FourccToString(fourcc));
}

Result<std::uint32_t> ToV4l2Fourcc(PixelFormat format) {
  for (const auto& e : kFourccs) {
    if (e.format == format) return e.fourcc;
  }
  return MakeError(ErrorCode::kUnsupported, "v4l2: no fourcc for {}", PixelFormatName(format));
}

const char* V4l2FieldName(std::uint32_t field) {
  switch (field) {
    case V4L2_FIELD_ANY: return "any";
    case V4L2_FIELD_NONE: return "none";
    case V4L2_FIELD_TOP: return "top";
    case V4L2_FIELD_BOTTOM: return "bottom";
    case V4L2_FIELD_INTERLACED: return "interlaced";
    case V4L2_FIELD_SEQ_TB: return "seq-tb";
    case V4L2_FIELD_SEQ_BT: return "seq-bt";
    case V4L2_FIELD_ALTERNATE: return "alternate";
    case V4L2_FIELD_INTERLACED_TB: return "interlaced-tb";
    case V4L2_FIELD_INTERLACED_BT: return "interlaced-bt";
    default: return "invalid";
  }
}

FieldOrder FieldOrderFromV4l2(std::uint32_t field, v4l2_std_id standard) {
  switch (field) {
    case V4L2_FIELD_NONE: return FieldOrder::kProgressive;
    case V4L2_FIELD_INTERLACED_TB:
    case V4L2_FIELD_SEQ_TB: return FieldOrder::kTopFirst;
    case V4L2_FIELD_INTERLACED_BT:
    case V4L2_FIELD_SEQ_BT: return FieldOrder::kBottomFirst;
    case V4L2_FIELD_INTERLACED:
    case V4L2_FIELD_ALTERNATE:
      if (standard == 0) return FieldOrder::kUnknown;
      return (standard & V4L2_STD_525_60) != 0 && (standard & V4L2_STD_625_50) == 0
                 ? FieldOrder::kBottomFirst
                 : (standard & V4L2_STD_625_50) != 0 && (standard & V4L2_STD_525_60) == 0
                       ? FieldOrder::kTopFirst
                       : FieldOrder::kUnknown;
    case V4L2_FIELD_TOP:
    case V4L2_FIELD_BOTTOM: return FieldOrder::kProgressive;  // a single field is one image
    default: return FieldOrder::kUnknown;
  }
}

FieldLayout FieldLayoutFromV4l2(std::uint32_t field) {
  switch (field) {
    case V4L2_FIELD_INTERLACED:
    case V4L2_FIELD_INTERLACED_TB:
    case V4L2_FIELD_INTERLACED_BT: return FieldLayout::kInterleaved;
    case V4L2_FIELD_SEQ_TB:
    case V4L2_FIELD_SEQ_BT: return FieldLayout::kSequential;
    case V4L2_FIELD_ALTERNATE: return FieldLayout::kAlternate;
    case V4L2_FIELD_TOP:
    case V4L2_FIELD_BOTTOM: return FieldLayout::kSingleField;
    default: return FieldLayout::kProgressive;
  }
}

Result<Candidate> SelectCandidate(const std::vector<Candidate>& offered, const Format& requested) {
  SWIMCAP_RETURN_IF_ERROR(ToV4l2Fourcc(requested.pixel_format));
  std::vector<Candidate> same_format;
  for (const auto& c : offered) {
    auto pf = FromV4l2Fourcc(c.fourcc);
    if (pf && *pf == requested.pixel_format) same_format.push_back(c);
  }
  if (same_format.empty()) {
    std::string list;
    for (const auto& c : offered) {
      const std::string name = FourccToString(c.fourcc);
      if (list.find(name) != std::string::npos) continue;
      if (!list.empty()) list += ", ";
      list += name;
    }
    return MakeError(ErrorCode::kUnsupported, "v4l2: device does not offer {} (offers: {})",
                     PixelFormatName(requested.pixel_format), list.empty() ? "nothing" : list);
  }
  std::vector<Candidate> sized;
  if (requested.width > 0 && requested.height > 0) {
    for (const auto& c : same_format) {
      if (c.width == requested.width && c.height == requested.height) sized.push_back(c);
    }
    if (sized.empty()) {
      std::string list;
      for (const auto& c : same_format) {
        const std::string s = fmt::format("{}x{}", c.width, c.height);
        if (list.find(s) != std::string::npos) continue;
        if (!list.empty()) list += ", ";
        list += s;
      }
      return MakeError(ErrorCode::kUnsupported, "v4l2: {} is not offered at {}x{} (sizes: {})",
                       PixelFormatName(requested.pixel_format), requested.width, requested.height, list);
    }
  } else {
    long best = -1;
    for (const auto& c : same_format) best = std::max(best, static_cast<long>(c.width) * c.height);
    for (const auto& c : same_format) {
      if (static_cast<long>(c.width) * c.height == best) sized.push_back(c);
    }
  }
  // Interval nearest the request; no rate asked (0) -> the shortest interval.
  const double want = requested.rate_num > 0 && requested.rate_den > 0
                          ? static_cast<double>(requested.rate_den) / requested.rate_num
                          : 0.0;
  const Candidate* best = &sized.front();
  double best_error = std::numeric_limits<double>::infinity();
  for (const auto& c : sized) {
    const double error = std::fabs(IntervalSeconds(c) - want);
    if (error < best_error) {
      best_error = error;
      best = &c;
    }
  }
  return *best;
}

void InterleaveSequentialFields(std::span<const std::uint8_t> sequential, int bytes_per_line,
                                int height, bool first_is_top, std::span<std::uint8_t> out) {
  const auto bpl = static_cast<std::size_t>(bytes_per_line);
  const int field_lines = height / 2;
  for (int line = 0; line < height; ++line) {
    const bool is_top = line % 2 == 0;
    const int field_line = line / 2;
    const bool in_first = is_top == first_is_top;
    const std::size_t src = (static_cast<std::size_t>(in_first ? 0 : field_lines) + static_cast<std::size_t>(field_line)) * bpl;
    std::memcpy(out.data() + static_cast<std::size_t>(line) * bpl, sequential.data() + src, bpl);
  }
}

void WeaveFields(std::span<const std::uint8_t> top, std::span<const std::uint8_t> bottom,
                 int bytes_per_line, int field_height, std::span<std::uint8_t> out) {
  const auto bpl = static_cast<std::size_t>(bytes_per_line);
  for (int r = 0; r < field_height; ++r) {
    const auto row = static_cast<std::size_t>(r);
    std::memcpy(out.data() + (2 * row) * bpl, top.data() + row * bpl, bpl);
    std::memcpy(out.data() + (2 * row + 1) * bpl, bottom.data() + row * bpl, bpl);
  }
}

FieldPairer::Woven FieldPairer::Weave(Field first, const Field* second) const {
  Woven w;
  const std::size_t field_bytes = static_cast<std::size_t>(bytes_per_line_) * static_cast<std::size_t>(field_height_);
  std::vector<std::uint8_t> blank(field_bytes, 0);
  first.data.resize(field_bytes, 0);
  std::vector<std::uint8_t> other = second != nullptr ? second->data : blank;
  other.resize(field_bytes, 0);
  const bool first_is_top = first.field == V4L2_FIELD_TOP;
  w.data.assign(2 * field_bytes, 0);
  WeaveFields(first_is_top ? first.data : other, first_is_top ? other : first.data, bytes_per_line_,
              field_height_, w.data);
  w.complete = second != nullptr;
  w.second_damaged = second != nullptr &&
                     ((second->flags & V4L2_BUF_FLAG_ERROR) != 0 || second->bytesused < field_bytes);
  first.data.clear();
  w.first = std::move(first);
  return w;
}

void FieldPairer::Push(Field field, std::vector<Woven>* out) {
  const bool is_first = (field.field == V4L2_FIELD_TOP) == top_first_;
  if (is_first) {
    if (pending_) out->push_back(Weave(std::move(*pending_), nullptr));
    pending_ = std::move(field);
    return;
  }
  if (pending_ && pending_->sequence == field.sequence) {
    out->push_back(Weave(std::move(*pending_), &field));
    pending_.reset();
    return;
  }
  // A second field whose first never came: it alone numbers an incomplete frame.
  if (pending_) out->push_back(Weave(std::move(*pending_), nullptr));
  pending_.reset();
  out->push_back(Weave(std::move(field), nullptr));
}

void FieldPairer::Flush(std::vector<Woven>* out) {
  if (pending_) out->push_back(Weave(std::move(*pending_), nullptr));
  pending_.reset();
}

BufferTime ResolveBufferTime(std::uint32_t flags, std::int64_t seconds, std::int64_t microseconds,
                             const backends::ClockPair& now) {
  BufferTime t;
  t.start_of_exposure = (flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  const std::int64_t stamp = backends::TimevalToNs(seconds, microseconds);
  const std::uint32_t type = flags & V4L2_BUF_FLAG_TIMESTAMP_MASK;
  if (stamp == 0 || type == V4L2_BUF_FLAG_TIMESTAMP_COPY) {
    t.host_time = MonotonicTime::FromNs(now.monotonic_ns);
    return t;
  }
  t.from_kernel = true;
  t.host_time = type == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC ? MonotonicTime::FromNs(stamp)
                                                          : backends::RealtimeToMonotonic(stamp, now);
  return t;
}

BufferAccounting::Outcome BufferAccounting::Account(std::uint32_t sequence, std::uint32_t flags,
                                                    std::uint32_t bytesused,
                                                    std::size_t expected_bytes,
                                                    const BufferTime& time, FieldOrder order) {
  Outcome out;
  const auto step = tracker_.Next(sequence);
  FrameMetadata& m = out.metadata;
  m.sequence = step.sequence;
  m.dropped_before = step.dropped_before;
  if (step.dropped_before > 0) m.flags |= kFrameDroppedBefore;
  if (step.duplicate || (step.discontinuity && delivered_ > 0)) m.flags |= kFrameDuplicate;
  m.host_time = time.host_time;
  if (time.from_kernel) m.flags |= kFrameHostTimeKernel;
  m.field_order = order;
  if (flags & V4L2_BUF_FLAG_ERROR) {
    out.damaged = true;
    out.damage = "driver flagged the buffer V4L2_BUF_FLAG_ERROR";
  } else if (bytesused == 0) {
    out.damaged = true;
    out.damage = "buffer is empty (bytesused 0)";
  } else if (expected_bytes > 0 && bytesused < expected_bytes) {
    out.damaged = true;
    out.damage = fmt::format("buffer holds {} of {} bytes", bytesused, expected_bytes);
  } else if (step.discontinuity && delivered_ > 0) {
    out.damaged = true;
    out.damage = fmt::format("sequence {} is out of order", sequence);
  }
  if (out.damaged) {
    m.flags |= kFrameDamaged;
    ++damaged_;
  }
  ++delivered_;
  return out;
}

Result<V4l2Options> ParseV4l2Options(const DeviceOptions& options) {
  V4l2Options out;
  for (const auto& [key, value] : options) {
    if (key == "buffers") {
      SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInt(key, value, 2, 64));
      out.buffers = static_cast<int>(v);
    } else if (key == "input") {
      SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInt(key, value, 0, 255));
      out.input = static_cast<int>(v);
    } else if (key == "standard") {
      if (value == "pal") {
        out.standard = V4L2_STD_PAL;
      } else if (value == "ntsc") {
        out.standard = V4L2_STD_NTSC;
      } else if (value == "secam") {
        out.standard = V4L2_STD_SECAM;
      } else {
        return MakeError(ErrorCode::kInvalidArgument,
                         "v4l2 option 'standard': '{}' is not pal, ntsc or secam", value);
      }
    } else if (key == "stall_timeout_ms") {
      SWIMCAP_ASSIGN_OR_RETURN(long v, ParseInt(key, value, 100, 3600000));
      out.stall_timeout_ms = static_cast<int>(v);
    } else {
      return MakeError(ErrorCode::kInvalidArgument,
                       "v4l2: unknown option '{}' (known: buffers, input, standard, stall_timeout_ms)",
                       key);
    }
  }
  return out;
}

}  // namespace swimcap::capture::v4l2
