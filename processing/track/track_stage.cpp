#include "processing/track/track_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <numbers>
#include <regex>
#include <thread>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "common/body/humanoid.h"
#include "common/body/joints_file.h"
#include "common/body/motion.h"
#include "common/body/rotation.h"
#include "common/body/ply.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/io/progress.h"

namespace swimcap::processing::track {

namespace fs = std::filesystem;
using ::swimcap::track::ArticulatedIcp;
using ::swimcap::track::Chain;
using ::swimcap::track::FitResult;
using ::swimcap::track::PointSet;

void TrackStageOptions::Check() const {
  if (hulls_dir.empty()) throw OptionsError("hulls", "required");
  if (out_dir.empty()) throw OptionsError("out", "required");
  if (chain != "swim-right" && chain != "swim-left" && chain != "gait" && chain != "full")
    throw OptionsError("chain", "expected swim-right, swim-left, gait or full, got '" + chain + "'");
  if (first_frame >= 0 && last_frame >= 0 && last_frame < first_frame)
    throw OptionsError("frames", "last frame before the first");
  if (workers < 0 || workers > 64) throw OptionsError("workers", "must be in [0, 64]");
  if (!(data_spacing >= 0)) throw OptionsError("data-spacing", "must be >= 0");
  if (std::isnan(midline_crossing)) throw OptionsError("midline-crossing", "must be a number");
  if (!(motion_prior >= 0) || !std::isfinite(motion_prior)) throw OptionsError("motion-prior", "must be >= 0");
  if (!(hand_lost_rms >= 0) || !std::isfinite(hand_lost_rms)) throw OptionsError("hand-lost-rms", "must be >= 0");
  if (!(min_elbow_angle >= 0 && min_elbow_angle < 180)) throw OptionsError("min-elbow-angle", "must be in [0, 180)");
  if (!up.allFinite() || !(up.norm() > 1e-9)) throw OptionsError("up", "must be a finite non-zero direction");
  if (start_check_frame < 0) throw OptionsError("start-check-frame", "must be >= 0");
  if (!(start_check_gain >= 0)) throw OptionsError("start-check-gain", "must be >= 0");
  if (!(start_check_step >= 0) || !std::isfinite(start_check_step)) throw OptionsError("start-check-step", "must be >= 0");
  if (tracker.min_visible_points < 1) throw OptionsError("min-visible-points", "must be >= 1");
  if (tracker.reacquire_backoff < 0) throw OptionsError("reacquire-backoff", "must be >= 0");
  if (tracker.reacquire_prescreen < 0) throw OptionsError("reacquire-prescreen", "must be >= 0");
  if (!(tracker.reacquire_growth >= 1)) throw OptionsError("reacquire-growth", "must be >= 1");
  if (!(volume_margin >= 0)) throw OptionsError("volume-margin", "must be >= 0");
  if (volume) {
    const Eigen::Vector3d extent = volume->max() - volume->min();
    if (!volume->min().allFinite() || !volume->max().allFinite() || !(extent.minCoeff() > 2 * volume_margin))
      throw OptionsError("volume", "must be a finite box larger than twice volume-margin on every axis");
  }
  icp.Check();
  if (!(model_sampling.points_per_square_metre > 0)) throw OptionsError("model-density", "must be > 0");
}

Chain ChainByName(const std::string& name, const body::BodyModel& model) {
  if (name == "swim-right") return Chain::SwimArm(model, true);
  if (name == "swim-left") return Chain::SwimArm(model, false);
  if (name == "gait") return Chain::GaitLegs(model);
  if (name == "full") return Chain::FullBody(model, model.root());
  throw OptionsError("chain", "expected swim-right, swim-left, gait or full, got '" + name + "'");
}

namespace {

// Rows of a pose CSV grouped by the leading key (0 when there is no key column).
std::map<std::int64_t, body::BodyPose> ReadPoses(const std::string& path, const body::BodyModel& model,
                                                 bool first_only) {
  const CsvTable table = ReadCsvFileWithHeader(path);
  const std::vector<std::string>& columns = table.columns;
  const bool keyed = columns.size() == 8;
  if ((columns.size() != 7 && columns.size() != 8) || columns[keyed ? 1 : 0] != "segment") {
    std::string header;
    for (const auto& c : columns) header += (header.empty() ? "" : ",") + c;
    throw InputError(path, "header", "expected [frame|time,]segment,rx,ry,rz,tx,ty,tz, got '" + header + "'");
  }
  const std::size_t n = model.segments.size();
  std::map<std::int64_t, body::BodyPose> poses;
  std::map<std::int64_t, std::vector<bool>> seen;
  std::int64_t first_key = 0;
  for (std::size_t r = 0; r < table.records.size(); ++r) {
    const CsvRecord& rec = table.records[r];
    const std::size_t o = keyed ? 1 : 0;
    const std::int64_t key = keyed ? static_cast<std::int64_t>(std::llround(table.Number(rec, 0))) : 0;
    if (r == 0) first_key = key;
    if (first_only && key != first_key) continue;
    const std::string& name = table.Text(rec, o);
    const int s = model.FindSegment(name);
    if (s < 0) throw InputError(path, fmt::format("line {}", rec.line), "unknown segment '" + name + "'");
    auto& pose = poses[key];
    auto& have = seen[key];
    if (pose.world_from_segment.empty()) {
      pose.world_from_segment.resize(n);
      have.assign(n, false);
    }
    const Eigen::Vector3d r_vec(table.Number(rec, o + 1), table.Number(rec, o + 2), table.Number(rec, o + 3));
    const Eigen::Vector3d t_vec(table.Number(rec, o + 4), table.Number(rec, o + 5), table.Number(rec, o + 6));
    pose.world_from_segment[s] = Rigid3::FromRotationVector(r_vec, t_vec);
    have[s] = true;
  }
  if (poses.empty()) throw InputError(path, "", "no pose rows");
  for (const auto& [key, have] : seen) {
    for (std::size_t s = 0; s < n; ++s) {
      if (!have[s])
        throw InputError(path, keyed ? columns[0] + " " + std::to_string(key) : "",
                         "segment '" + model.segments[s].name + "' missing");
    }
  }
  return poses;
}

std::map<int, std::string> ListHullFrames(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir, "", "hull folder not found");
  static const std::regex points("frame_([0-9]{6,9})\\.points\\.ply"), mesh("frame_([0-9]{6,9})\\.ply");
  std::map<int, std::string> with_points, with_mesh;
  for (const auto& entry : fs::directory_iterator(dir)) {
    std::smatch m;
    const std::string name = entry.path().filename().string();
    if (std::regex_match(name, m, points)) with_points[std::stoi(m[1].str())] = entry.path().string();
    else if (std::regex_match(name, m, mesh)) with_mesh[std::stoi(m[1].str())] = entry.path().string();
  }
  return with_points.empty() ? with_mesh : with_points;
}

PointSet ReadPointSet(const std::string& path) {
  Result<body::Mesh> mesh = body::ReadPlyFile(path);
  if (!mesh) throw InputError(path, "", mesh.error().message);
  PointSet data;
  data.points_in_world = std::move(mesh->vertices);
  if (mesh->normals.size() == data.points_in_world.size()) data.normals_in_world = std::move(mesh->normals);
  return data;
}

// Mean and principal axes (columns, decreasing variance, right-handed) of points.
void PrincipalFrame(const std::vector<Eigen::Vector3d>& points, Eigen::Vector3d& mean, Eigen::Matrix3d& axes) {
  mean.setZero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
  axes.col(0) = solver.eigenvectors().col(2);
  axes.col(1) = solver.eigenvectors().col(1);
  axes.col(2) = axes.col(0).cross(axes.col(1));
}

// Template postures for the automatic start and the re-acquisition of out-of-view
// segments: the crawl's at 8 phases for swim chains (the humanoid's topology is
// required; in the crawl's world, z up, prone), else the rest posture.
std::vector<body::Posture> TemplatePostures(const body::BodyModel& model, const std::string& chain, bool* prone,
                                            int phases = 8) {
  std::vector<body::Posture> out;
  if (prone) *prone = false;
  if (chain.rfind("swim", 0) == 0 && model.segments.size() == body::kHumanoidSegmentCount) {
    const body::FrontCrawlMotion swim;
    bool same = true;
    for (std::size_t s = 0; s < model.segments.size(); ++s) same = same && model.segments[s].name == swim.model().segments[s].name;
    if (same) {
      for (int k = 0; k < phases; ++k) {
        out.push_back(swim.PostureAt(swim.period() * k / phases));
        out.back().world_from_root.translation.setZero();
      }
      if (prone) *prone = true;
      return out;
    }
  }
  out.push_back(body::Posture::Rest(model));
  return out;
}

}  // namespace

