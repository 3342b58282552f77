// Stage "fields" (deinterlace): processing/deinterlace RunDeinterlaceStage per camera, the
// picture of a camera at a frame set being the field timing picked, deinterlaced as [fields]
// says (bob: yadif/bwdif send_field, a full-height picture at the field's own instant;
// weave and progressive cameras: the frame as recorded).
//
// The segment stage decodes and deinterlaces the recordings itself in one pass (no
// intermediate pictures on disk); this stage writes only what is looked at: with
// [fields] pictures = "report" the frame sets and cameras of the report's overlays, with
// "all" every camera's picture of every frame set.
//
// Outputs in processed/fields/: <rig camera>/field_NNNNNN.png or frame_NNNNNN.png and
// <rig camera>/fields.csv (the deinterlace stage's layout, NNNNNN = picture number), and
// fields.csv: camera,set,frame,field,picture (picture = file under the stage folder; empty
// when not written).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>

#include <fmt/format.h>

#include "processing/deinterlace/media_source.h"
#include "processing/io/input_error.h"
#include "processing/pipeline/captured_log.h"
#include "processing/pipeline/stage_options.h"
#include "processing/pipeline/worker_pool.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;
namespace di = deinterlace;

bool Separated(const StageContext& ctx, bool interlaced) {
  return interlaced && ctx.options->fields.mode == FieldMode::kBob;
}

/// Cameras whose pictures this run writes.
std::vector<const TakeCamera*> FieldCameras(const StageContext& ctx) {
  if (ctx.options->fields.pictures == "all") {
    std::vector<const TakeCamera*> all;
    for (const TakeCamera& c : ctx.cameras) all.push_back(&c);
    return all;
  }
  return OverlayCameras(ctx);
}

}  // namespace

std::int64_t PictureNumber(const timing::FieldRef& ref, bool fields_separated) {
  return fields_separated ? 2 * ref.frame + ref.field : ref.frame;
}

di::DeinterlaceStageOptions DeinterlaceStageOptionsFor(const StageContext& ctx, const TakeCamera& camera,
                                                       std::set<std::int64_t> pictures) {
  const FieldsStageOptions& f = ctx.options->fields;
  di::DeinterlaceStageOptions o;
  o.input = camera.node_dir;
  o.cameras = {camera.camera};
  o.output_name = camera.rig_name;
  o.out_dir = ctx.StageDir(Stage::kFields);
  o.mode = f.mode == FieldMode::kWeave ? di::FieldMode::kWeave
           : f.filter == "bwdif"       ? di::FieldMode::kBwdif
                                       : di::FieldMode::kYadif;
  o.timing = TimingOptionsFor(ctx);
  o.pictures = std::move(pictures);
  o.Check();
  return o;
}

nlohmann::json FieldsOptionsJson(const StageContext& ctx) {
  const FieldsStageOptions& f = ctx.options->fields;
  nlohmann::json j = {{"mode", f.mode == FieldMode::kBob ? "bob" : "weave"}, {"filter", f.filter},
                      {"pictures", f.pictures}};
  if (f.pictures == "report") j["overlays"] = ctx.options->report.overlays;
  return j;
}

std::vector<std::string> FieldsInputs(const StageContext& ctx) {
  std::vector<std::string> in;
  for (const TakeCamera* c : FieldCameras(ctx)) {
    for (const std::string& m : c->media_files) in.push_back(m);
    in.push_back(c->frames_csv);
    in.insert(in.end(), c->part_files.begin(), c->part_files.end());
  }
  return in;
}

