#include "processing/kinematics/coregistration_stage.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/body/joints_file.h"
#include "common/body/rotation.h"
#include "common/config.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/kinematics/kinematics_stage.h"
#include "processing/track/articulated_icp.h"
#include "processing/track/track_stage.h"

namespace swimcap::processing::kinematics {

namespace fs = std::filesystem;
namespace kin = ::swimcap::kinematics;
using Json = nlohmann::json;

namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

body::BodyModel ReadModel(const std::string& track_dir) {
  const std::string path = (fs::path(track_dir) / "model.json").string();
  Result<body::BodyModel> model = body::ReadJointsFile(path);
  if (!model) throw InputError(path, "", model.error().message);
  return std::move(*model);
}

// Every marker each definition names must be in the marker file.
void CheckMarkersPresent(const std::vector<kin::AnatomicalFrameDefinition>& definitions,
                         const kin::TrajectorySet& markers, const std::string& markers_path,
                         const std::string& map_path) {
  std::set<std::string> names;
  for (const auto& t : markers.trajectories) names.insert(t.name);
  for (auto d : definitions) {
    const auto lists = MarkerLists(d);
    for (std::size_t i = 0; i < lists.size(); ++i) {
      for (const std::string& m : *lists[i]) {
        if (!names.count(m))
          throw InputError(markers_path, "marker " + m,
                           fmt::format("missing: segment '{}' of {} needs it for {}", d.segment, map_path,
                                       kMarkerListNames[i]));
      }
    }
  }
}

// Mean of each marker over the file's instants; a NaN sample (a gap) is skipped.
kin::MarkerFrame MeanMarkers(const kin::TrajectorySet& markers, const std::string& path) {
  kin::MarkerFrame out;
  for (const auto& t : markers.trajectories) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (const auto& p : t.points) {
      if (!p.allFinite()) continue;
      sum += p;
      ++n;
    }
    if (n == 0) throw InputError(path, "marker " + t.name, "no finite sample");
    out[t.name] = sum / n;
  }
  return out;
}

// Markers at instant t by linear interpolation; false outside the file's span or in a gap.
bool MarkersAtTime(const kin::TrajectorySet& set, Duration t, kin::MarkerFrame& out) {
  if (set.times.empty() || t < set.times.front() || t > set.times.back()) return false;
  const auto it = std::lower_bound(set.times.begin(), set.times.end(), t);
  const std::size_t hi = static_cast<std::size_t>(it - set.times.begin());
  const std::size_t lo = hi == 0 ? 0 : hi - 1;
  const double span = static_cast<double>((set.times[hi] - set.times[lo]).count());
  const double a = span > 0 ? static_cast<double>((t - set.times[lo]).count()) / span : 1.0;
  out.clear();
  for (const auto& tr : set.trajectories) {
    const Eigen::Vector3d p = (1 - a) * tr.points[lo] + a * tr.points[hi];
    if (!p.allFinite()) return false;
    out[tr.name] = p;
  }
  return true;
}

std::string AnglesHeader(const std::vector<std::string>& joints) {
  std::string h = "time_s";
  for (const auto& j : joints) h += fmt::format(",{0}_flexion_deg,{0}_adduction_deg,{0}_internal_rotation_deg", j);
  return h + "\n";
}

void WriteOrThrow(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) throw InputError(path, "", "cannot write the file");
}

std::array<double, 3> Components(const body::ClinicalAngles& a) { return {a.flexion, a.adduction, a.internal_rotation}; }

}  // namespace

void CoregisterOptions::Check() const {
  if (static_track_dir.empty()) throw OptionsError("static-track", "required");
  if (static_markers.empty()) throw OptionsError("static-markers", "required");
  if (marker_map.empty()) throw OptionsError("marker-map", "required");
  if (out_path.empty()) throw OptionsError("out", "required");
}