body::BodyPose ReadPoseCsv(const std::string& path, const body::BodyModel& model) {
  return ReadPoses(path, model, true).begin()->second;
}

std::map<std::int64_t, body::BodyPose> ReadPoseSequenceCsv(const std::string& path, const body::BodyModel& model) {
  return ReadPoses(path, model, false);
}

namespace {

// How well a fit explains a frame's data, as the automatic start ranks its candidates:
// the whole body's explained RMS (ArticulatedIcp::Explain) + 10 mm per lost segment, m.
double StartScore(const ArticulatedIcp& icp, const PointSet& data, const FitResult& fit) {
  int lost = 0;
  for (const auto& s : fit.segments) lost += s.lost ? 1 : 0;
  return icp.Explain(data, fit.pose).rms + 0.01 * lost;
}

// The largest distance of a step of `path` (consecutive positions) from the median step
// (per axis); 0 with fewer than two steps.
double LargestStepDeviation(const std::vector<Eigen::Vector3d>& path) {
  if (path.size() < 3) return 0;
  std::vector<Eigen::Vector3d> steps;
  for (std::size_t i = 1; i < path.size(); ++i) steps.push_back(path[i] - path[i - 1]);
  Eigen::Vector3d median = Eigen::Vector3d::Zero();
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> v;
    for (const auto& step : steps) v.push_back(step[axis]);
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    median[axis] = v[v.size() / 2];
  }
  double largest = 0;
  for (const auto& step : steps) largest = std::max(largest, (step - median).norm());
  return largest;
}

