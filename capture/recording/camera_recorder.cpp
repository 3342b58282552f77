#include "capture/recording/camera_recorder.h"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "capture/recording/sidecar/frames_csv.h"

namespace swimcap::capture::recording {

namespace {

ErrorCode CodeForErrno(int err) {
  return (err == ENOSPC || err == EDQUOT) ? ErrorCode::kNoSpace : ErrorCode::kIo;
}

Status WriteAll(int fd, const std::string& data, const std::string& path) {
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      return MakeError(CodeForErrno(err), "{}: write failed: {}", path, std::strerror(err));
    }
    done += static_cast<std::size_t>(n);
  }
  return OkStatus();
}

constexpr auto kPopTimeout = std::chrono::milliseconds(50);

}  // namespace

Status CameraRecorderOptions::Check() const {
  if (name.empty() || name.find('/') != std::string::npos || name[0] == '.') {
    return MakeError(ErrorCode::kInvalidArgument, "camera name '{}' must be a plain file name", name);
  }
  if (directory.empty()) return MakeError(ErrorCode::kInvalidArgument, "camera {}: no take folder", name);
  if (sync_interval <= Duration(0)) {
    return MakeError(ErrorCode::kInvalidArgument, "camera {}: sync interval must be positive", name);
  }
  if (split_every < Duration(0)) {
    return MakeError(ErrorCode::kInvalidArgument, "camera {}: split interval must not be negative", name);
  }
  if (queue.max_frames == 0 || queue.max_bytes == 0) {
    return MakeError(ErrorCode::kInvalidArgument, "camera {}: queue must hold at least one frame", name);
  }
  if (media.ffv1_threads < 1 || media.ffv1_slices < 1) {
    return MakeError(ErrorCode::kInvalidArgument, "camera {}: ffv1 threads and slices must be >= 1", name);
  }
  return OkStatus();
}

CameraRecorder::CameraRecorder(const Format& format, const ClockMapping* clock,
                               CameraRecorderOptions options)
    : format_(format), clock_(clock), options_(std::move(options)), queue_(options_.queue) {}

CameraRecorder::~CameraRecorder() { Finish(); }