std::vector<CoregisterSegmentReport> RunCoregister(const CoregisterOptions& options, std::FILE* log) {
  options.Check();
  const body::BodyModel model = ReadModel(options.static_track_dir);
  const std::string poses_path = (fs::path(options.static_track_dir) / "poses.csv").string();
  const auto poses = track::ReadPoseSequenceCsv(poses_path, model);
  if (poses.empty()) throw InputError(poses_path, "", "no tracked frame");
  // The static pose: mean rotation (chordal mean, projected onto SO(3)) and translation.
  body::BodyPose mean;
  mean.world_from_segment.resize(model.segments.size());
  for (std::size_t s = 0; s < model.segments.size(); ++s) {
    Eigen::Matrix3d r = Eigen::Matrix3d::Zero();
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    for (const auto& [frame, pose] : poses) {
      r += pose.world_from_segment[s].rotation;
      t += pose.world_from_segment[s].translation;
    }
    mean.world_from_segment[s].rotation = ::swimcap::track::NearestRotation(r / static_cast<double>(poses.size()));
    mean.world_from_segment[s].translation = t / static_cast<double>(poses.size());
  }
  const auto definitions = ReadMarkerMap(options.marker_map, model);
  const kin::TrajectorySet markers = kin::ReadTrcFile(options.static_markers);
  CheckMarkersPresent(definitions, markers, options.static_markers, options.marker_map);
  const kin::MarkerFrame static_markers = MeanMarkers(markers, options.static_markers);
  kin::Coregistration c;
  try {
    c = kin::Coregister(model, mean, definitions, static_markers);
  } catch (const std::invalid_argument& e) {
    throw InputError(options.static_markers, "", e.what());
  }
  WriteCoregistrationFile(c, options.out_path);
  std::vector<CoregisterSegmentReport> report;
  for (std::size_t i = 0; i < c.definitions.size(); ++i) {
    report.push_back({c.definitions[i].segment, kDeg * body::RotationAngle(c.technical_from_anatomical[i].rotation),
                      1e3 * c.technical_from_anatomical[i].translation.norm()});
    if (log)
      std::fprintf(log, "coregister: %-14s anatomical frame %5.1f deg and %5.1f mm from the technical frame\n",
                   report.back().segment.c_str(), report.back().angle_deg, report.back().offset_mm);
  }
  return report;
}

void CoregisterApplyOptions::Check() const {
  if (track_dir.empty()) throw OptionsError("track", "required");
  if (coregistration.empty()) throw OptionsError("coregistration", "required");
  if (out_dir.empty()) throw OptionsError("out", "required");
  if (frame_times_csv.empty() && !(rate_hz > 0)) throw OptionsError("rate", "must be > 0 without a frame times CSV");
}

