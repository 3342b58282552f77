// CameraRecorder: records one camera for one take.
//
//   grab thread (backend) --OnFrame--> FrameQueue (bounded) --> writer thread --> media + frames.csv
//
// The grab thread only moves the frame into the queue (never touches disk, never waits
// on the writer). The writer thread maps host time to session time, keeps the frames with
// T0 <= session < T1, writes them, and every `sync_interval` commits: ends the Matroska
// cluster, fdatasyncs the media file, then appends the committed frames' lines to
// frames.csv and fdatasyncs it. A write/sync error, ENOSPC or free space below
// `low_space_bytes` stops this camera's recording loudly (status "error") and keeps what
// is on disk valid. A recording that kept no frame at all (failed ARM, abort before T0)
// removes its header-only media file at Finish(): no file is listed, the error says why.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "capture/camera.h"
#include "capture/recording/clock_mapping.h"
#include "capture/recording/frame_queue.h"
#include "capture/recording/media_writer.h"
#include "capture/recording/sidecar/frames_csv.h"
#include "capture/recording/sidecar/manifest.h"

namespace swimcap::capture::recording {

struct CameraRecorderOptions {
  std::string name;       ///< camera name: files are <directory>/<name>.{mkv,dv,frames.csv}
  std::string directory;  ///< the take folder of this node (must exist)
  MediaWriterOptions media;
  FrameQueueOptions queue;
  /// Commit interval: at most this much recording is lost on kill -9 or power loss.
  Duration sync_interval = Seconds(1);
  /// Start a new media file after this long (0 = never). Frame indices continue.
  Duration split_every = Duration(0);
  /// Start a new media file once the current one has this many bytes (0 = never).
  std::uint64_t split_bytes = 0;
  /// Stop cleanly when the file system has less than this free.
  std::uint64_t low_space_bytes = 64ull << 20;

  Status Check() const;
};

/// What happened, for the manifest and the operator.
struct CameraRecordingSummary {
  std::vector<std::string> files;  ///< media files, in order, relative to the take folder
  std::string frames_csv;
  std::uint64_t frames_written = 0;  ///< including damaged
  ManifestDrops drops;
  std::uint64_t unrecorded_drops = 0;  ///< queue-full drops without a frames.csv line
  std::int64_t first_session_ns = kInvalidTimeNs;
  std::int64_t last_session_ns = kInvalidTimeNs;
  std::uint64_t media_bytes = 0;
  bool failed = false;
  /// No frame was kept, so the header-only media file was removed (`files` is empty).
  bool media_removed = false;
  std::string error;  ///< why the recording stopped early (failed) or the camera's last error
};

class CameraRecorder final : public FrameSink {
 public:
  /// `clock` must outlive the recorder. `format` is the camera's negotiated format.
  CameraRecorder(const Format& format, const ClockMapping* clock, CameraRecorderOptions options);
  ~CameraRecorder() override;
  CameraRecorder(const CameraRecorder&) = delete;
  CameraRecorder& operator=(const CameraRecorder&) = delete;

  /// Creates the files and starts the writer thread. Frames with session time < t0 are
  /// pre-roll and not kept; an invalid `t0` keeps nothing until SetStart() (armed).
  /// `t1` may be invalid (open-ended until SetStop()).
  Status Start(SessionTime t0, SessionTime t1);
  void SetStart(SessionTime t0);
  /// Sets or moves T1 (frames with session time >= t1 are not kept).
  void SetStop(SessionTime t1);
  /// No more frames will come (camera stopped): the writer drains the queue and finishes.
  void EndOfStream();
  /// Waits for the writer thread, closes the files. Idempotent.
  CameraRecordingSummary Finish();
  /// True once the writer has seen a frame at/after T1, failed, or ended.
  bool done() const { return done_.load(); }

  // FrameSink, on the grab thread.
  void OnFrame(Frame&& frame) override;
  void OnEvent(const CameraEvent& event) override;

  const std::string& name() const { return options_.name; }
  VideoCodec codec() const { return codec_; }

 private:
  void WriterLoop();
  void Process(QueueItem&& item);
  void AddLine(const FrameRecord& record);
  Status Commit();
  Status OpenSegment();
  Status CloseSegment();
  void FailWith(const Error& error);

  const Format format_;
  const ClockMapping* const clock_;
  const CameraRecorderOptions options_;
  VideoCodec codec_ = VideoCodec::kFfv1;
  FrameQueue queue_;

  std::atomic<std::int64_t> t0_ns_{kInvalidTimeNs};
  std::atomic<std::int64_t> t1_ns_{kInvalidTimeNs};
  std::atomic<bool> done_{false};
  std::thread writer_;
  bool finished_ = false;

  // Writer-thread state.
  std::unique_ptr<MediaWriter> media_;
  int csv_fd_ = -1;
  std::string pending_csv_;        ///< lines of frames not yet committed to the media file
  std::uint32_t segment_ = 0;
  SessionTime segment_start_;
  std::int64_t next_index_ = 0;
  std::int64_t last_pts_us_ = 0;
  bool have_frame_ = false;
  bool have_sequence_ = false;
  std::uint64_t last_sequence_ = 0;
  MonotonicTime last_commit_;
  bool failed_ = false;
  bool low_space_stop_ = false;  ///< failed_ by the threshold: files are intact, close them

  mutable std::mutex summary_mutex_;
  CameraRecordingSummary summary_;
  std::string camera_error_;  ///< last error/disconnect event of the camera
};

}  // namespace swimcap::capture::recording
