// Stage "segment": silhouettes of every camera at every frame set.
//
// Per camera a background model (processing/segment Segmenter: frozen MOG2 + foam +
// bottom-camera brightness rule, or plain difference for IR) is learned on the empty take
// (the same camera, deinterlaced the same way as the fields stage does), frozen, and
// applied to the fields stage's pictures.
//
// Outputs in processed/segment/: <rig camera>/frame_NNNNNN.png (0/255, the layout the hull
// stage reads) and areas.csv: camera,set,area_px (-1: the camera had no field in that set;
// its mask is then all inside, so it does not carve that set).
#include <filesystem>
#include <fstream>
#include <mutex>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "processing/deinterlace/deinterlace.h"
#include "processing/io/input_error.h"
#include "processing/pipeline/frame_decoder.h"
#include "processing/pipeline/pipeline_internal.h"
#include "processing/pipeline/worker_pool.h"
#include "processing/segment/segmenter.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

segment::SegmentOptions SegmentOptionsFor(const StageContext& ctx, const std::string& rig_name) {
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

std::vector<TakeCamera> EmptyCameras(const StageContext& ctx) {
  return ListTakeCameras(ctx.options->take.empty, ctx.options->take, &ctx.rig);
}

/// Learns `segmenter` on up to `limit` pictures of the empty take's camera, spread evenly,
/// deinterlaced like the take.
int Learn(segment::Segmenter& segmenter, const TakeCamera& empty, const FieldsStageOptions& fields, int limit) {
  FrameDecoder decoder(empty.node_dir, empty.camera);
  const bool bob = fields.mode == FieldMode::kBob && decoder.interlaced();
  const std::int64_t pictures = decoder.frames() * (bob ? 2 : 1);
  const double step = std::max(1.0, static_cast<double>(pictures) / limit);
  double next = 0;
  std::int64_t n = 0;
  int learned = 0;
  const auto offer = [&](const cv::Mat& picture) {
    if (static_cast<double>(n++) + 1e-9 >= next && learned < limit) {
      segmenter.Learn(picture);
      ++learned;
      next += step;
    }
  };
  std::unique_ptr<ColourBobber> bobber;
  cv::Mat bgr;
  std::int64_t index = 0;
  while (decoder.Next(bgr, index)) {
    if (!bob) {
      offer(bgr);
      continue;
    }
    if (!bobber)
      bobber = std::make_unique<ColourBobber>(fields.filter, bgr.cols, bgr.rows, decoder.field_order());
    for (const cv::Mat& f : bobber->Push(bgr)) offer(f);
  }
  if (bobber)
    for (const cv::Mat& f : bobber->Flush()) offer(f);
  if (learned == 0) throw InputError(empty.node_dir, "camera " + empty.camera, "the empty take has no frames");
  segmenter.Freeze();
  return learned;
}

}  // namespace

nlohmann::json SegmentOptionsJson(const StageContext& ctx) {
  const SegmentStageOptions& s = ctx.options->segment;
  nlohmann::json modes = nlohmann::json::object();
  for (const TakeCamera& c : ctx.cameras)
    modes[c.rig_name] = segment::CameraModeName(SegmentOptionsFor(ctx, c.rig_name).mode);
  return {{"empty_frames", s.empty_frames}, {"var_threshold", s.var_threshold}, {"closing_radius", s.closing_radius},
          {"min_blob_area", s.min_blob_area}, {"edge_refine", s.edge_refine}, {"modes", modes},
          {"empty", ctx.options->take.empty}, {"fields_mode", ctx.options->fields.mode == FieldMode::kBob ? "bob" : "weave"},
          {"fields_filter", ctx.options->fields.filter}};
}

std::vector<std::string> SegmentInputs(const StageContext& ctx) {
  std::vector<std::string> in;
  for (const TakeCamera& c : EmptyCameras(ctx)) {
    for (const std::string& m : c.media_files) in.push_back(m);
    in.push_back(c.frames_csv);
  }
  return in;
}