Status CameraRecorder::Start(SessionTime t0, SessionTime t1) {
  if (writer_.joinable() || finished_) {
    return MakeError(ErrorCode::kState, "camera {}: recorder already started", options_.name);
  }
  SWIMCAP_RETURN_IF_ERROR(options_.Check());
  SWIMCAP_RETURN_IF_ERROR(format_.Check());
  SWIMCAP_ASSIGN_OR_RETURN(codec_, CodecFor(format_, options_.media.codec));
  t0_ns_ = t0.ns();
  t1_ns_ = t1.ns();

  summary_.frames_csv = options_.name + ".frames.csv";
  const std::string csv_path = options_.directory + "/" + summary_.frames_csv;
  csv_fd_ = ::open(csv_path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (csv_fd_ < 0) {
    const int err = errno;
    return MakeError(err == EEXIST ? ErrorCode::kAlreadyExists : CodeForErrno(err), "{}: cannot create: {}",
                     csv_path, std::strerror(err));
  }
  SWIMCAP_RETURN_IF_ERROR(WriteAll(csv_fd_, std::string(FramesCsvHeader()) + "\n", csv_path));
  segment_start_ = t0.valid() ? t0 : SessionTime::FromNs(0);
  SWIMCAP_RETURN_IF_ERROR(OpenSegment());
  last_commit_ = NowMonotonic();
  writer_ = std::thread([this] { WriterLoop(); });
  return OkStatus();
}

void CameraRecorder::SetStart(SessionTime t0) { t0_ns_ = t0.ns(); }

void CameraRecorder::SetStop(SessionTime t1) { t1_ns_ = t1.ns(); }

void CameraRecorder::EndOfStream() { queue_.Close(); }

void CameraRecorder::OnFrame(Frame&& frame) {
  // Grab thread: hand over and return. A full queue keeps only the frame's metadata.
  queue_.Push(std::move(frame));
}

void CameraRecorder::OnEvent(const CameraEvent& event) {
  std::lock_guard lock(summary_mutex_);
  if (event.type == CameraEventType::kDisconnected || event.type == CameraEventType::kError) {
    camera_error_ = fmt::format("camera {}: {}", event.type == CameraEventType::kDisconnected ? "disconnected" : "error",
                                event.message);
    spdlog::error("recording {}: {}", options_.name, camera_error_);
    // A disconnected camera sends nothing more: finish its recording now, not at T1.
    if (event.type == CameraEventType::kDisconnected) queue_.Close();
  } else if (event.type == CameraEventType::kStalled) {
    spdlog::warn("recording {}: camera stalled: {}", options_.name, event.message);
  }
}

Status CameraRecorder::OpenSegment() {
  std::string file = options_.name;
  if (options_.split_every > Duration(0) || options_.split_bytes > 0) file += fmt::format(".{:03}", segment_);
  file += MediaExtension(codec_);
  SWIMCAP_ASSIGN_OR_RETURN(media_, OpenMediaWriter(options_.directory + "/" + file, format_, options_.media));
  std::lock_guard lock(summary_mutex_);
  summary_.files.push_back(file);
  return OkStatus();
}

Status CameraRecorder::CloseSegment() {
  if (!media_) return OkStatus();
  Status st = media_->Close();
  {
    std::lock_guard lock(summary_mutex_);
    summary_.media_bytes += media_->bytes_written();
  }
  media_.reset();
  return st;
}

void CameraRecorder::AddLine(const FrameRecord& record) { pending_csv_ += FormatFrameRecord(record); }

Status CameraRecorder::Commit() {
  // Media first: a frames.csv line is only ever written for a frame already in the file.
  SWIMCAP_RETURN_IF_ERROR(media_->Flush());
  SWIMCAP_RETURN_IF_ERROR(media_->Sync());
  const std::string csv_path = options_.directory + "/" + summary_.frames_csv;
  if (!pending_csv_.empty()) {
    SWIMCAP_RETURN_IF_ERROR(WriteAll(csv_fd_, pending_csv_, csv_path));
    pending_csv_.clear();
  }
  if (::fdatasync(csv_fd_) != 0) {
    const int err = errno;
    return MakeError(CodeForErrno(err), "{}: fdatasync failed: {}", csv_path, std::strerror(err));
  }
  last_commit_ = NowMonotonic();
  struct statvfs vfs {};
  if (::fstatvfs(csv_fd_, &vfs) == 0) {
    const std::uint64_t free_bytes = static_cast<std::uint64_t>(vfs.f_bavail) * vfs.f_frsize;
    if (free_bytes < options_.low_space_bytes) {
      low_space_stop_ = true;
      return MakeError(ErrorCode::kNoSpace,
                       "{}: only {} MiB free, below the low-space threshold of {} MiB; recording stopped",
                       options_.directory, free_bytes >> 20, options_.low_space_bytes >> 20);
    }
  }
  return OkStatus();
}

void CameraRecorder::FailWith(const Error& error) {
  failed_ = true;
  spdlog::error("recording {} stopped: {}", options_.name, error.ToString());
  std::lock_guard lock(summary_mutex_);
  summary_.failed = true;
  summary_.error = error.ToString();
}

void CameraRecorder::Process(QueueItem&& item) {
  const FrameMetadata& md = item.frame.metadata;
  const SessionStamp stamp = clock_->ToSession(md.host_time);
  const std::int64_t t0 = t0_ns_.load();
  const std::int64_t t1 = t1_ns_.load();
  if (!stamp.time.valid()) {
    // Without a host time the frame cannot be placed in the take; count it as damaged
    // only if we are inside the take (after the first kept frame).
    if (!have_frame_ || t0 == kInvalidTimeNs) return;
  } else {
    if (t0 == kInvalidTimeNs || stamp.time.ns() < t0) return;  // armed, or pre-roll
    if (t1 != kInvalidTimeNs && stamp.time.ns() >= t1) {
      done_ = true;
      return;
    }
  }

  // Device gaps: one line for the run of missing sequence numbers. Before the first kept
  // frame, only the missing frames that would fall at or after T0 belong to the take.
  if (md.dropped_before > 0) {
    std::uint64_t missing = md.dropped_before;
    if (!have_frame_ && stamp.time.valid()) {
      const std::int64_t period = format_.FramePeriod().count();
      const std::int64_t in_take = period > 0 ? (stamp.time.ns() - t0) / period : 0;
      missing = std::min<std::uint64_t>(missing, static_cast<std::uint64_t>(std::max<std::int64_t>(in_take, 0)));
    }
    if (missing > 0) {
      FrameRecord gap;
      gap.index = -1;
      gap.status = FrameStatus::kDroppedDevice;
      gap.count = static_cast<std::uint32_t>(std::min<std::uint64_t>(missing, UINT32_MAX));
      gap.segment = segment_;
      gap.sequence = md.sequence - missing;
      gap.device_ns = gap.host_ns = gap.session_ns = gap.uncertainty_ns = kInvalidTimeNs;
      AddLine(gap);
      std::lock_guard lock(summary_mutex_);
      summary_.drops.device += missing;
    }
  }

  FrameRecord r;
  r.segment = segment_;
  r.sequence = md.sequence;
  r.device_ns = md.device_time.ns();
  r.host_ns = md.host_time.ns();
  r.session_ns = stamp.time.ns();
  r.uncertainty_ns = stamp.time.valid() ? stamp.uncertainty.count() : kInvalidTimeNs;
  r.flags = md.flags;
  const bool damaged = (md.flags & kFrameDamaged) != 0 || !stamp.time.valid();

  if (item.dropped) {
    r.index = -1;
    r.status = FrameStatus::kDroppedQueueFull;
    AddLine(r);
    std::lock_guard lock(summary_mutex_);
    summary_.drops.queue_full++;
    return;
  }

  if (!have_frame_ && stamp.time.valid()) segment_start_ = stamp.time;
  // Split at a frame boundary, before writing the frame that crosses the limit.
  if (have_frame_ && stamp.time.valid() &&
      ((options_.split_every > Duration(0) && stamp.time - segment_start_ >= options_.split_every) ||
       (options_.split_bytes > 0 && media_->bytes_written() >= options_.split_bytes))) {
    Status st = Commit();
    if (st) st = CloseSegment();
    if (st) {
      ++segment_;
      segment_start_ = stamp.time;
      st = OpenSegment();
    }
    if (!st) {
      FailWith(st.error());
      return;
    }
    r.segment = segment_;
  }

  // PTS: session time in microseconds, kept strictly increasing at the container's
  // millisecond resolution (host-time jitter must not produce non-monotonic timestamps).
  std::int64_t pts_us = stamp.time.valid() ? stamp.time.ns() / 1000 : last_pts_us_ + 1000;
  if (have_frame_ && pts_us < last_pts_us_ + 1000) pts_us = last_pts_us_ + 1000;
  if (Status st = media_->Write(item.frame, pts_us); !st) {
    FailWith(st.error());
    return;
  }
  last_pts_us_ = pts_us;
  have_frame_ = true;
  r.index = next_index_++;
  r.status = damaged ? FrameStatus::kDamaged : FrameStatus::kWritten;
  AddLine(r);
  std::lock_guard lock(summary_mutex_);
  summary_.frames_written++;
  if (damaged) summary_.drops.damaged++;
  if (stamp.time.valid()) {
    if (summary_.first_session_ns == kInvalidTimeNs) summary_.first_session_ns = stamp.time.ns();
    summary_.last_session_ns = stamp.time.ns();
  }
}

void CameraRecorder::WriterLoop() {
  while (!failed_) {
    auto item = queue_.Pop(kPopTimeout);
    if (item) {
      if (!done_) Process(std::move(*item));
    } else if (queue_.closed_and_empty()) {
      break;
    }
    if (!failed_ && NowMonotonic() - last_commit_ >= options_.sync_interval) {
      if (Status st = Commit(); !st) FailWith(st.error());
    }
  }
  done_ = true;
  if (failed_) {
    // Stop taking frames: the camera's grab thread now drops at once into a closed queue.
    queue_.Close();
    while (queue_.Pop(std::chrono::nanoseconds(0))) {
    }
  }
}

CameraRecordingSummary CameraRecorder::Finish() {
  if (!finished_) {
    finished_ = true;
    queue_.Close();
    if (writer_.joinable()) writer_.join();
    if (media_) {
      if (!failed_) {
        Status st = Commit();
        if (st) st = CloseSegment();
        if (!st) FailWith(st.error());
      }
      if (media_ && low_space_stop_) {
        // Everything was committed before the threshold check: finish the file properly.
        if (Status st = CloseSegment(); !st) spdlog::warn("recording {}: {}", options_.name, st.error().ToString());
      }
      if (media_) {
        // After an error keep what is on disk: no trailer, no further writes.
        std::lock_guard lock(summary_mutex_);
        summary_.media_bytes += media_->bytes_written();
        media_->Abandon();
        media_.reset();
      }
    }
    if (csv_fd_ >= 0) {
      ::close(csv_fd_);
      csv_fd_ = -1;
    }
    if (next_index_ == 0) {
      // Not one frame kept (an ARM that failed, a take aborted before T0, a camera that sent
      // nothing): a media file with only a header is no recording, and readers (ffprobe)
      // refuse it. Remove it; the manifest lists no file for this camera and says why.
      std::lock_guard lock(summary_mutex_);
      for (const std::string& f : summary_.files) ::unlink((options_.directory + "/" + f).c_str());
      if (!summary_.files.empty()) {
        summary_.files.clear();
        summary_.media_removed = true;
      }
    }
  }
  std::lock_guard lock(summary_mutex_);
  CameraRecordingSummary s = summary_;
  const FrameQueueStats qs = queue_.stats();
  s.unrecorded_drops = qs.unrecorded_drops;
  s.drops.queue_full += qs.unrecorded_drops;
  if (!s.failed && !camera_error_.empty()) s.error = camera_error_;
  if (s.media_removed) {
    const std::string note = "no frame was kept; the empty media file was removed";
    s.error = s.error.empty() ? note : s.error + "; " + note;
  }
  return s;
}

}  // namespace swimcap::capture::recording
