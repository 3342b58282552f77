// Stage "evaluate" (only with [truth]): the take's results against the simulator's ground
// truth.
//
// Outputs in processed/evaluate/:
//   timing_errors.csv  camera,node,fields,mean_ms,sd_ms,max_abs_ms,sync_ms
//       per camera: recorded (refitted) session time of each field minus its true instant.
//       mean_ms includes the delivery latency every timestamp carries (host time stamped on
//       arrival); sync_ms = mean_ms minus the mean over all cameras: the misalignment
//       between cameras that matters for carving (0 = perfectly synchronized).
//   nodes.csv          node,cameras,clock_offset_error_ms   mean sync_ms of the node's cameras
//   iou.csv            set,camera,iou       our silhouette vs the true one (every iou_every-th set;
//                      a field-native mask against the true silhouette's rows of that field)
//   volume.csv         set,hull_m3,true_m3,error_pct   hull volume vs the true body inside
//                      the carving volume (the hull over-approximates: few views)
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "capture/sim/world.h"
#include "processing/hull/carver.h"
#include "processing/hull/hull_stage.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline_internal.h"
#include "processing/pipeline/truth.h"
#include "processing/pipeline/worker_pool.h"
#include "processing/segment/segmenter.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

struct Stats {
  double sum = 0, sum2 = 0, max_abs = 0;
  std::int64_t n = 0;
  void Add(double v) {
    sum += v, sum2 += v * v, ++n;
    max_abs = std::max(max_abs, std::abs(v));
  }
  double Mean() const { return n ? sum / static_cast<double>(n) : 0; }
  double Sd() const {
    if (n < 2) return 0;
    const double m = Mean();
    return std::sqrt(std::max(0.0, sum2 / static_cast<double>(n) - m * m));
  }
};

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out.flush()) throw InputError(path.string(), "", "write failed");
}

/// True body volume inside `volume` at scene time t: voxel centres on a 5 mm grid over
/// the body's bounds that lie in a primitive.
double TrueVolume(const body::PosedPrimitives& body, const Eigen::AlignedBox3d& volume) {
  const double h = 0.005;
  Eigen::AlignedBox3d box;
  for (const auto& c : body.capsules) {
    box.extend(c.a_in_world - Eigen::Vector3d::Constant(c.radius));
    box.extend(c.a_in_world + Eigen::Vector3d::Constant(c.radius));
    box.extend(c.b_in_world - Eigen::Vector3d::Constant(c.radius));
    box.extend(c.b_in_world + Eigen::Vector3d::Constant(c.radius));
  }
  for (const auto& e : body.ellipsoids) {
    const double r = e.radii.maxCoeff();
    box.extend(e.centre_in_world - Eigen::Vector3d::Constant(r));
    box.extend(e.centre_in_world + Eigen::Vector3d::Constant(r));
  }
  box = box.intersection(volume);
  if (box.isEmpty()) return 0;
  std::int64_t inside = 0;
  for (double z = box.min().z() + h / 2; z < box.max().z(); z += h)
    for (double y = box.min().y() + h / 2; y < box.max().y(); y += h)
      for (double x = box.min().x() + h / 2; x < box.max().x(); x += h)
        if (body.Contains(Eigen::Vector3d(x, y, z))) ++inside;
  return static_cast<double>(inside) * h * h * h;
}

}  // namespace

nlohmann::json EvaluateOptionsJson(const StageContext& ctx) {
  return {{"iou_every", ctx.options->truth.iou_every}, {"motion", ctx.options->truth.motion}};
}

std::vector<std::string> EvaluateInputs(const StageContext& ctx) { return {ctx.options->take.rig}; }

