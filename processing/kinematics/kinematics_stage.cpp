#include "processing/kinematics/kinematics_stage.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>

#include <fmt/format.h>

#include "common/body/joints_file.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/track/track_stage.h"

namespace swimcap::processing::kinematics {

namespace fs = std::filesystem;
namespace kin = ::swimcap::kinematics;

void KinematicsStageOptions::Check() const {
  if (track_dir.empty()) throw OptionsError("track", "required");
  if (out_dir.empty()) throw OptionsError("out", "required");
  if (frame_times_csv.empty() && !(rate_hz > 0)) throw OptionsError("rate", "must be > 0 without a frame times CSV");
  if (!(rate_hz >= 0)) throw OptionsError("rate", "must be >= 0");
  if (!(cutoff_hz >= 0)) throw OptionsError("cutoff", "must be >= 0 (0 = first differences only)");
}

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

void WriteOrThrow(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) throw InputError(path, "", "cannot write the file");
}

double Seconds(Duration d) { return static_cast<double>(d.count()) * 1e-9; }

void WriteTrajectoryCsv(const kin::TrajectorySet& set, const std::string& path, const std::array<const char*, 3>& axes,
                        const char* unit) {
  std::ofstream out(path);
  out << "time_s";
  for (const auto& t : set.trajectories) {
    for (const char* a : axes) out << fmt::format(",{}_{}_{}", t.name, a, unit);
  }
  out << "\n";
  for (std::size_t i = 0; i < set.times.size(); ++i) {
    out << fmt::format("{:.9f}", Seconds(set.times[i]));
    for (const auto& t : set.trajectories) {
      out << fmt::format(",{:.6f},{:.6f},{:.6f}", t.points[i].x(), t.points[i].y(), t.points[i].z());
    }
    out << "\n";
  }
  WriteOrThrow(out, path);
}

}  // namespace

std::map<std::int64_t, std::int64_t> ReadFrameTimes(const std::string& path) {
  const CsvTable table = ReadCsvFileWithHeader(path);
  const int frame_col = CsvColumnIndex(table, {"frame", "set"});
  const int time_col = CsvColumnIndex(table, {"time_ns", "instant_ns", "scene_time_ns"});
  if (frame_col < 0 || time_col < 0)
    throw InputError(path, "header", "expected a header with a frame (or set) and a time_ns (instant_ns, scene_time_ns) column");
  std::map<std::int64_t, std::pair<double, int>> sums;
  for (const CsvRecord& rec : table.records) {
    const double frame = table.Number(rec, static_cast<std::size_t>(frame_col));
    if (frame < 0) continue;  // the timing stage's sets mark a missing camera with -1 elsewhere; a set is >= 0
    auto& [sum, count] = sums[static_cast<std::int64_t>(std::llround(frame))];
    sum += table.Number(rec, static_cast<std::size_t>(time_col));
    ++count;
  }
  std::map<std::int64_t, std::int64_t> out;
  for (const auto& [frame, sc] : sums) out[frame] = static_cast<std::int64_t>(std::llround(sc.first / sc.second));
  return out;
}


kin::TrajectorySet ReadReferenceTrajectories(const std::string& path) {
  if (Lower(fs::path(path).extension().string()) == ".trc") return kin::ReadTrcFile(path);
  const CsvTable table = ReadCsvFileWithHeader(path);
  const std::vector<std::string>& columns = table.columns;
  if (columns.size() != 5 || (columns[0] != "scene_time_ns" && columns[0] != "time_ns") || columns[1] != "joint")
    throw InputError(path, "header", "expected a .trc file or a CSV with header scene_time_ns|time_ns,joint,x,y,z");
  std::map<std::int64_t, std::map<std::string, Eigen::Vector3d>> rows;
  std::set<std::string> names;
  for (const CsvRecord& rec : table.records) {
    const auto t = static_cast<std::int64_t>(std::llround(table.Number(rec, 0)));
    const std::string& name = table.Text(rec, 1);
    rows[t][name] = Eigen::Vector3d(table.Number(rec, 2), table.Number(rec, 3), table.Number(rec, 4));
    names.insert(name);
  }
  kin::TrajectorySet set;
  for (const std::string& name : names) set.trajectories.push_back({name, {}});
  for (const auto& [t, joints] : rows) {
    set.times.push_back(Duration(t));
    for (auto& trajectory : set.trajectories) {
      const auto it = joints.find(trajectory.name);
      if (it == joints.end())
        throw InputError(path, fmt::format("{} {}", columns[0], t), "joint '" + trajectory.name + "' missing");
      trajectory.points.push_back(it->second);
    }
  }
  if (set.times.empty()) throw InputError(path, "", "no rows");
  return set;
}

