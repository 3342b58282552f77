// Progress of `swimcap-process run`: an overall bar (stages done of stages to run, and the
// fraction of the current stage) and a bar for the current stage with its rate and the time
// left; or one JSON object per line for the console and scripts; or nothing (--quiet).
//
// Text mode on a terminal redraws two lines in place; on a pipe or file it prints a line at
// every 25 % of a stage (logs stay short). Thread-safe: stage workers advance it from
// several threads.
//
// JSON lines (one object each, on the stream given, flushed per line):
//   {"event":"plan","stages":["timing",...]}
//   {"event":"stage_start","stage":"hull","index":3,"stages":8,"total":100,"unit":"sets"}
//   {"event":"progress","stage":"hull","done":40,"total":100,"rate":12.5,"eta_s":4.8,"overall":0.45}
//   {"event":"stage_skip","stage":"hull","reason":"unchanged"}
//   {"event":"stage_done","stage":"hull","wall_s":8.0}
//   {"event":"stage_fail","stage":"segment","camera":"lat-2","frame":17,"message":"..."}
//   {"event":"log","stage":"hull","message":"..."}
//   {"event":"done","wall_s":41.2}
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

namespace swimcap::processing::pipeline {

enum class ProgressMode { kText, kJson, kQuiet };

class ProgressReporter {
 public:
  /// `out`: where it draws (stderr in the CLI). `tty`: redraw in place (text mode).
  ProgressReporter(ProgressMode mode, std::FILE* out, bool tty);

  void Plan(const std::vector<std::string>& stages);
  void StageStart(const std::string& stage, std::int64_t total, const std::string& unit);
  void Advance(std::int64_t steps = 1);
  /// Sets the current stage's count (never backwards).
  void SetDone(std::int64_t done);
  void StageSkip(const std::string& stage, const std::string& reason);
  void StageDone(const std::string& stage, double wall_s);
  void StageFail(const std::string& stage, const std::string& camera, std::int64_t frame,
                 const std::string& message);
  /// A remark of the current stage (warnings, figures): a text line or a "log" event.
  void Log(const std::string& message);
  void Done(double wall_s);

  /// Renders a bar of `width` cells for fraction f in [0, 1] (for tests and the text mode).
  static std::string Bar(double f, int width);
  /// "1:05" / "12s" style time for the ETA.
  static std::string FormatSeconds(double s);

 private:
  void DrawLocked(bool force);
  void ClearLocked();
  double OverallLocked() const;
  void EmitJsonLocked(const std::string& line);

  ProgressMode mode_;
  std::FILE* out_;
  bool tty_;
  std::mutex mutex_;
  std::vector<std::string> plan_;
  std::string stage_;
  std::string unit_;
  int stage_index_ = 0;
  int stages_finished_ = 0;
  std::int64_t total_ = 0;
  std::int64_t done_ = 0;
  int last_quarter_ = -1;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point stage_start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace swimcap::processing::pipeline
