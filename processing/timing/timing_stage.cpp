#include "processing/timing/timing_stage.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "processing/io/input_error.h"

namespace swimcap::processing::timing {

namespace fs = std::filesystem;

void TimingStageOptions::Check() const {
  if (take_dir.empty() && timelines.empty()) throw OptionsError("take", "required");
  if (start.count() < 0) throw OptionsError("start", "must be >= 0");
  if (duration.count() < 0) throw OptionsError("duration", "must be >= 0");
  timing.Check();
}

namespace {

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  if (!out) throw InputError(path.string(), "", "cannot write");
  out << text;
  if (!out.flush()) throw InputError(path.string(), "", "write failed");
}

std::string CsvText(std::string s) {
  std::replace(s.begin(), s.end(), ',', ';');
  return s;
}

}  // namespace

TimingStageSummary RunTimingStage(const TimingStageOptions& options, std::FILE* log) {
  options.Check();
  TimingStageSummary summary;
  std::vector<CameraTimeline> all = options.timelines.empty() ? ReadTakeTimelines(options.take_dir) : options.timelines;
  if (options.cameras.empty()) {
    summary.cameras = std::move(all);
  } else {
    for (const std::string& name : options.cameras) {
      auto it = std::find_if(all.begin(), all.end(), [&](const CameraTimeline& t) { return t.name == name; });
      if (it == all.end()) throw InputError(options.take_dir, "cameras", fmt::format("no camera '{}' in the take", name));
      summary.cameras.push_back(*it);
    }
  }
  for (const auto& [name, delay] : options.delays) {
    auto it = std::find_if(summary.cameras.begin(), summary.cameras.end(),
                           [&](const CameraTimeline& t) { return t.name == name; });
    if (it == summary.cameras.end()) throw OptionsError("delay", fmt::format("no camera '{}' in the take", name));
    it->delay = delay;
  }
  summary.result = BuildFrameSets(summary.cameras, options.timing);
  if ((options.start.count() > 0 || options.duration.count() > 0) && !summary.result.sets.empty()) {
    const SessionTime from = summary.result.sets.front().instant + options.start;
    std::vector<FrameSet> kept;
    for (const FrameSet& s : summary.result.sets) {
      if (s.instant < from) continue;
      if (options.duration.count() > 0 && !(s.instant < from + options.duration)) break;
      kept.push_back(s);
      kept.back().index = static_cast<std::int64_t>(kept.size()) - 1;
    }
    if (kept.empty())
      throw OptionsError("start", fmt::format("{} ms is beyond the take's {} frame sets ({} ms)",
                                              ToMilliseconds(options.start), summary.result.sets.size(),
                                              ToMilliseconds(summary.result.sets.back().instant -
                                                             summary.result.sets.front().instant)));
    summary.result.sets = std::move(kept);
  }
  summary.report = FormatReport(summary.result);
  if (log) {
    for (const CameraTimingReport& r : summary.result.cameras)
      std::fprintf(log, "timing: %s: %lld fields, %lld dropped, clock %s\n", r.name.c_str(),
                   static_cast<long long>(r.fields), static_cast<long long>(r.dropped_frames), r.clock.c_str());
  }
  if (!options.out_dir.empty()) {
    const fs::path dir(options.out_dir);
    fs::create_directories(dir);
    WriteText(dir / "frame_sets.csv", FrameSetsCsv(summary.cameras, summary.result));
    WriteText(dir / "report.txt", summary.report);
    std::string cams =
        "camera,fields,dropped_frames,phase_ns,mean_abs_residual_ns,max_abs_residual_ns,missing_sets,displaced_sets,"
        "delay_ns,timestamp_late_mean_ns,timestamp_late_max_ns,clock\n";
    for (std::size_t i = 0; i < summary.result.cameras.size(); ++i) {
      const CameraTimingReport& r = summary.result.cameras[i];
      cams += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}\n", r.name, r.fields, r.dropped_frames, r.phase.count(),
                          r.mean_abs_residual.count(), r.max_abs_residual.count(), r.missing_sets, r.displaced_sets,
                          summary.cameras[i].delay.count(), r.timestamp_late_mean.count(),
                          r.timestamp_late_max.count(), CsvText(r.clock));
    }
    WriteText(dir / "cameras.csv", cams);
    std::string fields = "camera,frame,field,session_ns\n";
    for (const CameraTimeline& t : summary.cameras)
      for (const FieldTime& f : FieldTimes(t, options.timing))
        fields += fmt::format("{},{},{},{}\n", t.name, f.frame, f.field, f.time.ns());
    WriteText(dir / "field_times.csv", fields);
  }
  return summary;
}

}  // namespace swimcap::processing::timing