CoregisterApplySummary RunCoregisterApply(const CoregisterApplyOptions& options, std::FILE* log) {
  options.Check();
  const body::BodyModel model = ReadModel(options.track_dir);
  const kin::Coregistration c = ReadCoregistrationFile(options.coregistration, model);
  const auto poses = track::ReadPoseSequenceCsv((fs::path(options.track_dir) / "poses.csv").string(), model);
  std::map<std::int64_t, std::int64_t> times;
  if (!options.frame_times_csv.empty()) times = ReadFrameTimes(options.frame_times_csv);
  kin::TrajectorySet markers;
  if (!options.markers.empty()) {
    markers = kin::ReadTrcFile(options.markers);
    CheckMarkersPresent(c.definitions, markers, options.markers, options.coregistration);
    for (auto& t : markers.times) t -= Duration(options.markers_offset_ns);
  }
  fs::create_directories(options.out_dir);
  const std::string ours_path = (fs::path(options.out_dir) / "anatomical_angles.csv").string();
  const std::string theirs_path = (fs::path(options.out_dir) / "marker_angles.csv").string();
  std::ofstream ours(ours_path), theirs;
  std::vector<std::string> joints;
  std::map<std::string, std::array<std::vector<double>, 3>> differences;
  bool header = false;
  CoregisterApplySummary summary;
  for (const auto& [frame, pose] : poses) {
    std::int64_t t = 0;
    if (options.frame_times_csv.empty()) {
      t = static_cast<std::int64_t>(std::llround(static_cast<double>(frame) * 1e9 / options.rate_hz));
    } else {
      const auto it = times.find(frame);
      if (it == times.end())
        throw InputError(options.frame_times_csv, fmt::format("frame {}", frame), "no time for this tracked frame");
      t = it->second;
    }
    const auto angles = kin::AnatomicalJointAngles(model, c.definitions, kin::ApplyCoregistration(model, c, pose));
    if (!header) {
      for (const auto& [joint, a] : angles) joints.push_back(joint);
      if (joints.empty())
        throw InputError(options.coregistration, "segments",
                         "no joint has both of its segments defined (need a segment and its parent)");
      ours << AnglesHeader(joints);
      if (!options.markers.empty()) {
        theirs.open(theirs_path);
        theirs << AnglesHeader(joints);
      }
      header = true;
    }
    ++summary.frames;
    ours << fmt::format("{:.9f}", 1e-9 * static_cast<double>(t));
    for (const auto& j : joints) {
      const auto a = Components(angles.at(j));
      ours << fmt::format(",{:.4f},{:.4f},{:.4f}", kDeg * a[0], kDeg * a[1], kDeg * a[2]);
    }
    ours << "\n";
    kin::MarkerFrame at;
    if (options.markers.empty() || !MarkersAtTime(markers, Duration(t), at)) continue;
    std::vector<Rigid3> from_markers;
    try {
      for (const auto& d : c.definitions) from_markers.push_back(kin::AnatomicalFrame(d, at));
    } catch (const std::invalid_argument& e) {
      throw InputError(options.markers, fmt::format("time {:.6f} s", 1e-9 * static_cast<double>(t)), e.what());
    }
    const auto reference = kin::AnatomicalJointAngles(model, c.definitions, from_markers);
    theirs << fmt::format("{:.9f}", 1e-9 * static_cast<double>(t));
    for (const auto& j : joints) {
      const auto r = Components(reference.at(j));
      const auto a = Components(angles.at(j));
      theirs << fmt::format(",{:.4f},{:.4f},{:.4f}", kDeg * r[0], kDeg * r[1], kDeg * r[2]);
      for (int k = 0; k < 3; ++k) differences[j][static_cast<std::size_t>(k)].push_back(kDeg * (a[k] - r[k]));
    }
    theirs << "\n";
  }
  WriteOrThrow(ours, ours_path);
  if (!options.markers.empty()) {
    WriteOrThrow(theirs, theirs_path);
    const std::string path = (fs::path(options.out_dir) / "angle_comparison.csv").string();
    std::ofstream out(path);
    out << "joint,angle,samples,rmsd_deg,mean_deg,max_abs_deg\n";
    constexpr const char* kNames[3] = {"flexion", "adduction", "internal_rotation"};
    for (const auto& j : joints) {
      AngleComparison row;
      row.joint = j;
      for (std::size_t k = 0; k < 3; ++k) {
        const auto& v = differences[j][k];
        row.samples = static_cast<int>(v.size());
        double sq = 0, sum = 0, worst = 0;
        for (double x : v) {
          sq += x * x;
          sum += x;
          worst = std::max(worst, std::abs(x));
        }
        const double n = std::max<double>(1, static_cast<double>(v.size()));
        row.rmsd_deg[k] = std::sqrt(sq / n);
        row.mean_deg[k] = sum / n;
        row.max_abs_deg[k] = worst;
        out << fmt::format("{},{},{},{:.4f},{:.4f},{:.4f}\n", j, kNames[k], row.samples, row.rmsd_deg[k],
                           row.mean_deg[k], row.max_abs_deg[k]);
      }
      if (log)
        std::fprintf(log, "coregister apply: %-14s vs markers (%d samples): RMSD flexion %.2f, adduction %.2f, "
                          "internal rotation %.2f deg\n",
                     j.c_str(), row.samples, row.rmsd_deg[0], row.rmsd_deg[1], row.rmsd_deg[2]);
      summary.comparison.push_back(row);
    }
    WriteOrThrow(out, path);
    if (summary.comparison.empty() || summary.comparison.front().samples == 0)
      throw InputError(options.markers, "", "no tracked frame lies within the marker file's time span");
  }
  return summary;
}

}  // namespace swimcap::processing::kinematics