// Automatic first-frame start: every template posture, its surface principal axes put
// on the hull's in the 4 right-handed sign choices, a short fit each (with the
// out-of-view handling: an arm above the water is not fitted); the candidate whose whole
// body explains the data best (ArticulatedIcp::Explain, + 10 mm per lost segment) wins.
// Swim chains keep only the prone candidates (the crawl template's up, +z, within 60 deg
// of the world's `up`): a swimmer rolled onto the back with the arms swapped explains a
// hull with one arm under water about as well (the demo take's first sets did exactly
// that, the left arm tracked as the right).
body::BodyPose AutomaticStart(const ::swimcap::track::TrackModel& track_model, const ArticulatedIcp& icp,
                              const std::string& chain_name, const PointSet& data,
                              const ::swimcap::track::TrackerOptions& tracker_options, const Eigen::Vector3d& up,
                              std::FILE* log, double* score_out = nullptr) {
  // Every candidate's fit searches the same data: one tree.
  if (!data.index)
    return AutomaticStart(track_model, icp, chain_name, IndexPoints(data), tracker_options, up, log, score_out);
  const body::BodyModel& model = *track_model.body;
  Eigen::Vector3d data_mean;
  Eigen::Matrix3d data_axes;
  PrincipalFrame(data.points_in_world, data_mean, data_axes);
  ::swimcap::track::IcpOptions quick = icp.options();
  quick.max_iterations = 8;
  const ArticulatedIcp coarse(track_model, icp.chain(), quick);
  ::swimcap::track::TrackerOptions visibility = tracker_options;
  visibility.reacquire_poses.clear();
  visibility.workspace = {};  // judged in the fitted torso's frame: no reference for a coarse start
  ::swimcap::track::VisibilityFitter fitter(coarse, visibility);
  const std::array<Eigen::Vector3d, 4> flips = {Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, -1, -1),
                                                Eigen::Vector3d(-1, 1, -1), Eigen::Vector3d(-1, -1, 1)};
  bool prone = false;
  const std::vector<body::Posture> postures = TemplatePostures(model, chain_name, &prone);
  body::BodyPose best;
  double best_score = std::numeric_limits<double>::infinity();
  int candidates = 0;
  for (const body::Posture& posture : postures) {
    const body::BodyPose pose = body::ForwardKinematics(model, posture);
    std::vector<Eigen::Vector3d> surface;
    for (std::size_t i = 0; i < track_model.point_in_segment.size(); ++i) {
      surface.push_back(pose.world_from_segment[track_model.segment[i]] * track_model.point_in_segment[i]);
    }
    Eigen::Vector3d model_mean;
    Eigen::Matrix3d model_axes;
    PrincipalFrame(surface, model_mean, model_axes);
    for (const auto& flip : flips) {
      Rigid3 move;
      move.rotation = data_axes * flip.asDiagonal() * model_axes.transpose();
      move.translation = data_mean - move.rotation * model_mean;
      if (prone && (move.rotation * Eigen::Vector3d::UnitZ()).dot(up) < 0.5) continue;
      // A body partly outside the carving volume (the swimmer's legs behind its end) gives
      // data of only the part inside: the principal frame of the model's own surface
      // inside the volume is put on the data's (the axes' signs kept nearest the current
      // placement), which moves what is inside, until the placement settles (along a cut
      // body each step halves the offset; the demo take's start had the trunk 0.37 m off
      // and turned without it).
      if (const auto& box = icp.options().observed) {
        for (int step = 0; step < 10; ++step) {
          std::vector<Eigen::Vector3d> inside;
          for (const Eigen::Vector3d& p : surface) {
            if (box->contains(move * p)) inside.push_back(p);
          }
          if (inside.size() < 10) break;
          Eigen::Vector3d inside_mean;
          Eigen::Matrix3d inside_axes;
          PrincipalFrame(inside, inside_mean, inside_axes);
          Rigid3 next = move;
          double closest = -std::numeric_limits<double>::infinity();
          for (const auto& f : flips) {
            const Eigen::Matrix3d r = data_axes * f.asDiagonal() * inside_axes.transpose();
            const double agreement = (r.transpose() * move.rotation).trace();
            if (agreement > closest) closest = agreement, next.rotation = r;
          }
          next.translation = data_mean - next.rotation * inside_mean;
          const double change = (next.translation - move.translation).norm() +
                                body::LogSO3(next.rotation * move.rotation.transpose()).norm() * 0.5;
          move = next;
          if (change < 1e-3) break;
        }
      }
      body::BodyPose start = pose;
      for (auto& w : start.world_from_segment) w = move * w;
      const FitResult fit = fitter.Fit(data, start);
      ++candidates;
      const double score = StartScore(coarse, data, fit);
      if (score < best_score) {
        best_score = score;
        best = fit.pose;
      }
    }
  }
  if (candidates == 0) throw InputError("track", "automatic start", "no candidate posture is prone (check the world's up axis)");
  if (score_out) *score_out = best_score;
  if (log)
    std::fprintf(log, "track: automatic start: %d candidates, best explained residual score %.1f mm\n", candidates,
                 1e3 * best_score);
  return best;
}

