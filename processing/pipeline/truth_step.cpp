// Stage "truth" (only with [truth]): the simulator's ground truth at the frame-set
// instants and the true capture instants of every recorded field.
//
// On one machine the session timebase is the server's CLOCK_MONOTONIC and the sim's true
// capture instants are on that same clock (namespaces share it); scene time = true instant
// - epoch_ns (the world epoch every sim camera of the take shares).
//
// Outputs in processed/truth/:
//   set_times.csv      set,instant_ns,scene_time_ns,latency_ns  (latency = instant - true
//                      instant: how late the timestamps are, delivery latency included)
//   joints.csv         scene_time_ns,joint,x,y,z           true joint centres at the sets
//   segments.csv       set,segment,rx,ry,rz,tx,ty,tz       true world_from_segment (track init)
//   field_truth.csv    camera,frame,field,true_ns,scene_time_ns   per recorded field
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "capture/recording/sidecar/frames_csv.h"
#include "capture/sim/world.h"
#include "common/atomic_file.h"
#include "processing/hull/carver.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline_internal.h"
#include "processing/pipeline/truth.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

/// Base path (without .truth.csv / .faults.json) of a camera's ground truth: [truth.cameras]
/// names it, else <dir>/<camera> or, as the networked session writes it, <dir>/<node>/<camera>.
std::string TruthBase(const StageContext& ctx, const TakeCamera& camera) {
  const fs::path dir(ctx.options->truth.dir);
  auto it = ctx.options->truth.camera_names.find(camera.rig_name);
  if (it != ctx.options->truth.camera_names.end()) return (dir / it->second).string();
  const fs::path per_node = dir / camera.node / camera.camera;
  if (!fs::exists(dir / (camera.camera + ".truth.csv")) && fs::exists(per_node.string() + ".truth.csv"))
    return per_node.string();
  return (dir / camera.camera).string();
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out.flush()) throw InputError(path.string(), "", "write failed");
}

nlohmann::json ReadJsonObject(const std::string& path) {
  auto text = ReadFileToString(path);
  if (!text) throw InputError(path, "", text.error().message);
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) throw InputError(path, "", "not a JSON object");
  return j;
}

std::int64_t EpochOf(const nlohmann::json& faults, const std::string& path) {
  if (!faults.contains("epoch_ns") || !faults["epoch_ns"].is_number_integer())
    throw InputError(path, "epoch_ns", "missing");
  return faults["epoch_ns"].get<std::int64_t>();
}

std::int64_t MotionOffsetOf(const nlohmann::json& faults, const std::string& path) {
  if (!faults.contains("motion_offset_ns")) return 0;
  if (!faults["motion_offset_ns"].is_number_integer()) throw InputError(path, "motion_offset_ns", "not an integer");
  return faults["motion_offset_ns"].get<std::int64_t>();
}

}  // namespace

std::int64_t ReadTruthEpoch(const std::string& faults_json) {
  return EpochOf(ReadJsonObject(faults_json), faults_json);
}

std::int64_t ReadTruthMotionOffset(const std::string& faults_json) {
  return MotionOffsetOf(ReadJsonObject(faults_json), faults_json);
}

std::int64_t ReadTruthStageMotionOffset(const std::string& truth_dir) {
  const std::string path = (fs::path(truth_dir) / "motion.json").string();
  if (!fs::exists(path)) return 0;  // a truth stage from before the offset
  return ReadTruthMotionOffset(path);
}

std::vector<TruthFrame> ReadTruthFrames(const std::string& truth_csv) {
  const CsvTable t = ReadCsvFile(truth_csv, {"index", "sequence", "delivered", "true_capture_ns", "true_second_field_ns",
                                             "scene_time_ns", "device_time_ns", "true_delivery_ns", "host_time_ns"});
  std::vector<TruthFrame> out;
  for (const CsvRecord& r : t.records) {
    TruthFrame f;
    f.sequence = static_cast<std::uint64_t>(t.Number(r, 1));
    f.delivered = t.Number(r, 2) != 0;
    f.true_capture_ns = static_cast<std::int64_t>(std::stoll(t.Text(r, 3)));
    f.true_second_field_ns = static_cast<std::int64_t>(std::stoll(t.Text(r, 4)));
    f.scene_time_ns = static_cast<std::int64_t>(std::stoll(t.Text(r, 5)));
    f.device_time_ns = static_cast<std::int64_t>(std::stoll(t.Text(r, 6)));
    out.push_back(f);
  }
  return out;
}

