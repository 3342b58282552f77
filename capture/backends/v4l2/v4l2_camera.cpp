// v4l2 backend: capture cards and USB webcams through the kernel API directly
// (QUERYCAP, ENUM_FMT/FRAMESIZES/FRAMEINTERVALS, S_FMT/G_FMT, S_PARM, REQBUFS + mmap,
// QBUF/DQBUF with poll, STREAMON/OFF). One grab thread per camera; the kernel's buffer
// timestamp is the host time where the driver gives a usable one.
#include <fcntl.h>
#include <glob.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <optional>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <thread>

#include <fmt/format.h>

#include "capture/backends/support/backend_log.h"
#include "capture/backends/v4l2/v4l2_support.h"
#include "capture/camera.h"

namespace swimcap::capture::v4l2 {

namespace {

spdlog::logger& Log() {
  static const auto logger = backends::MakeBackendLogger("capture.v4l2");
  return *logger;
}

int Xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

Error Errno(ErrorCode code, const std::string& what) {
  const int e = errno;
  if (e == ENODEV || e == ENXIO) code = ErrorCode::kUnavailable;
  return Error{code, fmt::format("v4l2: {}: {}", what, std::strerror(e))};
}

/// Everything the driver offers for capture, as (fourcc, size, interval) candidates.
std::vector<Candidate> EnumerateCandidates(int fd) {
  std::vector<Candidate> out;
  for (std::uint32_t i = 0;; ++i) {
    v4l2_fmtdesc desc{};
    desc.index = i;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd, VIDIOC_ENUM_FMT, &desc) < 0) break;
    std::vector<std::pair<int, int>> sizes;
    for (std::uint32_t j = 0;; ++j) {
      v4l2_frmsizeenum fs{};
      fs.index = j;
      fs.pixel_format = desc.pixelformat;
      if (Xioctl(fd, VIDIOC_ENUM_FRAMESIZES, &fs) < 0) break;
      if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        sizes.emplace_back(static_cast<int>(fs.discrete.width), static_cast<int>(fs.discrete.height));
      } else {
        // Stepwise/continuous: offer the largest and the common broadcast sizes inside.
        sizes.emplace_back(static_cast<int>(fs.stepwise.max_width), static_cast<int>(fs.stepwise.max_height));
        for (auto [w, h] : {std::pair{720, 576}, std::pair{720, 480}, std::pair{640, 480}}) {
          if (static_cast<std::uint32_t>(w) <= fs.stepwise.max_width &&
              static_cast<std::uint32_t>(h) <= fs.stepwise.max_height &&
              static_cast<std::uint32_t>(w) >= fs.stepwise.min_width &&
              static_cast<std::uint32_t>(h) >= fs.stepwise.min_height) {
            sizes.emplace_back(w, h);
          }
        }
        break;
      }
    }
    if (sizes.empty()) {
      // Analog capture cards often do not enumerate sizes: take what G_FMT says.
      v4l2_format f{};
      f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (Xioctl(fd, VIDIOC_G_FMT, &f) == 0) {
        sizes.emplace_back(static_cast<int>(f.fmt.pix.width), static_cast<int>(f.fmt.pix.height));
      }
    }
    for (auto [w, h] : sizes) {
      bool any_interval = false;
      for (std::uint32_t k = 0;; ++k) {
        v4l2_frmivalenum fi{};
        fi.index = k;
        fi.pixel_format = desc.pixelformat;
        fi.width = static_cast<std::uint32_t>(w);
        fi.height = static_cast<std::uint32_t>(h);
        if (Xioctl(fd, VIDIOC_ENUM_FRAMEINTERVALS, &fi) < 0) break;
        Candidate c{desc.pixelformat, w, h, 0, 0};
        if (fi.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
          c.interval_num = fi.discrete.numerator;
          c.interval_den = fi.discrete.denominator;
        } else {
          c.interval_num = fi.stepwise.min.numerator;
          c.interval_den = fi.stepwise.min.denominator;
        }
        out.push_back(c);
        any_interval = true;
        if (fi.type != V4L2_FRMIVAL_TYPE_DISCRETE) break;
      }
      if (!any_interval) out.push_back(Candidate{desc.pixelformat, w, h, 0, 0});
    }
  }
  return out;
}

