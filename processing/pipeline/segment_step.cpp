// Stage "segment": silhouettes of every camera at every frame set, through processing/
// segment RunSegmentStage per camera (cameras in parallel, [segment] workers).
//
// Per camera the background model (frozen MOG2 + foam + bottom-camera brightness rule, or
// plain difference for IR) is learned on the empty take's same camera and applied to the
// field each frame set uses. Interlaced cameras are segmented field-native by default
// ([segment] field_native): each field is its own half-height picture (its frame rows; no
// bob, a model per field parity) and its mask is carved with that field's camera model;
// otherwise the pictures are deinterlaced the way [fields] says (bob or weave). The
// recording is decoded once, in memory, and only the fields the frame sets use are
// segmented (a field two sets share is segmented once).
//
// Outputs in processed/segment/: <rig camera>/frame_NNNNNN.png (0/255, NNNNNN = frame set,
// the layout the hull stage reads; half height for a field-native field), fields.csv:
// camera,frame,field (frame = frame set; field top, bottom or frame: the field the mask
// holds, the hull stage's field table), <rig camera>.area.csv (the segment stage's table:
// output = frame set, picture, frame, field, area_px) and areas.csv: camera,set,area_px
// (-1: the camera had no field in that set; its mask is then a full frame all inside, so
// it does not carve that set).
#include <algorithm>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "processing/deinterlace/deinterlace.h"
#include "processing/deinterlace/media_source.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/pipeline/stage_options.h"
#include "processing/pipeline/worker_pool.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

segment::SegmentOptions SegmentOptionsOf(const StageContext& ctx, const std::string& rig_name) {
  const SegmentStageOptions& s = ctx.options->segment;
  segment::SegmentOptions o;
  auto it = s.modes.find(rig_name);
  o.mode = it != s.modes.end() ? segment::ParseCameraMode(it->second) : segment::ModeFromCameraName(rig_name);
  o.var_threshold = s.var_threshold;
  o.closing_radius = s.closing_radius;
  o.min_blob_area = s.min_blob_area;
  o.edge_refine = s.edge_refine;
  o.Check();
  return o;
}

/// The hull stage's field table names (processing/hull/hull_stage.h field_table).
const char* FieldTableName(Field field) {
  return field == Field::kTop ? "top" : field == Field::kBottom ? "bottom" : "frame";
}

std::vector<TakeCamera> EmptyCameras(const StageContext& ctx) {
  return ListTakeCameras(ctx.options->take.empty, ctx.options->take, &ctx.rig);
}

std::size_t Column(const FrameSetTable& sets, const std::string& rig_name) {
  const auto col = std::find(sets.cameras.begin(), sets.cameras.end(), rig_name);
  if (col == sets.cameras.end()) throw StageFailure("segment", rig_name, -1, "not in the timing stage's frame_sets.csv");
  return static_cast<std::size_t>(col - sets.cameras.begin());
}

}  // namespace

bool SegmentsFieldNative(const StageContext& ctx, capture::FieldOrder order) {
  return ctx.options->segment.field_native &&
         (order == capture::FieldOrder::kBottomFirst || order == capture::FieldOrder::kTopFirst);
}

Field MaskField(const timing::FieldRef& ref, capture::FieldOrder order, bool field_native) {
  if (!field_native || ref.frame < 0) return Field::kFrame;
  const std::pair<Field, Field> fields = deinterlace::FieldsInTimeOrder(order);
  return ref.field == 0 ? fields.first : fields.second;
}

cv::Mat FieldMaskToFrame(const cv::Mat& mask, Field field, int height) {
  if (field == Field::kFrame || mask.empty()) return mask;
  const int offset = field == Field::kBottom ? 1 : 0;
  cv::Mat frame(height, mask.cols, mask.type());
  for (int y = 0; y < height; ++y) {
    const int r = std::clamp(std::max(0, y - offset) / 2, 0, mask.rows - 1);
    mask.row(r).copyTo(frame.row(y));
  }
  return frame;
}