nlohmann::json RunEvaluate(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kEvaluate);
  const fs::path timing_dir = ctx.StageDir(Stage::kTiming), truth_dir = ctx.StageDir(Stage::kTruth);
  const FrameSetTable sets = ReadFrameSets((timing_dir / "frame_sets.csv").string());
  const int every = ctx.options->truth.iou_every;
  std::vector<const timing::FrameSet*> sampled;
  for (const timing::FrameSet& s : sets.sets)
    if (s.index >= ctx.first_set && s.index <= ctx.last_set && (s.index - ctx.first_set) % every == 0)
      sampled.push_back(&s);
  ctx.progress->StageStart("evaluate", static_cast<std::int64_t>(1 + sampled.size()), "sets");
  nlohmann::json summary;

  // 1. Timing: refitted field times against the true instants.
  std::map<std::pair<std::string, std::int64_t>, std::array<std::int64_t, 2>> recorded, truth;
  {
    const CsvTable t = ReadCsvFile((timing_dir / "field_times.csv").string(), {"camera", "frame", "field", "session_ns"});
    for (const CsvRecord& r : t.records)
      recorded[{t.Text(r, 0), std::stoll(t.Text(r, 1))}][std::stoi(t.Text(r, 2))] = std::stoll(t.Text(r, 3));
    const CsvTable u =
        ReadCsvFile((truth_dir / "field_truth.csv").string(), {"camera", "frame", "field", "true_ns", "scene_time_ns"});
    for (const CsvRecord& r : u.records)
      truth[{u.Text(r, 0), std::stoll(u.Text(r, 1))}][std::stoi(u.Text(r, 2))] = std::stoll(u.Text(r, 3));
  }
  std::map<std::string, Stats> per_camera;
  for (const auto& [key, times] : recorded) {
    auto it = truth.find(key);
    if (it == truth.end()) continue;
    for (int f = 0; f < 2; ++f)
      if (times[f] != 0 && it->second[f] != 0) per_camera[key.first].Add(static_cast<double>(times[f] - it->second[f]) * 1e-6);
  }
  double all_mean = 0;
  for (const auto& [cam, st] : per_camera) all_mean += st.Mean();
  if (!per_camera.empty()) all_mean /= static_cast<double>(per_camera.size());
  std::string timing_csv = "camera,node,fields,mean_ms,sd_ms,max_abs_ms,sync_ms\n";
  std::map<std::string, Stats> per_node;
  summary["cameras"] = nlohmann::json::array();
  double max_sync = 0;
  for (const TakeCamera& c : ctx.cameras) {
    const Stats& st = per_camera[c.rig_name];
    const double sync = st.Mean() - all_mean;
    max_sync = std::max(max_sync, std::abs(sync));
    per_node[c.node].Add(sync);
    timing_csv += fmt::format("{},{},{},{:.4f},{:.4f},{:.4f},{:.4f}\n", c.rig_name, c.node, st.n, st.Mean(), st.Sd(),
                              st.max_abs, sync);
    summary["cameras"].push_back({{"camera", c.rig_name}, {"node", c.node}, {"latency_ms", st.Mean()},
                                  {"jitter_sd_ms", st.Sd()}, {"sync_ms", sync}});
  }
  WriteText(dir / "timing_errors.csv", timing_csv);
  std::string nodes_csv = "node,cameras,clock_offset_error_ms\n";
  summary["nodes"] = nlohmann::json::array();
  for (const auto& [node, st] : per_node) {
    nodes_csv += fmt::format("{},{},{:.4f}\n", node, st.n, st.Mean());
    summary["nodes"].push_back({{"node", node}, {"clock_offset_error_ms", st.Mean()}});
  }
  WriteText(dir / "nodes.csv", nodes_csv);
  summary["max_abs_sync_ms"] = max_sync;
  ctx.progress->Advance();

  // 2. Silhouette IoU and hull volume on every iou_every-th set.
  std::map<std::int64_t, std::int64_t> scene_of;
  {
    const CsvTable t = ReadCsvFile((truth_dir / "set_times.csv").string(), {"set", "instant_ns", "scene_time_ns", "latency_ns"});
    for (const CsvRecord& r : t.records) scene_of[std::stoll(t.Text(r, 0))] = std::stoll(t.Text(r, 2));
  }
  std::map<std::pair<std::string, std::int64_t>, std::int64_t> field_scene;
  {
    const CsvTable u =
        ReadCsvFile((truth_dir / "field_truth.csv").string(), {"camera", "frame", "field", "true_ns", "scene_time_ns"});
    for (const CsvRecord& r : u.records)
      field_scene[{u.Text(r, 0), std::stoll(u.Text(r, 1)) * 2 + std::stoll(u.Text(r, 2))}] = std::stoll(u.Text(r, 4));
  }
  std::map<std::int64_t, double> hull_volume;
  {
    const fs::path hull_csv = fs::path(ctx.StageDir(Stage::kHull)) / "hull.csv";
    std::ifstream in(hull_csv);
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::stringstream ss(line);
      std::string frame, voxels, volume;
      std::getline(ss, frame, ',');
      std::getline(ss, voxels, ',');
      std::getline(ss, volume, ',');
      if (!frame.empty() && !volume.empty()) hull_volume[std::stoll(frame)] = std::stod(volume);
    }
  }
  auto motion = sim::MakeMotion(ctx.options->truth.motion, ctx.rig.volume.value_or(hull::ReferenceVolume()),
                                Duration(ReadTruthStageMotionOffset(truth_dir.string())));
  if (!motion) throw StageFailure("evaluate", "", -1, motion.error().message);
  const sim::Scene scene{sim::SceneOptions{}};
  std::vector<std::unique_ptr<sim::Renderer>> renderers;
  for (const TakeCamera& c : ctx.cameras) renderers.push_back(std::make_unique<sim::Renderer>(*ctx.rig.Find(c.rig_name)));
  const Eigen::AlignedBox3d volume = ctx.rig.volume.value_or(hull::ReferenceVolume());

  struct Row {
    std::string iou;
    std::string volume;
    std::vector<double> ious;
    double error_pct = NAN;
  };
  std::vector<Row> rows(sampled.size());
  const fs::path seg_dir = ctx.StageDir(Stage::kSegment);
  // The field each mask holds (segment/fields.csv; none: full frames).
  hull::FieldTable mask_fields;
  if (fs::exists(seg_dir / "fields.csv")) mask_fields = hull::ReadFieldTable((seg_dir / "fields.csv").string());
  RunJobs(static_cast<int>(sampled.size()), 2, [&](int i) {
    const timing::FrameSet& s = *sampled[static_cast<std::size_t>(i)];
    Row& row = rows[static_cast<std::size_t>(i)];
    for (std::size_t k = 0; k < sets.cameras.size(); ++k) {
      const timing::FieldRef& ref = s.cameras[k];
      if (ref.frame < 0) continue;
      const std::string& cam = sets.cameras[k];
      std::size_t c = 0;
      while (c < ctx.cameras.size() && ctx.cameras[c].rig_name != cam) ++c;
      if (c == ctx.cameras.size()) continue;
      auto it = field_scene.find({cam, ref.frame * 2 + ref.field});
      if (it == field_scene.end()) continue;
      sim::WorldState state;
      state.scene_time = Duration(it->second);
      state.body = (*motion)->Pose(state.scene_time);
      sim::RenderTarget target;
      auto mf = mask_fields.find({cam, static_cast<int>(s.index)});
      const Field field = mf != mask_fields.end() ? mf->second : Field::kFrame;
      renderers[c]->Render(scene, state, field, &target);
      const cv::Mat truth_mask = hull::FieldRows(sim::SilhouetteFromCoverage(target.coverage), field);
      const std::string path = (seg_dir / cam / (FrameName(s.index) + ".png")).string();
      const cv::Mat ours = cv::imread(path, cv::IMREAD_GRAYSCALE);
      if (ours.empty()) throw StageFailure("evaluate", cam, s.index, path + ": cannot read the silhouette");
      const double iou = segment::MaskIoU(ours, truth_mask);
      row.ious.push_back(iou);
      row.iou += fmt::format("{},{},{:.4f}\n", s.index, cam, iou);
    }
    auto hv = hull_volume.find(s.index);
    if (hv != hull_volume.end()) {
      const double true_m3 = TrueVolume((*motion)->Pose(Duration(scene_of[s.index])), volume);
      row.error_pct = true_m3 > 0 ? 100.0 * (hv->second - true_m3) / true_m3 : NAN;
      row.volume = fmt::format("{},{:.6f},{:.6f},{:.2f}\n", s.index, hv->second, true_m3, row.error_pct);
    }
    ctx.progress->Advance();
  });
  std::string iou_csv = "set,camera,iou\n", volume_csv = "set,hull_m3,true_m3,error_pct\n";
  Stats iou_stats, volume_stats;
  double iou_min = 1;
  for (const Row& r : rows) {
    iou_csv += r.iou;
    volume_csv += r.volume;
    for (double v : r.ious) iou_stats.Add(v), iou_min = std::min(iou_min, v);
    if (std::isfinite(r.error_pct)) volume_stats.Add(r.error_pct);
  }
  WriteText(dir / "iou.csv", iou_csv);
  WriteText(dir / "volume.csv", volume_csv);
  summary["iou_mean"] = iou_stats.Mean();
  summary["iou_min"] = iou_stats.n ? iou_min : 0.0;
  summary["iou_samples"] = iou_stats.n;
  summary["volume_error_pct_mean"] = volume_stats.Mean();
  summary["volume_error_pct_sd"] = volume_stats.Sd();
  summary["volume_samples"] = volume_stats.n;
  return summary;
}

}  // namespace swimcap::processing::pipeline