std::vector<Format> FormatsFrom(const std::vector<Candidate>& candidates) {
  std::vector<Format> formats;
  for (const auto& c : candidates) {
    auto pf = FromV4l2Fourcc(c.fourcc);
    if (!pf) continue;
    Format f;
    f.pixel_format = *pf;
    f.width = c.width;
    f.height = c.height;
    if (c.interval_num > 0 && c.interval_den > 0) {
      f.rate_num = static_cast<int>(c.interval_den);
      f.rate_den = static_cast<int>(c.interval_num);
    }
    f.field_order = FieldOrder::kUnknown;  // known only once S_FMT has been answered
    formats.push_back(f);
  }
  return formats;
}

/// /dev/v4l/by-id/<name> -> /dev/videoN, so ids survive re-plugging; else the node itself.
std::string StableIdFor(const std::string& node) {
  std::error_code ec;
  const auto target = std::filesystem::canonical(node, ec);
  for (const char* dir : {"/dev/v4l/by-id", "/dev/v4l/by-path"}) {
    if (!std::filesystem::is_directory(dir, ec)) continue;
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
      if (std::filesystem::canonical(entry.path(), ec) == target) return entry.path().string();
    }
  }
  return node;
}

struct MappedBuffer {
  void* start = MAP_FAILED;
  std::size_t length = 0;
};

enum class State { kClosed, kOpened, kStreaming };

class V4l2Camera final : public Camera {
 public:
  V4l2Camera(DeviceInfo info, std::string path, V4l2Options options)
      : info_(std::move(info)), path_(std::move(path)), options_(options) {}
  ~V4l2Camera() override { Close(); }

  const DeviceInfo& info() const override { return info_; }
  Format format() const override { return format_; }
  CameraStats stats() const override {
    return CameraStats{delivered_.load(), dropped_.load(), damaged_.load()};
  }

  Status Open(const Format& requested) override {
    if (state_ != State::kClosed) return MakeError(ErrorCode::kState, "v4l2 {}: already open", path_);
    fd_ = ::open(path_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) return Errno(ErrorCode::kUnavailable, fmt::format("opening {}", path_));
    if (auto st = Configure(requested); !st) {
      ::close(fd_);
      fd_ = -1;
      return st;
    }
    state_ = State::kOpened;
    Log().info("{}: opened {} (v4l2 field {}, {} bytes/line)", path_, format_.ToString(),
               V4l2FieldName(field_), bytes_per_line_);
    return OkStatus();
  }

