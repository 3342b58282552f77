// Stage "fields" (deinterlace): the picture of every camera at every frame set, i.e. the
// field timing picked, as an 8-bit BGR PNG at full frame size.
//
// Interlaced cameras in mode "bob": every frame through libavfilter's yadif/bwdif in
// send_field mode (processing/deinterlace Bobber), which gives each field a full-height
// picture at the field's own instant; the set's field (first or second in time) is kept.
// Mode "weave" and progressive cameras: the recorded frame as it is.
//
// Outputs in processed/fields/: <rig camera>/frame_NNNNNN.png (NNNNNN = frame set), and
// fields.csv: camera,set,frame,field (what was written; missing fields are not).
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/recording/take_reader.h"
#include "processing/deinterlace/deinterlace.h"
#include "processing/io/input_error.h"
#include "processing/pipeline/frame_decoder.h"
#include "processing/pipeline/pipeline_internal.h"
#include "processing/pipeline/worker_pool.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

}  // namespace

nlohmann::json FieldsOptionsJson(const StageContext& ctx) {
  const FieldsStageOptions& f = ctx.options->fields;
  return {{"mode", f.mode == FieldMode::kBob ? "bob" : "weave"}, {"filter", f.filter}};
}

std::vector<std::string> FieldsInputs(const StageContext& ctx) {
  std::vector<std::string> in;
  for (const TakeCamera& c : ctx.cameras) {
    for (const std::string& m : c.media_files) in.push_back(m);
    in.push_back(c.frames_csv);
  }
  return in;
}

nlohmann::json RunFields(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kFields);
  const FrameSetTable sets = ReadFrameSets((fs::path(ctx.StageDir(Stage::kTiming)) / "frame_sets.csv").string());
  // Per camera: media frame -> [(set, field)] within the range.
  const int n_cams = static_cast<int>(ctx.cameras.size());
  std::vector<std::map<std::int64_t, std::vector<std::pair<std::int64_t, int>>>> wanted(n_cams);
  std::int64_t total = 0;
  for (int c = 0; c < n_cams; ++c) {
    const auto col = std::find(sets.cameras.begin(), sets.cameras.end(), ctx.cameras[c].rig_name);
    if (col == sets.cameras.end())
      throw StageFailure("fields", ctx.cameras[c].rig_name, -1, "not in the timing stage's frame_sets.csv");
    const std::size_t k = static_cast<std::size_t>(col - sets.cameras.begin());
    for (const timing::FrameSet& s : sets.sets) {
      if (s.index < ctx.first_set || s.index > ctx.last_set) continue;
      const timing::FieldRef& ref = s.cameras[k];
      if (ref.frame < 0) continue;
      wanted[c][ref.frame].push_back({s.index, ref.field});
      ++total;
    }
    fs::create_directories(dir / ctx.cameras[c].rig_name);
  }
  ctx.progress->StageStart("fields", total, "fields");

  std::mutex csv_mutex;
  std::vector<std::string> csv_rows(n_cams);
  std::vector<std::int64_t> written(n_cams, 0);
  const FieldsStageOptions& options = ctx.options->fields;
  RunJobs(n_cams, options.workers, [&](int c) {
    const TakeCamera& cam = ctx.cameras[c];
    std::int64_t current_set = -1;
    try {
      FrameDecoder decoder(cam.node_dir, cam.camera);
      const bool bob = options.mode == FieldMode::kBob && decoder.interlaced();
      std::unique_ptr<ColourBobber> bobber;
      std::int64_t field_counter = 0;  // fields out of the bobber, in time order
      std::vector<std::int64_t> pushed_frames;  // media index of every frame pushed
      const std::int64_t last_needed = wanted[c].empty() ? -1 : wanted[c].rbegin()->first;
      std::string rows;
      const auto emit = [&](std::int64_t frame, int field, const cv::Mat& picture) {
        auto it = wanted[c].find(frame);
        if (it == wanted[c].end()) return;
        for (const auto& [set, f] : it->second) {
          if (f != field) continue;
          current_set = set;
          const std::string path = (dir / cam.rig_name / (FrameName(set) + ".png")).string();
          if (!cv::imwrite(path, picture, {cv::IMWRITE_PNG_COMPRESSION, 1}))
            throw InputError(path, "", "cannot write");
          rows += fmt::format("{},{},{},{}\n", cam.rig_name, set, frame, field);
          ++written[c];
          ctx.progress->Advance();
        }
      };
      cv::Mat bgr;
      std::int64_t index = -1;
      // One frame past the last one needed: the bob filter looks a frame ahead, so a part
      // of a split run ends with the same pictures as the whole run.
      while (index <= last_needed && decoder.Next(bgr, index)) {
        if (!bob) {
          emit(index, 0, bgr);
          if (!decoder.interlaced()) continue;
          emit(index, 1, bgr);  // weave: both fields of the set see the same frame
          continue;
        }
        if (!bobber)
          bobber = std::make_unique<ColourBobber>(options.filter, bgr.cols, bgr.rows, decoder.field_order());
        pushed_frames.push_back(index);
        for (const cv::Mat& f : bobber->Push(bgr)) {
          const std::int64_t n = field_counter++;
          emit(pushed_frames[static_cast<std::size_t>(n / 2)], static_cast<int>(n % 2), f);
        }
      }
      if (bobber) {
        for (const cv::Mat& f : bobber->Flush()) {
          const std::int64_t n = field_counter++;
          emit(pushed_frames[static_cast<std::size_t>(n / 2)], static_cast<int>(n % 2), f);
        }
      }
      std::lock_guard lock(csv_mutex);
      csv_rows[c] = std::move(rows);
    } catch (const StageFailure&) {
      throw;
    } catch (const std::exception& e) {
      throw StageFailure("fields", cam.rig_name, current_set, e.what());
    }
  });
  std::ofstream csv(dir / "fields.csv");
  csv << "camera,set,frame,field\n";
  for (const std::string& r : csv_rows) csv << r;
  if (!csv.flush()) throw InputError((dir / "fields.csv").string(), "", "write failed");
  nlohmann::json summary;
  summary["fields_written"] = nlohmann::json::object();
  for (int c = 0; c < n_cams; ++c) {
    summary["fields_written"][ctx.cameras[c].rig_name] = written[c];
  }
  return summary;
}

}  // namespace swimcap::processing::pipeline