double WriteComparisonCsv(const std::vector<kin::AxisComparison>& rows, const std::string& path,
                          const std::map<std::string, double>& coverage) {
  std::ofstream out(path);
  out << "joint,samples,rmsd_x_mm,rmsd_y_mm,rmsd_z_mm,sd_x_mm,sd_y_mm,sd_z_mm,max_x_mm,max_y_mm,max_z_mm,"
         "rmsd_3d_mm,coverage\n";
  double coverage_sum = 0;
  auto row = [&](const std::string& name, int samples, const std::array<double, 3>& rmsd,
                 const std::array<double, 3>& sd, const std::array<double, 3>& max_abs, double rmsd_3d,
                 double cover) {
    out << fmt::format("{},{},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.4f}\n", name,
                       samples, 1e3 * rmsd[0], 1e3 * rmsd[1], 1e3 * rmsd[2], 1e3 * sd[0], 1e3 * sd[1], 1e3 * sd[2],
                       1e3 * max_abs[0], 1e3 * max_abs[1], 1e3 * max_abs[2], 1e3 * rmsd_3d, cover);
  };
  std::array<double, 3> sum_sq{}, sum_mean{}, worst{};
  double sum3 = 0;
  int samples = 0;
  for (const auto& c : rows) {
    const auto it = coverage.find(c.name);
    const double cover = it == coverage.end() ? 1.0 : it->second;
    coverage_sum += cover;
    row(c.name, c.samples, c.rmsd, c.sd, c.max_abs, c.rmsd_3d, cover);
    for (int a = 0; a < 3; ++a) {
      sum_sq[a] += c.rmsd[a] * c.rmsd[a] * c.samples;
      sum_mean[a] += c.mean[a] * c.samples;
      worst[a] = std::max(worst[a], c.max_abs[a]);
    }
    sum3 += c.rmsd_3d * c.rmsd_3d * c.samples;
    samples += c.samples;
  }
  std::array<double, 3> rmsd{}, sd{};
  for (int a = 0; a < 3 && samples > 0; ++a) {
    rmsd[a] = std::sqrt(sum_sq[a] / samples);
    const double mean = sum_mean[a] / samples;
    sd[a] = std::sqrt(std::max(0.0, rmsd[a] * rmsd[a] - mean * mean));
  }
  const double overall = samples > 0 ? std::sqrt(sum3 / samples) : 0;
  row("overall", samples, rmsd, sd, worst, overall, rows.empty() ? 0.0 : coverage_sum / static_cast<double>(rows.size()));
  WriteOrThrow(out, path);
  return overall;
}

