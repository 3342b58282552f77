// The bounded hand-over between a camera's grab thread and its writer thread.
//
// Overflow policy (STYLE.md habit 6): when `max_frames` or `max_bytes` of payload are
// queued, an arriving frame is discarded (newest dropped: what is queued is older and
// already promised to disk) and only its metadata is queued as a drop record, so the
// writer can put it in frames.csv. Drop records are bounded too (`max_drop_records`);
// beyond that only the counter `unrecorded_drops` grows. Push never blocks on the writer
// beyond a short mutex hold, and memory stays bounded for any take length.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>

#include "capture/camera.h"

namespace swimcap::capture::recording {

struct FrameQueueOptions {
  std::size_t max_frames = 50;                 ///< queued frames with payload (2 s of PAL)
  std::size_t max_bytes = 256u << 20;          ///< queued payload bytes
  std::size_t max_drop_records = 4096;         ///< queued metadata-only drop records
};

struct QueueItem {
  Frame frame;          ///< data is empty when dropped
  bool dropped = false; ///< discarded because the queue was full
};

struct FrameQueueStats {
  std::uint64_t pushed = 0;
  std::uint64_t dropped = 0;           ///< discarded frames (with or without a record)
  std::uint64_t unrecorded_drops = 0;  ///< discarded when even the drop records were full
  std::size_t peak_frames = 0;
  std::size_t peak_bytes = 0;
};

class FrameQueue {
 public:
  explicit FrameQueue(FrameQueueOptions options) : options_(options) {}

  /// Grab thread. Returns false if the frame was discarded (queue full or closed).
  bool Push(Frame&& frame) {
    std::unique_lock lock(mutex_);
    if (closed_) return false;
    const std::size_t bytes = frame.data.size();
    if (frames_ + 1 > options_.max_frames || bytes_ + bytes > options_.max_bytes) {
      ++stats_.dropped;
      if (drop_records_ < options_.max_drop_records) {
        frame.data = {};
        items_.push_back(QueueItem{std::move(frame), true});
        ++drop_records_;
      } else {
        ++stats_.unrecorded_drops;
      }
      lock.unlock();
      cv_.notify_one();
      return false;
    }
    frames_ += 1;
    bytes_ += bytes;
    stats_.pushed++;
    if (frames_ > stats_.peak_frames) stats_.peak_frames = frames_;
    if (bytes_ > stats_.peak_bytes) stats_.peak_bytes = bytes_;
    items_.push_back(QueueItem{std::move(frame), false});
    lock.unlock();
    cv_.notify_one();
    return true;
  }

  /// Writer thread. Waits up to `timeout`; nullopt on timeout or when closed and empty.
  std::optional<QueueItem> Pop(std::chrono::nanoseconds timeout) {
    std::unique_lock lock(mutex_);
    if (!cv_.wait_for(lock, timeout, [&] { return !items_.empty() || closed_; })) return std::nullopt;
    if (items_.empty()) return std::nullopt;
    QueueItem item = std::move(items_.front());
    items_.pop_front();
    if (item.dropped) {
      --drop_records_;
    } else {
      --frames_;
      bytes_ -= item.frame.data.size();
    }
    return item;
  }

  /// No more pushes; Pop drains what is left, then returns nullopt at once.
  void Close() {
    {
      std::lock_guard lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
  }
  bool closed_and_empty() const {
    std::lock_guard lock(mutex_);
    return closed_ && items_.empty();
  }
  FrameQueueStats stats() const {
    std::lock_guard lock(mutex_);
    return stats_;
  }

 private:
  const FrameQueueOptions options_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<QueueItem> items_;
  std::size_t frames_ = 0;
  std::size_t bytes_ = 0;
  std::size_t drop_records_ = 0;
  bool closed_ = false;
  FrameQueueStats stats_;
};

}  // namespace swimcap::capture::recording