std::vector<RecordedFrameTruth> MatchRecordedFrames(const timing::CameraParts& parts,
                                                    const std::vector<TruthFrame>& truth,
                                                    const std::string& truth_csv) {
  std::map<std::pair<std::uint64_t, std::int64_t>, const TruthFrame*> by_frame;  // (sequence, device ns)
  for (const TruthFrame& f : truth) by_frame[{f.sequence, f.device_time_ns}] = &f;
  std::vector<RecordedFrameTruth> out;
  for (std::size_t i = 0; i < parts.frames.size(); ++i) {
    const capture::recording::FrameRecord& r = parts.frames[i];
    if (r.index < 0) continue;
    auto it = by_frame.find({r.sequence, r.device_ns});
    if (it == by_frame.end()) {
      std::size_t part = 0;
      while (part + 1 < parts.part_begin.size() && parts.part_begin[part + 1] <= i) ++part;
      const std::string csv = part < parts.frames_csv.size() ? parts.frames_csv[part] : std::string();
      throw InputError(csv, fmt::format("frame {}", r.index),
                       fmt::format("sequence {} with device time {} ns is not in {}", r.sequence, r.device_ns,
                                   truth_csv));
    }
    out.push_back({r.index, *it->second});
  }
  return out;
}

nlohmann::json TruthOptionsJson(const StageContext& ctx) {
  const TruthStageOptions& t = ctx.options->truth;
  nlohmann::json names = nlohmann::json::object();
  for (const auto& [k, v] : t.camera_names) names[k] = v;
  return {{"dir", t.dir}, {"motion", t.motion}, {"cameras", names}};
}

std::vector<std::string> TruthInputs(const StageContext& ctx) {
  std::vector<std::string> in;
  for (const TakeCamera& c : ctx.cameras) {
    const std::string base = TruthBase(ctx, c);
    in.push_back(base + ".truth.csv");
    in.push_back(base + ".faults.json");
    in.push_back(c.frames_csv);
    for (const std::string& f : c.part_files)  // a restarted node's parts (their frames.csv and manifests)
      if (f.ends_with(".csv") || f.ends_with("manifest.json")) in.push_back(f);
  }
  in.push_back(ctx.options->take.rig);  // (timing's outputs come in through its digest)
  return in;
}