segment::SegmentStageOptions SegmentStageOptionsFor(const StageContext& ctx, const TakeCamera& camera,
                                                    const TakeCamera& empty, capture::FieldOrder order,
                                                    const FrameSetTable& sets) {
  const bool interlaced = order == capture::FieldOrder::kBottomFirst || order == capture::FieldOrder::kTopFirst;
  const bool native = SegmentsFieldNative(ctx, order);
  const bool bob = !native && interlaced && ctx.options->fields.mode == FieldMode::kBob;
  segment::SegmentStageOptions o;
  o.input = camera.node_dir;
  o.camera = camera.camera;
  o.output_name = camera.rig_name;
  o.background = empty.node_dir;
  o.background_camera = empty.camera;
  o.out_dir = ctx.StageDir(Stage::kSegment);
  o.segment = SegmentOptionsOf(ctx, camera.rig_name);
  o.mode_from_name = false;
  o.max_learn = ctx.options->segment.empty_frames;
  o.pictures = native ? segment::Pictures::kFields : bob ? segment::Pictures::kBob : segment::Pictures::kFrames;
  o.bob_filter = ctx.options->fields.filter;
  const std::size_t k = Column(sets, camera.rig_name);
  for (const timing::FrameSet& s : sets.sets) {
    if (s.index < ctx.first_set || s.index > ctx.last_set || s.cameras[k].frame < 0) continue;
    o.select[PictureNumber(s.cameras[k], bob || native)].push_back(s.index);
  }
  o.Check();
  return o;
}

nlohmann::json SegmentOptionsJson(const StageContext& ctx) {
  const SegmentStageOptions& s = ctx.options->segment;
  nlohmann::json modes = nlohmann::json::object();
  for (const TakeCamera& c : ctx.cameras) modes[c.rig_name] = segment::CameraModeName(SegmentOptionsOf(ctx, c.rig_name).mode);
  return {{"field_native", s.field_native}, {"empty_frames", s.empty_frames}, {"var_threshold", s.var_threshold}, {"closing_radius", s.closing_radius},
          {"min_blob_area", s.min_blob_area}, {"edge_refine", s.edge_refine}, {"modes", modes},
          {"empty", ctx.options->take.empty}, {"fields_mode", ctx.options->fields.mode == FieldMode::kBob ? "bob" : "weave"},
          {"fields_filter", ctx.options->fields.filter}};
}

std::vector<std::string> SegmentInputs(const StageContext& ctx) {
  std::vector<std::string> in;
  for (const TakeCamera& c : ctx.cameras) {  // the take's recordings (read here, not from fields)
    for (const std::string& m : c.media_files) in.push_back(m);
    in.push_back(c.frames_csv);
    in.insert(in.end(), c.part_files.begin(), c.part_files.end());
  }
  for (const TakeCamera& c : EmptyCameras(ctx)) {
    for (const std::string& m : c.media_files) in.push_back(m);
    in.push_back(c.frames_csv);
    in.insert(in.end(), c.part_files.begin(), c.part_files.end());
  }
  return in;
}

