// A FILE* for stage functions that report on a stdio stream (RunHullStage, RunTrackStage,
// ...): every line they write is handed to a callback on a reader thread, so the pipeline
// can turn their ProgressBar lines ("hull: 12/40") into its own progress and forward the
// rest as log lines, instead of two progress displays fighting over the terminal.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>

#include "processing/pipeline/progress_reporter.h"

namespace swimcap::processing::pipeline {

class CapturedLog {
 public:
  /// Throws std::runtime_error when the pipe cannot be made.
  explicit CapturedLog(std::function<void(const std::string&)> on_line);
  ~CapturedLog();  ///< closes the stream and waits for the last line
  CapturedLog(const CapturedLog&) = delete;
  CapturedLog& operator=(const CapturedLog&) = delete;

  std::FILE* file() const { return write_; }
  /// Closes the stream and waits for the reader (idempotent).
  void Close();

 private:
  std::function<void(const std::string&)> on_line_;
  std::FILE* write_ = nullptr;
  int read_fd_ = -1;
  std::thread reader_;
};

/// Parses a processing/io ProgressBar line "<label>: <done>/<total>" (non-terminal mode).
bool ParseProgressLine(const std::string& line, long* done, long* total);

/// Counts files ending in `suffix` (and not in `exclude`) in `dir` every 250 ms and reports
/// the count, until stopped.
class FileCounter {
 public:
  FileCounter(std::string dir, std::string suffix, std::string exclude, ProgressReporter* progress)
      : thread_([this, dir = std::move(dir), suffix = std::move(suffix), exclude = std::move(exclude), progress] {
          while (!stop_) {
            std::int64_t n = 0;
            std::error_code ec;
            for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
              const std::string name = e.path().filename().string();
              if (name.ends_with(suffix) && (exclude.empty() || !name.ends_with(exclude))) ++n;
            }
            progress->SetDone(n);
            for (int i = 0; i < 5 && !stop_; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
          }
        }) {}
  ~FileCounter() {
    stop_ = true;
    thread_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// Runs a stage function that logs on a FILE*: its lines become log lines of the pipeline;
/// its ProgressBar lines set the stage's progress when `use_progress_lines` (else they are
/// dropped, e.g. when a FileCounter gives finer progress).
template <typename F>
auto WithCapturedLog(ProgressReporter* progress, bool use_progress_lines, F&& f) {
  CapturedLog log([progress, use_progress_lines](const std::string& line) {
    long done = 0, total = 0;
    if (ParseProgressLine(line, &done, &total)) {
      if (use_progress_lines) progress->SetDone(done);
      return;
    }
    progress->Log(line);
  });
  struct Closer {
    CapturedLog& log;
    ~Closer() { log.Close(); }
  } closer{log};
  return f(log.file());
}


}  // namespace swimcap::processing::pipeline