  Status Start(FrameSink* sink) override {
    if (state_ != State::kOpened) return MakeError(ErrorCode::kState, "v4l2 {}: Start() needs an opened, stopped camera", path_);
    if (sink == nullptr) return MakeError(ErrorCode::kInvalidArgument, "v4l2 {}: Start() without a sink", path_);
    v4l2_requestbuffers req{};
    req.count = static_cast<std::uint32_t>(options_.buffers);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(fd_, VIDIOC_REQBUFS, &req) < 0) return Errno(ErrorCode::kUnsupported, fmt::format("{}: REQBUFS (mmap streaming)", path_));
    if (req.count < 2) return MakeError(ErrorCode::kResourceExhausted, "v4l2 {}: driver granted {} buffers", path_, req.count);
    buffers_.assign(req.count, MappedBuffer{});
    for (std::uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (Xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) { ReleaseBuffers(); return Errno(ErrorCode::kIo, fmt::format("{}: QUERYBUF", path_)); }
      buffers_[i].length = b.length;
      buffers_[i].start = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
      if (buffers_[i].start == MAP_FAILED) { ReleaseBuffers(); return Errno(ErrorCode::kIo, fmt::format("{}: mmap", path_)); }
      if (Xioctl(fd_, VIDIOC_QBUF, &b) < 0) { ReleaseBuffers(); return Errno(ErrorCode::kIo, fmt::format("{}: QBUF", path_)); }
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_STREAMON, &type) < 0) { ReleaseBuffers(); return Errno(ErrorCode::kIo, fmt::format("{}: STREAMON", path_)); }
    accounting_ = BufferAccounting();
    sink_ = sink;
    stop_.store(false);
    state_ = State::kStreaming;
    grab_thread_ = std::thread([this] { GrabLoop(); });
    return OkStatus();
  }

  Status Stop() override {
    if (state_ != State::kStreaming) return MakeError(ErrorCode::kState, "v4l2 {}: Stop() while not streaming", path_);
    stop_.store(true);
    if (grab_thread_.joinable()) grab_thread_.join();
    Status result = OkStatus();
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_STREAMOFF, &type) < 0 && !disconnected_) {
      result = Errno(ErrorCode::kIo, fmt::format("{}: STREAMOFF", path_));
    }
    ReleaseBuffers();
    Log().info("{}: stopped: {} delivered, {} damaged, {} dropped (sequence gaps)", path_,
               accounting_.delivered(), accounting_.damaged(), accounting_.dropped());
    sink_ = nullptr;
    state_ = State::kOpened;
    return result;
  }

  void Close() override {
    if (state_ == State::kStreaming) (void)Stop();
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
    state_ = State::kClosed;
  }

 private:
  Status Configure(const Format& requested) {
    v4l2_capability cap{};
    if (Xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) return Errno(ErrorCode::kUnsupported, fmt::format("{}: QUERYCAP (not a V4L2 device?)", path_));
    const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) return MakeError(ErrorCode::kUnsupported, "v4l2 {}: not a single-planar video capture device", path_);
    if (!(caps & V4L2_CAP_STREAMING)) return MakeError(ErrorCode::kUnsupported, "v4l2 {}: driver has no streaming I/O", path_);
    if (options_.input) {
      int input = *options_.input;
      if (Xioctl(fd_, VIDIOC_S_INPUT, &input) < 0) return Errno(ErrorCode::kInvalidArgument, fmt::format("{}: S_INPUT {}", path_, input));
    }
    standard_ = 0;
    if (options_.standard) {
      v4l2_std_id s = *options_.standard;
      if (Xioctl(fd_, VIDIOC_S_STD, &s) < 0) return Errno(ErrorCode::kInvalidArgument, fmt::format("{}: S_STD", path_));
    }
    v4l2_std_id current = 0;
    if (Xioctl(fd_, VIDIOC_G_STD, &current) == 0) standard_ = current;

    const auto candidates = EnumerateCandidates(fd_);
    SWIMCAP_ASSIGN_OR_RETURN(Candidate chosen, SelectCandidate(candidates, requested));
    v4l2_format f{};
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    f.fmt.pix.pixelformat = chosen.fourcc;
    f.fmt.pix.width = static_cast<std::uint32_t>(chosen.width);
    f.fmt.pix.height = static_cast<std::uint32_t>(chosen.height);
    // Ask for interleaved frames when interlaced; the driver answers with what it does.
    f.fmt.pix.field = requested.field_order == FieldOrder::kProgressive ? V4L2_FIELD_ANY : V4L2_FIELD_INTERLACED;
    if (Xioctl(fd_, VIDIOC_S_FMT, &f) < 0) return Errno(ErrorCode::kUnsupported, fmt::format("{}: S_FMT {}", path_, FourccToString(chosen.fourcc)));
    if (Xioctl(fd_, VIDIOC_G_FMT, &f) < 0) return Errno(ErrorCode::kIo, fmt::format("{}: G_FMT", path_));
    if (f.fmt.pix.pixelformat != chosen.fourcc) {
      return MakeError(ErrorCode::kUnsupported, "v4l2 {}: asked for {}, driver set {}", path_,
                       FourccToString(chosen.fourcc), FourccToString(f.fmt.pix.pixelformat));
    }
    field_ = f.fmt.pix.field;
    layout_ = FieldLayoutFromV4l2(field_);
    if ((layout_ == FieldLayout::kSequential || layout_ == FieldLayout::kAlternate) &&
        (f.fmt.pix.pixelformat == V4L2_PIX_FMT_YUV420 || f.fmt.pix.pixelformat == V4L2_PIX_FMT_MJPEG ||
         f.fmt.pix.pixelformat == V4L2_PIX_FMT_JPEG)) {
      // Re-interleaving is done line by line on packed formats only.
      return MakeError(ErrorCode::kUnsupported,
                       "v4l2 {}: driver delivers {} with field layout {}; ask for a packed format "
                       "(yuyv422, uyvy422, gray) or an interlaced layout",
                       path_, FourccToString(f.fmt.pix.pixelformat), V4l2FieldName(field_));
    }
    bytes_per_line_ = static_cast<int>(f.fmt.pix.bytesperline);
    Format negotiated = requested;
    negotiated.pixel_format = *FromV4l2Fourcc(f.fmt.pix.pixelformat);
    negotiated.width = static_cast<int>(f.fmt.pix.width);
    negotiated.height = static_cast<int>(f.fmt.pix.height) * (layout_ == FieldLayout::kAlternate ? 2 : 1);
    negotiated.field_order = FieldOrderFromV4l2(field_, standard_);
    const std::size_t packed_line = negotiated.height > 0 && !IsCompressed(negotiated.pixel_format)
                                        ? FrameBytes(negotiated) / static_cast<std::size_t>(negotiated.height)
                                        : 0;
    if (!IsCompressed(negotiated.pixel_format) && negotiated.pixel_format != PixelFormat::kYuv420p &&
        static_cast<std::size_t>(bytes_per_line_) != packed_line) {
      // Frames are handed on tightly packed; padded lines are repacked in the grab thread.
      Log().info("{}: driver pads lines to {} bytes (packed {}); repacking", path_, bytes_per_line_, packed_line);
    }
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_G_PARM, &parm) == 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      if (requested.rate_num > 0 && requested.rate_den > 0) {
        parm.parm.capture.timeperframe.numerator = static_cast<std::uint32_t>(requested.rate_den);
        parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(requested.rate_num);
        if (Xioctl(fd_, VIDIOC_S_PARM, &parm) < 0) return Errno(ErrorCode::kUnsupported, fmt::format("{}: S_PARM", path_));
      }
    }
    if (Xioctl(fd_, VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0) {
      negotiated.rate_num = static_cast<int>(parm.parm.capture.timeperframe.denominator);
      negotiated.rate_den = static_cast<int>(parm.parm.capture.timeperframe.numerator);
      if (layout_ == FieldLayout::kAlternate) negotiated.rate_den *= 2;  // field rate -> frame rate
    } else if (standard_ != 0) {
      const bool is525 = (standard_ & V4L2_STD_525_60) != 0;
      negotiated.rate_num = is525 ? 30000 : 25;
      negotiated.rate_den = is525 ? 1001 : 1;
    }
    format_ = negotiated;
    return OkStatus();
  }

  void ReleaseBuffers() {
    for (auto& b : buffers_) {
      if (b.start != MAP_FAILED) ::munmap(b.start, b.length);
    }
    buffers_.clear();
    if (fd_ >= 0 && !disconnected_) {
      v4l2_requestbuffers req{};
      req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      req.memory = V4L2_MEMORY_MMAP;
      Xioctl(fd_, VIDIOC_REQBUFS, &req);
    }
  }

  void Emit(CameraEventType type, std::string message) {
    CameraEvent event{type, std::move(message), NowMonotonic()};
    Log().warn("{}: {}", path_, event.message);
    sink_->OnEvent(event);
  }

  /// Copies a driver buffer into a tightly packed frame in the negotiated layout.
  void Repack(const std::uint8_t* src, std::size_t used, std::vector<std::uint8_t>* out) {
    if (IsCompressed(format_.pixel_format)) {  // MJPEG/DV: passed through untouched
      out->assign(src, src + used);
      return;
    }
    const std::size_t bytes = FrameBytes(format_);
    const int height = layout_ == FieldLayout::kAlternate ? format_.height / 2 : format_.height;
    const std::size_t line = format_.pixel_format == PixelFormat::kYuv420p
                                 ? static_cast<std::size_t>(format_.width)
                                 : bytes / static_cast<std::size_t>(format_.height);
    out->assign(layout_ == FieldLayout::kAlternate ? line * static_cast<std::size_t>(height) : bytes, 0);
    if (format_.pixel_format == PixelFormat::kYuv420p || static_cast<std::size_t>(bytes_per_line_) == line) {
      std::memcpy(out->data(), src, std::min(used, out->size()));
    } else {
      for (int r = 0; r < height; ++r) {
        const std::size_t offset = static_cast<std::size_t>(r) * static_cast<std::size_t>(bytes_per_line_);
        if (offset + line > used) break;
        std::memcpy(out->data() + static_cast<std::size_t>(r) * line, src + offset, line);
      }
    }
    if (layout_ == FieldLayout::kSequential) {
      std::vector<std::uint8_t> interleaved(out->size());
      InterleaveSequentialFields(*out, static_cast<int>(line), format_.height, field_ == V4L2_FIELD_SEQ_TB, interleaved);
      out->swap(interleaved);
    }
  }

  void Deliver(FrameMetadata metadata, std::vector<std::uint8_t> data) {
    Frame frame;
    frame.metadata = metadata;
    frame.format = format_;
    frame.data = std::move(data);
    delivered_.fetch_add(1);
    if (metadata.flags & kFrameDamaged) damaged_.fetch_add(1);
    dropped_.store(accounting_.dropped());
    sink_->OnFrame(std::move(frame));
  }

  void GrabLoop() {
    const Duration stall_after = Milliseconds(options_.stall_timeout_ms);
    MonotonicTime last = NowMonotonic();
    bool stalled = false;
    const std::size_t expected = IsCompressed(format_.pixel_format) ? 0 : FrameBytes(format_) / (layout_ == FieldLayout::kAlternate ? 2 : 1);
    if (layout_ == FieldLayout::kAlternate) {
      const int line = static_cast<int>(FrameBytes(format_) / static_cast<std::size_t>(format_.height));
      pairer_.emplace(line, format_.height / 2, format_.field_order != FieldOrder::kBottomFirst);
    } else {
      pairer_.reset();
    }
    while (!stop_.load() && !disconnected_) {
      pollfd p{fd_, POLLIN, 0};
      const int r = ::poll(&p, 1, 100);
      if (r < 0 && errno != EINTR) { disconnected_ = true; Emit(CameraEventType::kDisconnected, fmt::format("poll: {}", std::strerror(errno))); break; }
      if (r <= 0) {
        if (!stalled && NowMonotonic() - last > stall_after) {
          stalled = true;
          Emit(CameraEventType::kStalled, fmt::format("no frame for {}", FormatDuration(NowMonotonic() - last)));
        }
        continue;
      }
      if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
        disconnected_ = true;
        Emit(CameraEventType::kDisconnected, "device reported an error on poll (unplugged?)");
        break;
      }
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      if (Xioctl(fd_, VIDIOC_DQBUF, &b) < 0) {
        if (errno == EAGAIN) continue;
        disconnected_ = errno == ENODEV || errno == ENXIO;
        Emit(disconnected_ ? CameraEventType::kDisconnected : CameraEventType::kError,
             fmt::format("DQBUF: {}", std::strerror(errno)));
        if (disconnected_) break;
        continue;
      }
      const auto now = backends::SampleClockPair();
      const BufferTime time = ResolveBufferTime(b.flags, b.timestamp.tv_sec, b.timestamp.tv_usec, now);
      std::vector<std::uint8_t> data;
      if (b.index < buffers_.size()) {
        Repack(static_cast<const std::uint8_t*>(buffers_[b.index].start), std::min<std::size_t>(b.bytesused, buffers_[b.index].length), &data);
      }
      // QBUF may rewrite `b`: keep what we still need.
      const std::uint32_t field = b.field, sequence = b.sequence, flags = b.flags, used = b.bytesused;
      if (Xioctl(fd_, VIDIOC_QBUF, &b) < 0) Emit(CameraEventType::kError, fmt::format("QBUF: {}", std::strerror(errno)));
      if (stalled) { stalled = false; Emit(CameraEventType::kRecovered, "frames arriving again"); }
      last = MonotonicTime::FromNs(now.monotonic_ns);
      if (layout_ != FieldLayout::kAlternate) {
        auto outcome = accounting_.Account(sequence, flags, used, expected, time, format_.field_order);
        if (outcome.damaged) Log().debug("{}: frame {} damaged: {}", path_, outcome.metadata.sequence, outcome.damage);
        Deliver(outcome.metadata, std::move(data));
        continue;
      }
      // ALTERNATE: fields paired into woven frames (FieldPairer); each frame is accounted
      // with its first field's sequence, flags and time.
      FieldPairer::Field f;
      f.field = field;
      f.sequence = sequence;
      f.flags = flags;
      f.bytesused = used;
      f.time = time;
      f.data = std::move(data);
      woven_.clear();
      pairer_->Push(std::move(f), &woven_);
      for (auto& w : woven_) DeliverWoven(std::move(w), expected);
    }
    if (pairer_) {
      woven_.clear();
      pairer_->Flush(&woven_);
      for (auto& w : woven_) DeliverWoven(std::move(w), expected);
    }
  }

  void DeliverWoven(FieldPairer::Woven&& w, std::size_t expected_field_bytes) {
    auto outcome = accounting_.Account(w.first.sequence, w.first.flags, w.first.bytesused,
                                       expected_field_bytes, w.first.time, format_.field_order);
    if (!w.complete || w.second_damaged) outcome.metadata.flags |= kFrameDamaged;
    Deliver(outcome.metadata, std::move(w.data));
  }

  DeviceInfo info_;
  std::string path_;
  V4l2Options options_;
  State state_ = State::kClosed;
  int fd_ = -1;
  Format format_;
  std::uint32_t field_ = V4L2_FIELD_NONE;
  FieldLayout layout_ = FieldLayout::kProgressive;
  v4l2_std_id standard_ = 0;
  int bytes_per_line_ = 0;
  std::vector<MappedBuffer> buffers_;
  FrameSink* sink_ = nullptr;
  std::thread grab_thread_;
  std::atomic<bool> stop_{false};
  bool disconnected_ = false;  // grab thread while streaming, then Stop() after join
  BufferAccounting accounting_;
  std::optional<FieldPairer> pairer_;          // grab thread: ALTERNATE only
  std::vector<FieldPairer::Woven> woven_;      // grab thread
  std::atomic<std::uint64_t> delivered_{0};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> damaged_{0};
};