nlohmann::json RunTruth(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kTruth);
  const FrameSetTable sets = ReadFrameSets((fs::path(ctx.StageDir(Stage::kTiming)) / "frame_sets.csv").string());
  ctx.progress->StageStart("truth", static_cast<std::int64_t>(sets.sets.size() + ctx.cameras.size()), "items");

  // One world epoch and motion offset for every camera (else they filmed different worlds).
  std::int64_t epoch = 0, motion_offset = 0;
  std::string epoch_camera;
  for (const TakeCamera& c : ctx.cameras) {
    const std::string faults = TruthBase(ctx, c) + ".faults.json";
    const nlohmann::json j = ReadJsonObject(faults);
    const std::int64_t e = EpochOf(j, faults);
    const std::int64_t m = MotionOffsetOf(j, faults);
    if (epoch_camera.empty()) {
      epoch = e, motion_offset = m, epoch_camera = c.rig_name;
      continue;
    }
    const auto differs = [&](const char* field, std::int64_t value, std::int64_t first) {
      if (value == first) return;
      throw StageFailure("truth", c.rig_name, -1,
                         fmt::format("{}: {} {} differs from {}'s {}: the sim cameras filmed different worlds "
                                     "(give every camera the same {})",
                                     faults, field, value, epoch_camera, first, field));
    };
    differs("epoch_ns", e, epoch);
    differs("motion_offset_ns", m, motion_offset);
  }
  WriteText(dir / "motion.json",
            nlohmann::json({{"motion", ctx.options->truth.motion}, {"motion_offset_ns", motion_offset}}).dump(1) + "\n");

  const std::optional<Eigen::AlignedBox3d> volume = ctx.rig.volume;
  // The sim places its motions in the rig's volume (the reference volume without one).
  auto motion = sim::MakeMotion(ctx.options->truth.motion, volume.value_or(hull::ReferenceVolume()),
                                Duration(motion_offset));
  if (!motion) throw StageFailure("truth", "", -1, motion.error().message);

  // True instants of every recorded field (matched by device sequence).
  std::string fields = "camera,frame,field,true_ns,scene_time_ns\n";
  // rig camera -> (frame, field) -> true instant (ns, true CLOCK_MONOTONIC)
  std::map<std::string, std::map<std::pair<std::int64_t, int>, std::int64_t>> true_field;
  for (const TakeCamera& c : ctx.cameras) {
    const std::string truth_csv = TruthBase(ctx, c) + ".truth.csv";
    const timing::CameraParts parts = timing::ReadCameraParts(c.node_dir, c.camera);
    std::vector<RecordedFrameTruth> recorded;
    try {
      recorded = MatchRecordedFrames(parts, ReadTruthFrames(truth_csv), truth_csv);
    } catch (const InputError& e) {
      throw StageFailure("truth", c.rig_name, -1, e.what());
    }
    for (const RecordedFrameTruth& r : recorded) {
      const TruthFrame& t = r.truth;
      true_field[c.rig_name][{r.frame, 0}] = t.true_capture_ns;
      true_field[c.rig_name][{r.frame, 1}] = t.true_second_field_ns;
      fields += fmt::format("{},{},0,{},{}\n", c.rig_name, r.frame, t.true_capture_ns, t.scene_time_ns);
      fields += fmt::format("{},{},1,{},{}\n", c.rig_name, r.frame, t.true_second_field_ns,
                            t.scene_time_ns + (t.true_second_field_ns - t.true_capture_ns));
    }
    ctx.progress->Advance();
  }
  WriteText(dir / "field_truth.csv", fields);
  std::string set_times = "set,instant_ns,scene_time_ns,latency_ns\n";
  std::string joints = "scene_time_ns,joint,x,y,z\n";
  std::string segments = "set,segment,rx,ry,rz,tx,ty,tz\n";
  // The world instant a frame set shows: per camera the true instant of its field minus
  // its residual (the timestamps include each camera's delivery latency, the truth does
  // not), averaged over the cameras.
  for (const timing::FrameSet& s : sets.sets) {
    double sum = 0;
    int n = 0;
    for (std::size_t k = 0; k < sets.cameras.size(); ++k) {
      const timing::FieldRef& ref = s.cameras[k];
      if (ref.frame < 0) continue;
      auto cam = true_field.find(sets.cameras[k]);
      if (cam == true_field.end()) continue;
      auto it = cam->second.find({ref.frame, ref.field});
      if (it == cam->second.end()) continue;
      sum += static_cast<double>(it->second - ref.residual.count());
      ++n;
    }
    if (n == 0) throw StageFailure("truth", "", s.index, "no camera of the set has a true instant");
    const std::int64_t true_instant = std::llround(sum / n);
    const std::int64_t scene = true_instant - epoch;
    set_times += fmt::format("{},{},{},{}\n", s.index, s.instant.ns(), scene, s.instant.ns() - true_instant);
    for (const sim::JointSample& j : (*motion)->Joints(Duration(scene)))
      joints += fmt::format("{},{},{:.7f},{:.7f},{:.7f}\n", scene, j.name, j.point_in_world.x(), j.point_in_world.y(),
                            j.point_in_world.z());
    for (const sim::SegmentSample& g : (*motion)->Segments(Duration(scene))) {
      const Eigen::Vector3d r = g.world_from_segment.RotationVector();
      const Eigen::Vector3d t = g.world_from_segment.translation;
      segments += fmt::format("{},{},{:.9f},{:.9f},{:.9f},{:.7f},{:.7f},{:.7f}\n", s.index, g.name, r.x(), r.y(), r.z(),
                              t.x(), t.y(), t.z());
    }
    ctx.progress->Advance();
  }
  WriteText(dir / "set_times.csv", set_times);
  WriteText(dir / "joints.csv", joints);
  WriteText(dir / "segments.csv", segments);

  return {{"epoch_ns", epoch},
          {"motion", ctx.options->truth.motion},
          {"motion_offset_ns", motion_offset},
          {"sets", sets.sets.size()}};
}

}  // namespace swimcap::processing::pipeline