nlohmann::json RunSegment(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kSegment);
  const fs::path fields_dir = ctx.StageDir(Stage::kFields);
  const std::vector<TakeCamera> empties = EmptyCameras(ctx);
  const int n_cams = static_cast<int>(ctx.cameras.size());
  // Pictures to segment: what the fields stage wrote (fields.csv), within the range.
  std::vector<std::vector<std::int64_t>> sets(n_cams);
  {
    std::ifstream in(fields_dir / "fields.csv");
    if (!in) throw InputError((fields_dir / "fields.csv").string(), "", "cannot read");
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      const auto comma = line.find(',');
      if (comma == std::string::npos) continue;
      const std::string cam = line.substr(0, comma);
      const std::int64_t set = std::stoll(line.substr(comma + 1));
      if (set < ctx.first_set || set > ctx.last_set) continue;
      for (int c = 0; c < n_cams; ++c)
        if (ctx.cameras[c].rig_name == cam) sets[c].push_back(set);
    }
  }
  // Frame sets where a camera has no field (a drop): its mask is all inside, so that
  // camera does not carve that set (the hull stage needs every camera's every frame).
  std::vector<std::int64_t> all_sets;
  for (const timing::FrameSet& s :
       ReadFrameSets((fs::path(ctx.StageDir(Stage::kTiming)) / "frame_sets.csv").string()).sets)
    if (s.index >= ctx.first_set && s.index <= ctx.last_set) all_sets.push_back(s.index);
  std::int64_t total = 0;
  for (int c = 0; c < n_cams; ++c) {
    std::sort(sets[c].begin(), sets[c].end());
    total += static_cast<std::int64_t>(sets[c].size());
    fs::create_directories(dir / ctx.cameras[c].rig_name);
  }
  ctx.progress->StageStart("segment", total, "masks");

  std::vector<std::string> rows(n_cams);
  std::vector<int> learned(n_cams, 0);
  std::vector<double> mean_area(n_cams, 0);
  std::vector<int> abstained(n_cams, 0);
  RunJobs(n_cams, ctx.options->segment.workers, [&](int c) {
    const TakeCamera& cam = ctx.cameras[c];
    std::int64_t current = -1;
    try {
      const TakeCamera* empty = nullptr;
      for (const TakeCamera& e : empties)
        if (e.rig_name == cam.rig_name) empty = &e;
      if (empty == nullptr)
        throw InputError(ctx.options->take.empty, "", "the empty take has no camera '" + cam.rig_name + "'");
      segment::Segmenter segmenter(SegmentOptionsFor(ctx, cam.rig_name));
      learned[c] = Learn(segmenter, *empty, ctx.options->fields, ctx.options->segment.empty_frames);
      std::string out;
      double area_sum = 0;
      for (std::int64_t set : sets[c]) {
        current = set;
        const std::string in_path = (fields_dir / cam.rig_name / (FrameName(set) + ".png")).string();
        const cv::Mat picture = cv::imread(in_path, cv::IMREAD_COLOR);
        if (picture.empty()) throw InputError(in_path, "", "cannot read the picture");
        const cv::Mat mask = segmenter.Apply(picture);
        const std::string out_path = (dir / cam.rig_name / (FrameName(set) + ".png")).string();
        if (!cv::imwrite(out_path, mask, {cv::IMWRITE_PNG_COMPRESSION, 1})) throw InputError(out_path, "", "cannot write");
        const int area = cv::countNonZero(mask);
        area_sum += area;
        out += fmt::format("{},{},{}\n", cam.rig_name, set, area);
        ctx.progress->Advance();
      }
      const CameraModel* model = ctx.rig.Find(cam.rig_name);
      for (std::int64_t set : all_sets) {
        if (std::binary_search(sets[c].begin(), sets[c].end(), set)) continue;
        current = set;
        const cv::Mat full(model->intrinsics.height, model->intrinsics.width, CV_8UC1, cv::Scalar(255));
        const std::string out_path = (dir / cam.rig_name / (FrameName(set) + ".png")).string();
        if (!cv::imwrite(out_path, full)) throw InputError(out_path, "", "cannot write");
        out += fmt::format("{},{},-1\n", cam.rig_name, set);
        ++abstained[c];
      }
      rows[c] = std::move(out);
      mean_area[c] = sets[c].empty() ? 0 : area_sum / static_cast<double>(sets[c].size());
    } catch (const StageFailure&) {
      throw;
    } catch (const std::exception& e) {
      throw StageFailure("segment", cam.rig_name, current, e.what());
    }
  });
  std::ofstream csv(dir / "areas.csv");
  csv << "camera,set,area_px\n";
  for (const std::string& r : rows) csv << r;
  if (!csv.flush()) throw InputError((dir / "areas.csv").string(), "", "write failed");
  nlohmann::json summary;
  summary["cameras"] = nlohmann::json::array();
  for (int c = 0; c < n_cams; ++c)
    summary["cameras"].push_back({{"camera", ctx.cameras[c].rig_name},
                                  {"mode", segment::CameraModeName(SegmentOptionsFor(ctx, ctx.cameras[c].rig_name).mode)},
                                  {"empty_pictures_learned", learned[c]},
                                  {"sets_without_field", abstained[c]},
                                  {"mean_area_px", mean_area[c]}});
  return summary;
}

}  // namespace swimcap::processing::pipeline