/// Reads a node's identity; error if it is not a V4L2 capture device.
Result<DeviceInfo> Probe(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    return MakeError(e == ENOENT ? ErrorCode::kNotFound : ErrorCode::kUnavailable,
                     "v4l2: opening {}: {}", path, std::strerror(e));
  }
  v4l2_capability cap{};
  if (Xioctl(fd, VIDIOC_QUERYCAP, &cap) < 0) {
    Error e = Errno(ErrorCode::kUnsupported, fmt::format("{}: QUERYCAP (not a V4L2 device?)", path));
    ::close(fd);
    return e;
  }
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    ::close(fd);
    return MakeError(ErrorCode::kUnsupported, "v4l2: {} is not a video capture node (metadata or output?)", path);
  }
  DeviceInfo info;
  info.backend = "v4l2";
  info.id = StableIdFor(path);
  info.model = reinterpret_cast<const char*>(cap.card);
  info.vendor = reinterpret_cast<const char*>(cap.driver);
  info.serial = reinterpret_cast<const char*>(cap.bus_info);
  info.formats = FormatsFrom(EnumerateCandidates(fd));
  ::close(fd);
  return info;
}

class V4l2Backend final : public CameraBackend {
 public:
  std::string name() const override { return "v4l2"; }

  Result<std::vector<DeviceInfo>> Enumerate(const DeviceOptions& options) override {
    if (!options.empty()) {
      return MakeError(ErrorCode::kInvalidArgument, "v4l2 enumerate: unknown option '{}' (none are known)",
                       options.begin()->first);
    }
    std::vector<DeviceInfo> devices;
    glob_t g{};
    if (::glob("/dev/video*", 0, nullptr, &g) == 0) {
      for (std::size_t i = 0; i < g.gl_pathc; ++i) {
        auto info = Probe(g.gl_pathv[i]);
        if (info) {
          devices.push_back(std::move(*info));
        } else {
          Log().debug("{}", info.error().message);
        }
      }
    }
    ::globfree(&g);
    return devices;
  }

  Result<std::unique_ptr<Camera>> Create(const std::string& device_id, const DeviceOptions& options) override {
    SWIMCAP_ASSIGN_OR_RETURN(V4l2Options parsed, ParseV4l2Options(options));
    SWIMCAP_ASSIGN_OR_RETURN(DeviceInfo info, Probe(device_id));
    return std::unique_ptr<Camera>(new V4l2Camera(std::move(info), device_id, parsed));
  }
};

}  // namespace

SWIMCAP_REGISTER_CAMERA_BACKEND("v4l2", V4l2Backend)

}  // namespace swimcap::capture::v4l2