KinematicsStageSummary RunKinematicsStage(const KinematicsStageOptions& options, std::FILE* log) {
  options.Check();
  const fs::path track(options.track_dir), out(options.out_dir);
  const std::string model_path = (track / "model.json").string();
  Result<body::BodyModel> read = body::ReadJointsFile(model_path);
  if (!read) throw InputError(model_path, "", read.error().message);
  const body::BodyModel model = std::move(*read);
  const std::map<std::int64_t, body::BodyPose> poses =
      ::swimcap::processing::track::ReadPoseSequenceCsv((track / "poses.csv").string(), model);

  // Joints of the tracked (active) segments, from chain.csv when present.
  std::vector<std::string> tracked;
  {
    const std::string chain_path = (track / "chain.csv").string();
    std::error_code ec;
    if (fs::exists(chain_path, ec)) {
      const CsvTable chain = ReadCsvFile(chain_path, {"segment", "joint", "active", "matched"});
      for (const CsvRecord& rec : chain.records) {
        if (!rec.fields[1].empty() && chain.Number(rec, 2) != 0) tracked.push_back(rec.fields[1]);
      }
    }
  }

  // Frames where a segment was not measured (fit.csv: out of view or lost); a joint is
  // tracked in a frame when neither its segment nor its anatomical parent is.
  std::map<std::int64_t, std::set<std::string>> untracked;
  {
    const std::string fit_path = (track / "fit.csv").string();
    std::error_code ec;
    if (fs::exists(fit_path, ec)) {
      const CsvTable fit = ReadCsvFileWithHeader(fit_path);
      const int frame_col = CsvColumnIndex(fit, {"frame"}), segment_col = CsvColumnIndex(fit, {"segment"});
      const int lost_col = CsvColumnIndex(fit, {"lost"}), unseen_col = CsvColumnIndex(fit, {"out_of_view"});
      if (frame_col < 0 || segment_col < 0 || lost_col < 0)
        throw InputError(fit_path, "header", "expected frame, segment and lost columns");
      for (const CsvRecord& rec : fit.records) {
        const bool lost = fit.Number(rec, static_cast<std::size_t>(lost_col)) != 0;
        const bool unseen = unseen_col >= 0 && fit.Number(rec, static_cast<std::size_t>(unseen_col)) != 0;
        const auto frame = static_cast<std::int64_t>(std::llround(fit.Number(rec, static_cast<std::size_t>(frame_col))));
        if (lost || unseen) untracked[frame].insert(fit.Text(rec, static_cast<std::size_t>(segment_col)));
      }
    }
  }
  auto joint_tracked = [&](std::int64_t frame, const std::string& joint) {
    const auto it = untracked.find(frame);
    if (it == untracked.end()) return true;
    for (const auto& segment : model.segments) {
      if (segment.joint != joint) continue;
      if (it->second.count(segment.name)) return false;
      if (segment.parent >= 0 && it->second.count(model.segments[segment.parent].name)) return false;
    }
    return true;
  };

  std::map<std::int64_t, std::int64_t> times;
  if (!options.frame_times_csv.empty()) times = ReadFrameTimes(options.frame_times_csv);
  std::vector<Duration> instants;
  std::vector<body::BodyPose> sequence;
  std::vector<std::int64_t> frame_numbers;
  for (const auto& [frame, pose] : poses) {
    frame_numbers.push_back(frame);
    std::int64_t t = 0;
    if (options.frame_times_csv.empty()) {
      t = static_cast<std::int64_t>(std::llround(static_cast<double>(frame) * 1e9 / options.rate_hz));
    } else {
      const auto it = times.find(frame);
      if (it == times.end()) throw InputError(options.frame_times_csv, fmt::format("frame {}", frame), "no time for this tracked frame");
      t = it->second;
    }
    instants.push_back(Duration(t));
    sequence.push_back(pose);
  }
  for (std::size_t i = 1; i < instants.size(); ++i) {
    if (instants[i] <= instants[i - 1])
      throw InputError(options.frame_times_csv.empty() ? "rate" : options.frame_times_csv, "",
                       "frame instants do not increase");
  }
  fs::create_directories(out);
  KinematicsStageSummary summary;
  summary.frames = static_cast<int>(sequence.size());

  const kin::TrajectorySet positions = kin::JointCentreTrajectories(model, instants, sequence);
  summary.joints = static_cast<int>(positions.trajectories.size());
  kin::WriteTrcFile(positions, (out / "joints.trc").string());
  WriteTrajectoryCsv(positions, (out / "joints.csv").string(), {"x", "y", "z"}, "m");

  // Velocities: filtered when asked and the sampling allows it, else first differences.
  kin::TrajectorySet velocities;
  if (sequence.size() >= 2) {
    bool filtered = false;
    if (options.cutoff_hz > 0 && sequence.size() >= 4) {
      const double rate = static_cast<double>(sequence.size() - 1) / Seconds(instants.back() - instants.front());
      if (options.cutoff_hz >= 0.5 * rate)
        throw OptionsError("cutoff", fmt::format("{} Hz must be below half the frame rate ({:.2f} Hz)", options.cutoff_hz, rate));
      try {
        velocities = kin::Velocities(positions, kin::VelocityMethod::kButterworth, options.cutoff_hz);
        filtered = true;
      } catch (const std::invalid_argument& e) {
        if (log) std::fprintf(log, "kinematics: %s; velocities by first differences\n", e.what());
      }
    }
    if (!filtered) velocities = kin::Velocities(positions, kin::VelocityMethod::kCentralDifference);
    WriteTrajectoryCsv(velocities, (out / "velocities.csv").string(), {"vx", "vy", "vz"}, "m_s");
  }

  // Joint angles (degrees) of every non-root joint.
  {
    const std::string path = (out / "angles.csv").string();
    std::ofstream angles(path);
    angles << "time_s";
    for (const auto& s : model.segments) {
      if (s.parent < 0) continue;
      angles << fmt::format(",{0}_flexion_deg,{0}_adduction_deg,{0}_internal_rotation_deg", s.joint);
    }
    angles << "\n";
    constexpr double kDeg = 180.0 / std::numbers::pi;
    for (std::size_t i = 0; i < sequence.size(); ++i) {
      const auto a = kin::JointAngles(model, sequence[i]);
      angles << fmt::format("{:.9f}", Seconds(instants[i]));
      for (std::size_t s = 0; s < model.segments.size(); ++s) {
        if (model.segments[s].parent < 0) continue;
        angles << fmt::format(",{:.4f},{:.4f},{:.4f}", kDeg * a[s].flexion, kDeg * a[s].adduction,
                              kDeg * a[s].internal_rotation);
      }
      angles << "\n";
    }
    WriteOrThrow(angles, path);
  }

  // Stroke phase markers: sign changes of the wrist velocities.
  {
    const std::string path = (out / "phases.csv").string();
    std::ofstream phases(path);
    phases << "time_s,joint,axis,sign_after\n";
    for (const auto& v : velocities.trajectories) {
      if (v.name.find("wrist") == std::string::npos) continue;
      if (!tracked.empty() && std::find(tracked.begin(), tracked.end(), v.name) == tracked.end()) continue;
      for (int axis = 0; axis < 3; ++axis) {
        for (const auto& m : kin::SignChanges(velocities.times, v.points, axis, 0.02)) {
          phases << fmt::format("{:.9f},{},{},{}\n", Seconds(m.time), v.name, "xyz"[axis], m.sign_after);
          ++summary.phase_markers;
        }
      }
    }
    WriteOrThrow(phases, path);
  }

  if (!options.reference_path.empty()) {
    kin::TrajectorySet reference = ReadReferenceTrajectories(options.reference_path);
    for (auto& t : reference.times) t -= Duration(options.reference_offset_ns);
    std::vector<kin::Trajectory> kept;
    for (auto& t : reference.trajectories) {
      const bool ours = std::any_of(positions.trajectories.begin(), positions.trajectories.end(),
                                    [&](const kin::Trajectory& p) { return p.name == t.name; });
      const bool wanted = tracked.empty() || std::find(tracked.begin(), tracked.end(), t.name) != tracked.end();
      if (ours && wanted) kept.push_back(std::move(t));
    }
    if (kept.empty())
      throw InputError(options.reference_path, "", "no reference trajectory matches a tracked joint of the model");
    reference.trajectories = std::move(kept);
    // Per joint: only the reference instants inside a step between two frames where the
    // joint was tracked (or at a tracked frame) are compared.
    std::vector<kin::AxisComparison> rows;
    for (const kin::Trajectory& trajectory : reference.trajectories) {
      std::vector<bool> tracked_at(instants.size());
      int count = 0;
      for (std::size_t i = 0; i < instants.size(); ++i) {
        tracked_at[i] = joint_tracked(frame_numbers[i], trajectory.name);
        count += tracked_at[i] ? 1 : 0;
      }
      summary.joint_coverage[trajectory.name] = instants.empty() ? 0.0 : static_cast<double>(count) / instants.size();
      kin::TrajectorySet one;
      one.trajectories.push_back({trajectory.name, {}});
      for (std::size_t i = 0; i < reference.times.size(); ++i) {
        const Duration t = reference.times[i];
        const auto upper = std::lower_bound(instants.begin(), instants.end(), t);
        if (upper == instants.end()) continue;
        const auto b = static_cast<std::size_t>(upper - instants.begin());
        const bool ok = *upper == t ? static_cast<bool>(tracked_at[b]) : b > 0 && tracked_at[b] && tracked_at[b - 1];
        if (!ok) continue;
        one.times.push_back(t);
        one.trajectories[0].points.push_back(trajectory.points[i]);
      }
      if (one.times.empty()) {
        kin::AxisComparison none;
        none.name = trajectory.name;
        rows.push_back(none);
        continue;
      }
      for (auto& r : kin::Compare(positions, one)) rows.push_back(std::move(r));
    }
    summary.overall_rmse = WriteComparisonCsv(rows, (out / "comparison.csv").string(), summary.joint_coverage);
    for (const auto& r : rows) summary.joint_rmse[r.name] = r.rmsd_3d;
    if (log) {
      std::fprintf(log, "kinematics: joint-centre error vs %s (mm):\n", options.reference_path.c_str());
      for (const auto& r : rows)
        std::fprintf(log,
                     "  %-18s n %4d  RMSD x %6.1f y %6.1f z %6.1f  3D %6.1f  max %6.1f %6.1f %6.1f  tracked %5.1f %%\n",
                     r.name.c_str(), r.samples, 1e3 * r.rmsd[0], 1e3 * r.rmsd[1], 1e3 * r.rmsd[2], 1e3 * r.rmsd_3d,
                     1e3 * r.max_abs[0], 1e3 * r.max_abs[1], 1e3 * r.max_abs[2],
                     100 * summary.joint_coverage[r.name]);
      std::fprintf(log, "  overall 3D RMSE %.1f mm (tracked frames only; see comparison.csv coverage)\n",
                   1e3 * summary.overall_rmse);
    }
  }
  return summary;
}

}  // namespace swimcap::processing::kinematics