void WriteOrThrow(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) throw InputError(path, "", "cannot write the file");
}

}  // namespace

TrackStageSummary RunTrackStage(const TrackStageOptions& options, std::FILE* log) {
  options.Check();
  body::BodyModel model;
  if (options.model_path.empty()) {
    model = body::DefaultHumanoid();
  } else {
    Result<body::BodyModel> read = body::ReadJointsFile(options.model_path);
    if (!read) throw InputError(options.model_path, "", read.error().message);
    model = std::move(*read);
  }
  std::map<int, std::string> frames = ListHullFrames(options.hulls_dir);
  for (auto it = frames.begin(); it != frames.end();) {
    const bool keep = (options.first_frame < 0 || it->first >= options.first_frame) &&
                      (options.last_frame < 0 || it->first <= options.last_frame);
    it = keep ? std::next(it) : frames.erase(it);
  }
  if (frames.empty())
    throw InputError(options.hulls_dir, "", "no frame_NNNNNN.points.ply (or .ply) files in the frame range");

  Chain chain = ChainByName(options.chain, model);
  const bool swim = options.chain.rfind("swim", 0) == 0;
  const std::string side = options.chain == "swim-left" ? "left_" : "right_";  // the swim arm's
  bool jointed_ends = false;
  if (options.match_pelvis_head && swim) {
    jointed_ends = options.pelvis_head_joints && model.FindSegment("torso") >= 0;
    for (const char* name : {"pelvis", "head"}) {
      const int s = model.FindSegment(name);
      if (s >= 0) chain.matched[s] = true;
      if (s >= 0 && options.pelvis_head_joints) chain.active[s] = true;
    }
  }
  ::swimcap::track::IcpOptions icp_options = options.icp;
  if (swim && options.motion_prior > 0) {
    icp_options.start_stiffness = options.motion_prior;
    icp_options.start_segments.assign(model.segments.size(), false);
    for (const char* name : {"upper_arm", "forearm", "hand"}) {
      if (const int s = model.FindSegment(side + name); s >= 0) icp_options.start_segments[s] = true;
    }
  }
  icp_options.threads = options.workers > 0 ? options.workers
                                            : std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, 8);
  std::optional<Eigen::AlignedBox3d> observed;
  if (options.volume) {
    observed = Eigen::AlignedBox3d(options.volume->min().array() + options.volume_margin,
                                   options.volume->max().array() - options.volume_margin);
    icp_options.observed = observed;
  }
  const ::swimcap::track::TrackModel track_model = ::swimcap::track::BuildTrackModel(model, options.model_sampling);
  const ArticulatedIcp icp(track_model, chain, icp_options);

  fs::create_directories(options.out_dir);
  const fs::path out(options.out_dir);
  if (Status s = body::WriteJointsFile(model, (out / "model.json").string()); !s)
    throw InputError((out / "model.json").string(), "", s.error().message);
  {
    const std::string chain_path = (out / "chain.csv").string();
    std::ofstream chain_csv(chain_path);
    chain_csv << "segment,joint,active,matched\n";
    for (std::size_t s = 0; s < model.segments.size(); ++s) {
      chain_csv << fmt::format("{},{},{},{}\n", model.segments[s].name, model.segments[s].joint,
                               chain.active[s] || static_cast<int>(s) == chain.root ? 1 : 0, chain.matched[s] ? 1 : 0);
    }
    WriteOrThrow(chain_csv, chain_path);
  }
  const std::string poses_path = (out / "poses.csv").string(), joints_path = (out / "joints.csv").string(),
                    fit_path = (out / "fit.csv").string(), track_path = (out / "track.csv").string();
  std::ofstream poses(poses_path), joints(joints_path), fits(fit_path), track(track_path);
  poses << "frame,segment,rx,ry,rz,tx,ty,tz\n";
  joints << "frame,joint,x,y,z\n";
  fits << "frame,segment,matched,rms_mm,correspondences,lost,kept,out_of_view\n";
  track << "frame,points,iterations,converged,rms_mm,lost_segments,kept_segments,low_confidence,attempts,"
           "out_of_view_segments,ms\n";

  TrackStageSummary summary;
  ProgressBar progress("track", static_cast<long>(frames.size()), log);
  ::swimcap::track::TrackerOptions tracker_options = options.tracker;
  if (swim) tracker_options.partial_reacquire = true;
  // A jointed pelvis is nearer the model root than the torso, which stays the anchor.
  if (jointed_ends) {
    tracker_options.anchor = model.FindSegment("torso");
    for (const char* name : {"pelvis", "head"}) {
      if (const int s = model.FindSegment(name); s >= 0) tracker_options.reacquire_turning.push_back(s);
    }
  }
  if (swim && options.midline_crossing >= 0) {
    tracker_options.workspace =
        ::swimcap::track::SwimArmWorkspace(model, options.chain != "swim-left", options.midline_crossing);
    tracker_options.workspace.min_fold = options.min_elbow_angle * std::numbers::pi / 180;
  }
  if (tracker_options.out_of_view && tracker_options.reacquire_poses.empty()) {
    for (const body::Posture& posture : TemplatePostures(model, options.chain, nullptr)) {
      tracker_options.reacquire_poses.push_back(body::ForwardKinematics(model, posture));
    }
  }
  double total_ms = 0, total_rms = 0;
  // One frame's fit and how it was made, written in frame order.
  struct FrameOut {
    int frame = 0;
    FitResult fit;
    int attempts = 1;
    double ms = 0;
    std::size_t points = 0;
  };
  auto load = [&](const std::string& path) {
    const PointSet all = ReadPointSet(path);
    if (all.points_in_world.empty()) throw InputError(path, "", "empty hull point set (nothing to track)");
    PointSet data = ::swimcap::track::SubsampleGrid(
        observed ? ::swimcap::track::CropToVolume(all, *options.volume, options.volume_margin) : all, options.data_spacing);
    if (data.points_in_world.empty())
      throw InputError(path, "", "no hull point inside the tracking volume less its margin (is the volume the hulls' own?)");
    return data;
  };
  // The swim arm's hand is reported lost above hand_lost_rms; the tracker's own decisions
  // (retries, re-acquisition, start scores) keep icp.lost_rms (see the option).
  const int reported_hand = swim && options.hand_lost_rms > 0 ? model.FindSegment(side + "hand") : -1;
  auto write = [&](const FrameOut& r) {
    const int frame = r.frame;
    const FitResult& fit = r.fit;
    if (r.attempts > 1) ++summary.retried;
    std::string lost, kept, unseen;
    for (std::size_t s = 0; s < model.segments.size(); ++s) {
      const Rigid3& w = fit.pose.world_from_segment[s];
      const Eigen::Vector3d rv = w.RotationVector();
      poses << fmt::format("{},{},{:.12f},{:.12f},{:.12f},{:.9f},{:.9f},{:.9f}\n", frame, model.segments[s].name, rv.x(),
                           rv.y(), rv.z(), w.translation.x(), w.translation.y(), w.translation.z());
      const auto& sf = fit.segments[s];
      const bool segment_lost = sf.lost || (static_cast<int>(s) == reported_hand && sf.matched && !sf.out_of_view &&
                                            sf.rms > options.hand_lost_rms);
      fits << fmt::format("{},{},{},{:.3f},{},{},{},{}\n", frame, model.segments[s].name, sf.matched ? 1 : 0,
                          1e3 * sf.rms, sf.correspondences, segment_lost ? 1 : 0, sf.kept_prediction ? 1 : 0,
                          sf.out_of_view ? 1 : 0);
      if (sf.out_of_view) unseen += (unseen.empty() ? "" : ";") + model.segments[s].name;
      if (segment_lost) lost += (lost.empty() ? "" : ";") + model.segments[s].name;
      if (sf.kept_prediction) kept += (kept.empty() ? "" : ";") + model.segments[s].name;
    }
    for (const auto& j : body::JointCentresInWorld(model, fit.pose)) {
      joints << fmt::format("{},{},{:.9f},{:.9f},{:.9f}\n", frame, j.joint, j.point_in_world.x(), j.point_in_world.y(),
                            j.point_in_world.z());
    }
    const bool low_confidence = fit.non_finite || !kept.empty();
    track << fmt::format("{},{},{},{},{:.3f},{},{},{},{},{},{:.2f}\n", frame, r.points, fit.iterations,
                         fit.converged ? 1 : 0, 1e3 * fit.rms, lost, kept, low_confidence ? 1 : 0, r.attempts, unseen,
                         r.ms);
    if (!unseen.empty()) ++summary.out_of_view;
    if (low_confidence) {
      ++summary.low_confidence;
      if (log)
        std::fprintf(log, "track: frame %d: %s kept the predicted pose of %s\n", frame,
                     fit.non_finite ? "non-finite solve," : "too few correspondences,", kept.c_str());
    }
    if (!lost.empty()) {
      ++summary.diverged;
      if (log) std::fprintf(log, "track: frame %d: lost fit of %s\n", frame, lost.c_str());
    }
    ++summary.frames;
    total_ms += r.ms;
    total_rms += fit.rms;
    progress.Advance();
  };
  auto elapsed_ms = [](std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  };
  const std::vector<std::pair<int, std::string>> ordered(frames.begin(), frames.end());
  const bool automatic = options.init_pose_path.empty();
  const std::size_t check_at = static_cast<std::size_t>(options.start_check_frame);
  const bool check = automatic && check_at > 0 && check_at < ordered.size();
  const int torso = model.FindSegment("torso") >= 0 ? model.FindSegment("torso") : chain.root;
  auto tracker = std::make_unique<::swimcap::track::SequenceTracker>(icp, tracker_options);
  int searches = 0, reacquired = 0;  // of trackers whose fits were discarded or finished
  std::vector<FrameOut> held;        // the frames before check_at, until the check
  for (std::size_t k = 0; k < ordered.size(); ++k) {
    const auto& [frame, path] = ordered[k];
    const PointSet data = IndexPoints(load(path));
    const auto t0 = std::chrono::steady_clock::now();
    FrameOut r{frame, {}, 1, 0, data.points_in_world.size()};
    if (k == 0) {
      const body::BodyPose start = automatic ? AutomaticStart(track_model, icp, options.chain, data, tracker_options,
                                                              options.up.normalized(), log)
                                             : ReadPoseCsv(options.init_pose_path, model);
      r.fit = tracker->Next(data, &start);
    } else {
      r.fit = tracker->Next(data);
    }
    r.attempts = tracker->last_attempts();
    r.ms = elapsed_ms(t0);
    if (check && k < check_at) {
      held.push_back(std::move(r));
      continue;
    }
    if (check && k == check_at) {
      // The second opinion: a fresh automatic start on this frame.
      const auto t1 = std::chrono::steady_clock::now();
      double second_score = 0;
      const body::BodyPose second = AutomaticStart(track_model, icp, options.chain, data, tracker_options,
                                                   options.up.normalized(), nullptr, &second_score);
      const double tracked_score = StartScore(icp, data, r.fit);
      const double apart = (second.world_from_segment[torso].translation - r.fit.pose.world_from_segment[torso].translation).norm();
      const bool better = second_score + options.start_check_gain < tracked_score;
      const bool replace = better && apart > tracker_options.max_anchor_step;
      // A start that was wrong but from which the tracking found the body by this frame:
      // the torso's steps so far are not those of a swimmer (one slid 0.25 m back onto the
      // body over frames 1-7 while its steps at the truth vary by a few mm).
      std::vector<Eigen::Vector3d> torso_path;
      for (const FrameOut& h : held) torso_path.push_back(h.fit.pose.world_from_segment[torso].translation);
      torso_path.push_back(r.fit.pose.world_from_segment[torso].translation);
      const double uneven = LargestStepDeviation(torso_path);
      const bool slid = options.start_check_step > 0 && uneven > options.start_check_step;
      if (replace || slid) {
        if (log && replace)
          std::fprintf(log,
                       "track: frame %d: the automatic start there explains the data better (%.1f against %.1f mm) with "
                       "the torso %.0f mm away: frames %d-%d tracked again backward from it\n",
                       frame, 1e3 * second_score, 1e3 * tracked_score, 1e3 * apart, ordered.front().first,
                       ordered[k - 1].first);
        if (log && !replace)
          std::fprintf(log,
                       "track: frame %d: the torso's steps since the start differ by up to %.0f mm: frames %d-%d tracked "
                       "again backward from %s\n",
                       frame, 1e3 * uneven, ordered.front().first, ordered[k - 1].first,
                       better ? "a new start there" : "its fit");
        summary.restarted = true;
        searches += tracker->reacquire_searches();
        reacquired += tracker->reacquired();
        // Backward: this frame from the new start (or its tracked fit), then the earlier
        // frames in reverse.
        const body::BodyPose from = better ? second : r.fit.pose;
        ::swimcap::track::SequenceTracker back(icp, tracker_options);
        back.Next(data, &from);
        std::vector<FrameOut> earlier;
        for (std::size_t b = k; b-- > 0;) {
          const PointSet d = IndexPoints(load(ordered[b].second));
          const auto tb = std::chrono::steady_clock::now();
          FrameOut e{ordered[b].first, back.Next(d), 1, 0, d.points_in_world.size()};
          e.attempts = back.last_attempts();
          e.ms = elapsed_ms(tb);
          earlier.push_back(std::move(e));
        }
        searches += back.reacquire_searches();
        reacquired += back.reacquired();
        for (auto it = earlier.rbegin(); it != earlier.rend(); ++it) write(*it);
        // Forward from the new start (from this frame's fit, the forward tracking goes on).
        if (better) {
          tracker = std::make_unique<::swimcap::track::SequenceTracker>(icp, tracker_options);
          r.fit = tracker->Next(data, &second);
          r.attempts = tracker->last_attempts();
        }
      } else {
        if (log)
          std::fprintf(log, "track: frame %d: the start checked (a new start there %.1f mm, the tracked fit %.1f mm, "
                       "torso %.0f mm apart, its steps within %.0f mm)\n", frame, 1e3 * second_score, 1e3 * tracked_score,
                       1e3 * apart, 1e3 * uneven);
        for (const FrameOut& h : held) write(h);
      }
      held.clear();
      r.ms += elapsed_ms(t1);
    }
    write(r);
  }
  for (const FrameOut& h : held) write(h);  // a range too short for the check
  progress.Finish();
  WriteOrThrow(poses, poses_path);
  WriteOrThrow(joints, joints_path);
  WriteOrThrow(fits, fit_path);
  WriteOrThrow(track, track_path);
  summary.reacquire_searches = searches + tracker->reacquire_searches();
  summary.reacquired = reacquired + tracker->reacquired();
  summary.mean_ms_per_frame = total_ms / summary.frames;
  summary.mean_rms_mm = 1e3 * total_rms / summary.frames;
  return summary;
}

}  // namespace swimcap::processing::track
