#include "processing/io/progress.h"

#include <unistd.h>

#include <algorithm>

namespace swimcap::processing {

ProgressBar::ProgressBar(std::string label, long total, std::FILE* out)
    : label_(std::move(label)), total_(std::max(total, 1L)), out_(out) {
  if (out_ != nullptr) tty_ = isatty(fileno(out_)) != 0;
}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Advance(long steps) {
  done_ = std::min(done_ + steps, total_);
  Draw();
}

void ProgressBar::Finish() {
  if (finished_) return;
  finished_ = true;
  if (out_ == nullptr) return;
  if (tty_) {
    Draw();
    std::fputc('\n', out_);
  } else if (last_quarter_ < 4) {
    std::fprintf(out_, "%s: %ld/%ld\n", label_.c_str(), done_, total_);
  }
  std::fflush(out_);
}

void ProgressBar::Draw() {
  if (out_ == nullptr) return;
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(kWidth * done_ / total_);
    std::fprintf(out_, "\r%s [%.*s%*s] %ld/%ld", label_.c_str(), filled,
                 "##############################", kWidth - filled, "", done_, total_);
    std::fflush(out_);
    return;
  }
  const int quarter = static_cast<int>(4 * done_ / total_);
  if (quarter > last_quarter_ && quarter > 0) {
    last_quarter_ = quarter;
    std::fprintf(out_, "%s: %ld/%ld\n", label_.c_str(), done_, total_);
    std::fflush(out_);
  }
}

}  // namespace swimcap::processing
