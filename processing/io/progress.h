// A progress bar for long processing steps, on stderr.
//
// On a terminal it redraws one line ("\r label [#####     ] 12/40"); when stderr is a file
// or pipe (batch jobs, tests) it prints a plain line at every 25 % so logs stay short.
// Not thread-safe: advance it from one thread.
#pragma once

#include <cstdio>
#include <string>

namespace swimcap::processing {

class ProgressBar {
 public:
  /// `total` steps; `out` is where it draws (nullptr: silent).
  ProgressBar(std::string label, long total, std::FILE* out = stderr);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Advance(long steps = 1);
  /// Draws the final state and ends the line; idempotent (the destructor calls it).
  void Finish();
  long done() const { return done_; }

 private:
  void Draw();

  std::string label_;
  long total_;
  long done_ = 0;
  std::FILE* out_;
  bool tty_ = false;
  bool finished_ = false;
  int last_quarter_ = -1;
};

}  // namespace swimcap::processing