nlohmann::json RunFields(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kFields);
  fs::create_directories(dir);
  const FrameSetTable sets = ReadFrameSets((fs::path(ctx.StageDir(Stage::kTiming)) / "frame_sets.csv").string());
  std::set<std::int64_t> chosen;  // frame sets whose pictures are written
  if (ctx.options->fields.pictures == "all") {
    for (const timing::FrameSet& s : sets.sets) chosen.insert(s.index);
  } else {
    for (std::int64_t s : OverlaySets(sets, ctx.options->report.overlays)) chosen.insert(s);
  }
  const std::vector<const TakeCamera*> cameras = FieldCameras(ctx);
  struct Job {
    const TakeCamera* camera = nullptr;
    std::size_t column = 0;
    bool separated = false;
    std::set<std::int64_t> pictures;
    std::int64_t written = 0;
  };
  std::vector<Job> jobs;
  std::int64_t total = 0;
  for (const TakeCamera* c : cameras) {
    const auto col = std::find(sets.cameras.begin(), sets.cameras.end(), c->rig_name);
    if (col == sets.cameras.end())
      throw StageFailure("fields", c->rig_name, -1, "not in the timing stage's frame_sets.csv");
    Job job;
    job.camera = c;
    job.column = static_cast<std::size_t>(col - sets.cameras.begin());
    job.separated = Separated(ctx, di::MediaSource(c->node_dir, c->camera).interlaced());
    for (const timing::FrameSet& s : sets.sets) {
      const timing::FieldRef& ref = s.cameras[job.column];
      if (s.index < ctx.first_set || s.index > ctx.last_set || ref.frame < 0 || !chosen.count(s.index)) continue;
      job.pictures.insert(PictureNumber(ref, job.separated));
    }
    total += static_cast<std::int64_t>(job.pictures.size());
    jobs.push_back(std::move(job));
  }
  ctx.progress->StageStart("fields", total, "pictures");
  RunJobs(static_cast<int>(jobs.size()), ctx.options->fields.workers, [&](int j) {
    Job& job = jobs[static_cast<std::size_t>(j)];
    if (job.pictures.empty()) return;  // no chosen set in this part's range
    di::DeinterlaceStageOptions o = DeinterlaceStageOptionsFor(ctx, *job.camera, job.pictures);
    o.on_picture = [&] {
      ++job.written;
      ctx.progress->Advance();
    };
    try {
      di::RunDeinterlaceStage(o, nullptr);
    } catch (const std::exception& e) {
      // Pictures are written in increasing number: the first one missing names the set.
      std::int64_t set = -1;
      if (job.written < static_cast<std::int64_t>(job.pictures.size())) {
        const std::int64_t missing = *std::next(job.pictures.begin(), static_cast<std::ptrdiff_t>(job.written));
        for (const timing::FrameSet& s : sets.sets) {
          const timing::FieldRef& ref = s.cameras[job.column];
          if (ref.frame >= 0 && chosen.count(s.index) && PictureNumber(ref, job.separated) == missing) {
            set = s.index;
            break;
          }
        }
      }
      throw StageFailure("fields", job.camera->rig_name, set, e.what());
    }
  });
  std::ofstream csv(dir / "fields.csv");
  csv << "camera,set,frame,field,picture\n";
  nlohmann::json summary;
  summary["pictures_written"] = nlohmann::json::object();
  for (const Job& job : jobs) {
    for (const timing::FrameSet& s : sets.sets) {
      if (s.index < ctx.first_set || s.index > ctx.last_set) continue;
      const timing::FieldRef& ref = s.cameras[job.column];
      if (ref.frame < 0) continue;
      const std::int64_t number = PictureNumber(ref, job.separated);
      const std::string file = job.pictures.count(number) && chosen.count(s.index)
                                   ? fmt::format("{}/{}_{:06}.png", job.camera->rig_name,
                                                 job.separated ? "field" : "frame", number)
                                   : "";
      csv << fmt::format("{},{},{},{},{}\n", job.camera->rig_name, s.index, ref.frame, ref.field, file);
    }
    summary["pictures_written"][job.camera->rig_name] = job.written;
  }
  if (!csv.flush()) throw InputError((dir / "fields.csv").string(), "", "write failed");
  return summary;
}

}  // namespace swimcap::processing::pipeline
