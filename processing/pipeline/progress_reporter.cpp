#include "processing/pipeline/progress_reporter.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace swimcap::processing::pipeline {
namespace {

double Seconds(std::chrono::steady_clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

ProgressReporter::ProgressReporter(ProgressMode mode, std::FILE* out, bool tty)
    : mode_(mode), out_(out), tty_(tty) {
  if (out_ == nullptr) mode_ = ProgressMode::kQuiet;
}

std::string ProgressReporter::Bar(double f, int width) {
  f = std::clamp(f, 0.0, 1.0);
  const int full = static_cast<int>(std::floor(f * width + 1e-9));
  return "[" + std::string(static_cast<std::size_t>(full), '#') + std::string(static_cast<std::size_t>(width - full), '.') + "]";
}

std::string ProgressReporter::FormatSeconds(double s) {
  if (!std::isfinite(s) || s < 0) return "--";
  const long total = std::lround(s);
  if (total < 60) return fmt::format("{}s", total);
  if (total < 3600) return fmt::format("{}:{:02d}", total / 60, total % 60);
  return fmt::format("{}:{:02d}:{:02d}", total / 3600, (total / 60) % 60, total % 60);
}

void ProgressReporter::EmitJsonLocked(const std::string& line) {
  std::fputs(line.c_str(), out_);
  std::fputc('\n', out_);
  std::fflush(out_);
}

double ProgressReporter::OverallLocked() const {
  if (plan_.empty()) return 0;
  const double inside = total_ > 0 ? static_cast<double>(done_) / static_cast<double>(total_) : 0.0;
  return std::min(1.0, (stages_finished_ + inside) / static_cast<double>(plan_.size()));
}

void ProgressReporter::Plan(const std::vector<std::string>& stages) {
  std::lock_guard lock(mutex_);
  plan_ = stages;
  stages_finished_ = 0;
  if (mode_ == ProgressMode::kJson) {
    EmitJsonLocked(nlohmann::json{{"event", "plan"}, {"stages", stages}}.dump());
  } else if (mode_ == ProgressMode::kText) {
    std::string list;
    for (const auto& s : stages) list += (list.empty() ? "" : " -> ") + s;
    std::fprintf(out_, "run: %s\n", list.c_str());
  }
}

void ProgressReporter::StageStart(const std::string& stage, std::int64_t total, const std::string& unit) {
  std::lock_guard lock(mutex_);
  stage_ = stage;
  unit_ = unit;
  total_ = std::max<std::int64_t>(total, 0);
  done_ = 0;
  last_quarter_ = -1;
  stage_index_ = static_cast<int>(std::find(plan_.begin(), plan_.end(), stage) - plan_.begin());
  stage_start_ = std::chrono::steady_clock::now();
  if (mode_ == ProgressMode::kJson) {
    EmitJsonLocked(nlohmann::json{{"event", "stage_start"}, {"stage", stage}, {"index", stage_index_},
                                  {"stages", plan_.size()}, {"total", total_}, {"unit", unit}}
                       .dump());
  } else if (mode_ == ProgressMode::kText) {
    DrawLocked(true);
  }
}

void ProgressReporter::SetDone(std::int64_t done) {
  std::int64_t steps = 0;
  {
    std::lock_guard lock(mutex_);
    steps = done - done_;
  }
  if (steps > 0) Advance(steps);
}

void ProgressReporter::Advance(std::int64_t steps) {
  std::lock_guard lock(mutex_);
  done_ = std::min(total_, done_ + steps);
  if (mode_ == ProgressMode::kQuiet) return;
  const auto now = std::chrono::steady_clock::now();
  const int quarter = total_ > 0 ? static_cast<int>(4 * done_ / total_) : 4;
  const bool quarter_crossed = quarter != last_quarter_;
  if (mode_ == ProgressMode::kJson) {
    // At most ~5 lines a second, plus every quarter and the end.
    if (!quarter_crossed && done_ != total_ && Seconds(now - last_draw_) < 0.2) return;
    last_quarter_ = quarter;
    last_draw_ = now;
    const double elapsed = Seconds(now - stage_start_);
    const double rate = elapsed > 0 ? static_cast<double>(done_) / elapsed : 0.0;
    const double eta = rate > 0 ? static_cast<double>(total_ - done_) / rate : -1.0;
    EmitJsonLocked(nlohmann::json{{"event", "progress"}, {"stage", stage_}, {"done", done_}, {"total", total_},
                                  {"rate", std::round(rate * 100) / 100}, {"eta_s", std::round(eta * 10) / 10},
                                  {"overall", std::round(OverallLocked() * 1000) / 1000}}
                       .dump());
    return;
  }
  DrawLocked(false);
}

void ProgressReporter::ClearLocked() {
  if (tty_ && drawn_) {
    std::fputs("\r\033[2K\033[1A\r\033[2K", out_);
    drawn_ = false;
  }
}

void ProgressReporter::DrawLocked(bool force) {
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = Seconds(now - stage_start_);
  const double rate = elapsed > 0 ? static_cast<double>(done_) / elapsed : 0.0;
  const double eta = rate > 0 ? static_cast<double>(total_ - done_) / rate : -1.0;
  const double f = total_ > 0 ? static_cast<double>(done_) / static_cast<double>(total_) : 0.0;
  const std::string stage_line =
      fmt::format("  {:<10} {} {}/{} {}  {:.1f} {}/s  left {}", stage_, Bar(f, 30), done_, total_, unit_, rate,
                  unit_, FormatSeconds(eta));
  if (tty_) {
    if (!force && Seconds(now - last_draw_) < 0.1 && done_ != total_) return;
    last_draw_ = now;
    ClearLocked();
    std::fprintf(out_, "overall    %s %3.0f%%  stage %d/%zu\n%s", Bar(OverallLocked(), 30).c_str(),
                 100 * OverallLocked(), stage_index_ + 1, plan_.size(), stage_line.c_str());
    std::fflush(out_);
    drawn_ = true;
    return;
  }
  const int quarter = total_ > 0 ? static_cast<int>(4 * done_ / total_) : 0;
  if (!force && quarter == last_quarter_) return;
  last_quarter_ = quarter;
  std::fprintf(out_, "%s  (overall %.0f%%)\n", stage_line.c_str(), 100 * OverallLocked());
  std::fflush(out_);
}

void ProgressReporter::StageSkip(const std::string& stage, const std::string& reason) {
  std::lock_guard lock(mutex_);
  ++stages_finished_;
  if (mode_ == ProgressMode::kJson) {
    EmitJsonLocked(nlohmann::json{{"event", "stage_skip"}, {"stage", stage}, {"reason", reason}}.dump());
  } else if (mode_ == ProgressMode::kText) {
    ClearLocked();
    std::fprintf(out_, "  %-10s skipped: %s\n", stage.c_str(), reason.c_str());
    std::fflush(out_);
  }
}

void ProgressReporter::StageDone(const std::string& stage, double wall_s) {
  std::lock_guard lock(mutex_);
  ++stages_finished_;
  done_ = total_;
  if (mode_ == ProgressMode::kJson) {
    EmitJsonLocked(nlohmann::json{{"event", "stage_done"}, {"stage", stage}, {"wall_s", std::round(wall_s * 100) / 100}}
                       .dump());
  } else if (mode_ == ProgressMode::kText) {
    ClearLocked();
    std::fprintf(out_, "  %-10s done in %.1f s (%lld %s)\n", stage.c_str(), wall_s, static_cast<long long>(total_),
                 unit_.c_str());
    std::fflush(out_);
  }
  total_ = done_ = 0;
}

void ProgressReporter::StageFail(const std::string& stage, const std::string& camera, std::int64_t frame,
                                 const std::string& message) {
  std::lock_guard lock(mutex_);
  if (mode_ == ProgressMode::kJson) {
    nlohmann::json j{{"event", "stage_fail"}, {"stage", stage}, {"message", message}};
    if (!camera.empty()) j["camera"] = camera;
    if (frame >= 0) j["frame"] = frame;
    EmitJsonLocked(j.dump());
  } else if (mode_ == ProgressMode::kText) {
    ClearLocked();
    std::fprintf(out_, "  %-10s FAILED\n", stage.c_str());
    std::fflush(out_);
  }
}

void ProgressReporter::Log(const std::string& message) {
  std::lock_guard lock(mutex_);
  if (mode_ == ProgressMode::kJson) {
    EmitJsonLocked(nlohmann::json{{"event", "log"}, {"stage", stage_}, {"message", message}}.dump());
  } else if (mode_ == ProgressMode::kText) {
    ClearLocked();
    std::fprintf(out_, "  %-10s %s\n", stage_.c_str(), message.c_str());
    std::fflush(out_);
    if (tty_ && total_ > 0) DrawLocked(true);
  }
}

void ProgressReporter::Done(double wall_s) {
  std::lock_guard lock(mutex_);
  if (mode_ == ProgressMode::kJson) {
    EmitJsonLocked(nlohmann::json{{"event", "done"}, {"wall_s", std::round(wall_s * 100) / 100}}.dump());
  } else if (mode_ == ProgressMode::kText) {
    ClearLocked();
    std::fprintf(out_, "run: finished in %.1f s\n", wall_s);
    std::fflush(out_);
  }
}

}  // namespace swimcap::processing::pipeline