nlohmann::json RunSegment(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kSegment);
  fs::create_directories(dir);
  const std::vector<TakeCamera> empties = EmptyCameras(ctx);
  const FrameSetTable sets = ReadFrameSets((fs::path(ctx.StageDir(Stage::kTiming)) / "frame_sets.csv").string());
  const int n_cams = static_cast<int>(ctx.cameras.size());
  struct Job {
    segment::SegmentStageOptions options;
    std::vector<std::int64_t> sets;       ///< frame sets with a field, sorted
    std::vector<std::int64_t> abstained;  ///< frame sets without one
    std::int64_t done = 0;                ///< masks written so far
    capture::FieldOrder order = capture::FieldOrder::kProgressive;
    segment::SegmentStageSummary summary;
  };
  std::vector<Job> jobs(static_cast<std::size_t>(n_cams));
  std::int64_t total = 0;
  for (int c = 0; c < n_cams; ++c) {
    const TakeCamera& cam = ctx.cameras[static_cast<std::size_t>(c)];
    const TakeCamera* empty = nullptr;
    for (const TakeCamera& e : empties)
      if (e.rig_name == cam.rig_name) empty = &e;
    if (empty == nullptr)
      throw StageFailure("segment", cam.rig_name, -1,
                         "the empty take " + ctx.options->take.empty + " has no camera '" + cam.rig_name + "'");
    Job& job = jobs[static_cast<std::size_t>(c)];
    try {
      job.order = deinterlace::MediaSource(cam.node_dir, cam.camera).field_order();
      job.options = SegmentStageOptionsFor(ctx, cam, *empty, job.order, sets);
    } catch (const std::exception& e) {
      throw StageFailure("segment", cam.rig_name, -1, e.what());
    }
    const std::size_t k = Column(sets, cam.rig_name);
    for (const timing::FrameSet& s : sets.sets) {
      if (s.index < ctx.first_set || s.index > ctx.last_set) continue;
      (s.cameras[k].frame < 0 ? job.abstained : job.sets).push_back(s.index);
    }
    total += static_cast<std::int64_t>(job.sets.size());
  }
  ctx.progress->StageStart("segment", total, "masks");

  RunJobs(n_cams, ctx.options->segment.workers, [&](int c) {
    const TakeCamera& cam = ctx.cameras[static_cast<std::size_t>(c)];
    Job& job = jobs[static_cast<std::size_t>(c)];
    job.options.on_mask = [&](std::int64_t) {
      ++job.done;
      ctx.progress->Advance();
    };
    try {
      if (!job.options.select.empty()) job.summary = segment::RunSegmentStage(job.options, nullptr);
      // No field in a set (a drop): the mask is all inside, so the camera does not carve it
      // (the hull stage needs every camera's every frame).
      const CameraModel* model = ctx.rig.Find(cam.rig_name);
      const cv::Mat full(model->intrinsics.height, model->intrinsics.width, CV_8UC1, cv::Scalar(255));
      fs::create_directories(dir / cam.rig_name);
      for (std::int64_t set : job.abstained) {
        const std::string out_path = (dir / cam.rig_name / (FrameName(set) + ".png")).string();
        if (!cv::imwrite(out_path, full)) throw InputError(out_path, "", "cannot write");
      }
    } catch (const std::exception& e) {
      // Masks are written in frame-set order: the first one missing names the set.
      const std::int64_t set = job.done < static_cast<std::int64_t>(job.sets.size())
                                   ? job.sets[static_cast<std::size_t>(job.done)]
                                   : -1;
      throw StageFailure("segment", cam.rig_name, set, e.what());
    }
  });

  // fields.csv: the field each mask holds (the hull stage's field table).
  {
    std::string table = "camera,frame,field\n";
    for (int c = 0; c < n_cams; ++c) {
      const TakeCamera& cam = ctx.cameras[static_cast<std::size_t>(c)];
      const Job& job = jobs[static_cast<std::size_t>(c)];
      const bool native = job.options.pictures == segment::Pictures::kFields;
      const std::size_t k = Column(sets, cam.rig_name);
      for (const timing::FrameSet& s : sets.sets) {
        if (s.index < ctx.first_set || s.index > ctx.last_set) continue;
        table += fmt::format("{},{},{}\n", cam.rig_name, s.index, FieldTableName(MaskField(s.cameras[k], job.order, native)));
      }
    }
    std::ofstream out(dir / "fields.csv");
    out << table;
    if (!out.flush()) throw InputError((dir / "fields.csv").string(), "", "write failed");
  }

  // areas.csv from the per-camera tables, camera by camera in set order.
  std::ofstream csv(dir / "areas.csv");
  csv << "camera,set,area_px\n";
  nlohmann::json summary;
  summary["cameras"] = nlohmann::json::array();
  for (int c = 0; c < n_cams; ++c) {
    const TakeCamera& cam = ctx.cameras[static_cast<std::size_t>(c)];
    const Job& job = jobs[static_cast<std::size_t>(c)];
    std::map<std::int64_t, std::int64_t> area;  // set -> px
    if (!job.options.select.empty()) {
      const std::string path = (dir / (cam.rig_name + ".area.csv")).string();
      const CsvTable t = ReadCsvFile(path, {"output", "picture", "frame", "field", "area_px"});
      for (const CsvRecord& r : t.records) area[std::stoll(t.Text(r, 0))] = std::stoll(t.Text(r, 4));
    }
    for (std::int64_t set : job.abstained) area[set] = -1;
    for (const auto& [set, px] : area) csv << fmt::format("{},{},{}\n", cam.rig_name, set, px);
    summary["cameras"].push_back({{"camera", cam.rig_name},
                                  {"mode", segment::CameraModeName(job.options.segment.mode)},
                                  {"pictures", segment::PicturesName(job.options.pictures)},
                                  {"empty_pictures_learned", job.summary.learned},
                                  {"sets_without_field", job.abstained.size()},
                                  {"mean_area_px", job.summary.mean_area_px}});
  }
  if (!csv.flush()) throw InputError((dir / "areas.csv").string(), "", "write failed");
  return summary;
}

}  // namespace swimcap::processing::pipeline
