#include "processing/track/articulated_icp.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <unordered_map>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "common/body/rotation.h"
#include "common/body/surface.h"
#include "processing/io/input_error.h"
#include "processing/io/point_kdtree.h"
#include "processing/io/worker_pool.h"

namespace swimcap::track {
namespace {

using body::BodyModel;
using body::BodyPose;
using Eigen::Matrix3d;
using Eigen::Vector3d;

using Index = processing::io::PointIndex;

}  // namespace

// The model points of one segment in its own frame, indexed once: data-to-model matching
// queries each data point in the frames of the segments whose (segment-frame) bounding
// box is closer than the best match so far, so no tree is rebuilt per iteration.
struct ArticulatedIcp::SegmentIndex {
  std::vector<Vector3d> points;       // in the segment frame
  std::vector<std::uint32_t> model;   // index into the TrackModel arrays
  Eigen::AlignedBox3d box;
  std::unique_ptr<Index> index;
};

namespace {

Matrix3d Skew(const Vector3d& v) {
  Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

// The normal-equation sums of one segment's pairs in its origin twist (w0, v0), split so
// that a pair costs a rank-one update and a few moments instead of 6x6 products:
//   plane term  J = [r x n; n]:        M += w J J^T,  g += w plane J;
//   point term  J = [-[r]x  I] (3x6):  M += w J^T J = w [[|r|^2 I - r r^T, [r]x], [-[r]x, I]],
//                                      g += w J^T d = w [r x d; d],
// so the point term needs only sum w, sum w r, sum w r r^T, sum w r x d and sum w d.
struct SegmentMoments {
  Mat6 plane_m = Mat6::Zero();  // upper triangle only until Add
  Vec6 plane_g = Vec6::Zero();
  double w = 0;
  Vector3d r = Vector3d::Zero();
  Matrix3d rr = Matrix3d::Zero();
  Vector3d r_cross_d = Vector3d::Zero(), d = Vector3d::Zero();

  bool empty() const { return w == 0; }
  void AddPair(double weight, const Vector3d& arm, const Vector3d& normal, double plane, const Vector3d& offset) {
    Vec6 j;
    j.head<3>() = arm.cross(normal);
    j.tail<3>() = normal;
    plane_m.selfadjointView<Eigen::Upper>().rankUpdate(j, weight);
    plane_g.noalias() += (weight * plane) * j;
    w += weight;
    r.noalias() += weight * arm;
    rr.noalias() += (weight * arm) * arm.transpose();
    r_cross_d.noalias() += weight * arm.cross(offset);
    d.noalias() += weight * offset;
  }
  void Merge(const SegmentMoments& o) {
    plane_m += o.plane_m;
    plane_g += o.plane_g;
    w += o.w;
    r += o.r;
    rr += o.rr;
    r_cross_d += o.r_cross_d;
    d += o.d;
  }
  // M and g of plane + wp * point.
  void Add(double wp, Mat6& m, Vec6& g) const {
    m = plane_m.selfadjointView<Eigen::Upper>();
    m.block<3, 3>(0, 0) += wp * (rr.trace() * Matrix3d::Identity() - rr);
    m.block<3, 3>(0, 3) += wp * Skew(r);
    m.block<3, 3>(3, 0) -= wp * Skew(r);
    m.block<3, 3>(3, 3) += (wp * w) * Matrix3d::Identity();
    g = plane_g;
    g.head<3>() += wp * r_cross_d;
    g.tail<3>() += wp * d;
  }
};

// Data-parallel loops run in fixed blocks (at most kMaxBlocks of at least kMinBlock
// items) whatever the thread count, and per-block pair lists and partial sums are merged
// in block order: a fit is the same for any number of threads. The blocks go to the
// shared worker pool in turn, so a slow block (data near many segments) does not hold
// an idle thread.
constexpr int kMaxBlocks = 16;
constexpr std::size_t kMinBlock = 256;

int Blocks(std::size_t n) { return static_cast<int>(std::clamp<std::size_t>(n / kMinBlock, 1, kMaxBlocks)); }

// Runs body(begin, end, block) over the Blocks(n) blocks of [0, n), on `pool` when given.
void ParallelFor(processing::io::WorkerPool* pool, std::size_t n,
                 const std::function<void(std::size_t, std::size_t, int)>& body) {
  const int blocks = Blocks(n);
  const std::size_t chunk = (n + blocks - 1) / blocks;
  processing::io::RunTasks(blocks > 1 ? pool : nullptr, blocks, [&](int b, int) {
    const auto at = static_cast<std::size_t>(b);
    body(std::min(n, chunk * at), std::min(n, chunk * (at + 1)), b);
  });
}

// One pool per thread count for every solver in the process (a tracker keeps a solver
// per set of visible segments): threads - 1 workers that sleep between jobs.
std::shared_ptr<processing::io::WorkerPool> SharedPool(int threads) {
  if (threads <= 1) return nullptr;
  static std::mutex mutex;
  static std::map<int, std::weak_ptr<processing::io::WorkerPool>> pools;
  std::lock_guard<std::mutex> lock(mutex);
  std::shared_ptr<processing::io::WorkerPool> pool = pools[threads].lock();
  if (!pool) {
    pool = std::make_shared<processing::io::WorkerPool>(threads);
    pools[threads] = pool;
  }
  return pool;
}

// Returns the adjacent segments (anatomical parent and children).
std::vector<std::vector<int>> Adjacency(const BodyModel& model) {
  std::vector<std::vector<int>> adjacent(model.segments.size());
  for (std::size_t s = 0; s < model.segments.size(); ++s) {
    const int p = model.segments[s].parent;
    if (p >= 0) {
      adjacent[s].push_back(p);
      adjacent[p].push_back(static_cast<int>(s));
    }
  }
  return adjacent;
}

double Huber(double r, double delta) { return std::abs(r) <= delta ? 1.0 : delta / std::abs(r); }

}  // namespace

Matrix3d NearestRotation(const Matrix3d& m) {
  const Eigen::JacobiSVD<Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Matrix3d u = svd.matrixU();
  const Matrix3d v = svd.matrixV();
  if ((u * v.transpose()).determinant() < 0) u.col(2) = -u.col(2);
  return u * v.transpose();
}

bool IsFinite(const BodyPose& pose) {
  return std::all_of(pose.world_from_segment.begin(), pose.world_from_segment.end(),
                     [](const Rigid3& w) { return w.rotation.allFinite() && w.translation.allFinite(); });
}

TrackModel BuildTrackModel(const BodyModel& model, const TrackModelOptions& options) {
  if (!(options.points_per_square_metre > 0)) {
    throw processing::OptionsError("points_per_square_metre", "must be > 0");
  }
  TrackModel out;
  out.body = &model;
  const BodyPose rest = body::ForwardKinematics(model, body::Posture::Rest(model));
  const body::PosedPrimitives all = body::Pose(model, rest);
  const auto adjacent = Adjacency(model);
  for (int s = 0; s < static_cast<int>(model.segments.size()); ++s) {
    body::PosedPrimitives own, neighbours;
    for (const auto& c : all.capsules) {
      if (c.segment == s) own.capsules.push_back(c);
      if (std::find(adjacent[s].begin(), adjacent[s].end(), c.segment) != adjacent[s].end()) {
        neighbours.capsules.push_back(c);
      }
    }
    for (const auto& e : all.ellipsoids) {
      if (e.segment == s) own.ellipsoids.push_back(e);
      if (std::find(adjacent[s].begin(), adjacent[s].end(), e.segment) != adjacent[s].end()) {
        neighbours.ellipsoids.push_back(e);
      }
    }
    body::SurfaceSamplingOptions sampling;
    sampling.points_per_square_metre = options.points_per_square_metre;
    sampling.seed = options.seed + static_cast<std::uint64_t>(s);
    sampling.outer_surface_only = true;
    const Rigid3 segment_from_world = rest.world_from_segment[s].Inverse();
    for (const auto& sample : body::SampleSurface(own, sampling)) {
      if (neighbours.Contains(sample.point_in_world)) continue;
      out.point_in_segment.push_back(segment_from_world * sample.point_in_world);
      out.normal_in_segment.push_back(segment_from_world.rotation * sample.normal_in_world);
      out.segment.push_back(s);
    }
  }
  return out;
}

PointSet IndexPoints(PointSet data) {
  data.index = std::make_shared<const processing::io::OwnedPointIndex>(data.points_in_world);
  return data;
}

const processing::io::PointIndex& IndexOf(const PointSet& data, std::optional<processing::io::PointIndex>& own) {
  if (data.index && data.index->Indexes(data.points_in_world)) return data.index->index();
  return own.emplace(data.points_in_world);
}

PointSet SubsampleGrid(const PointSet& data, double spacing) {
  if (!(spacing > 0)) return data;
  const bool normals = data.normals_in_world.size() == data.points_in_world.size();
  std::unordered_map<std::uint64_t, std::uint32_t> cells;  // cell key -> kept point
  cells.reserve(data.points_in_world.size());
  PointSet out;
  for (std::size_t i = 0; i < data.points_in_world.size(); ++i) {
    const Vector3d& p = data.points_in_world[i];
    // 21 bits per axis: +-10 km at 1 cm spacing.
    auto cell = [&](int a) {
      return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(p[a] / spacing)) + (1 << 20)) & 0x1fffff;
    };
    const std::uint64_t key = cell(0) | cell(1) << 21 | cell(2) << 42;
    if (!cells.emplace(key, static_cast<std::uint32_t>(i)).second) continue;
    out.points_in_world.push_back(p);
    if (normals) out.normals_in_world.push_back(data.normals_in_world[i]);
  }
  return out;
}

PointSet CropToVolume(const PointSet& data, const Eigen::AlignedBox3d& volume, double margin) {
  const bool normals = data.normals_in_world.size() == data.points_in_world.size();
  const Eigen::AlignedBox3d inner(volume.min().array() + margin, volume.max().array() - margin);
  PointSet out;
  for (std::size_t i = 0; i < data.points_in_world.size(); ++i) {
    if (!inner.contains(data.points_in_world[i])) continue;
    out.points_in_world.push_back(data.points_in_world[i]);
    if (normals) out.normals_in_world.push_back(data.normals_in_world[i]);
  }
  return out;
}

Chain Chain::SwimArm(const BodyModel& model, bool right) {
  const std::string side = right ? "right_" : "left_";
  const int hand = model.FindSegment(side + "hand"), forearm = model.FindSegment(side + "forearm"),
            upper = model.FindSegment(side + "upper_arm"), torso = model.FindSegment("torso");
  if (hand < 0 || forearm < 0 || upper < 0 || torso < 0) {
    throw std::invalid_argument("Chain::SwimArm: model lacks hand/forearm/upper_arm/torso segments");
  }
  Chain chain;
  chain.root = hand;
  chain.active.assign(model.segments.size(), false);
  for (int s : {hand, forearm, upper, torso}) chain.active[s] = true;
  chain.matched = chain.active;
  return chain;
}

Chain Chain::GaitLegs(const BodyModel& model) {
  Chain chain;
  chain.root = model.root();
  chain.active.assign(model.segments.size(), false);
  chain.active[chain.root] = true;
  for (const char* name : {"right_thigh", "right_shank", "right_foot", "left_thigh", "left_shank", "left_foot"}) {
    const int s = model.FindSegment(name);
    if (s < 0) throw std::invalid_argument(std::string("Chain::GaitLegs: model lacks segment ") + name);
    chain.active[s] = true;
  }
  chain.matched.assign(model.segments.size(), true);
  return chain;
}

Chain Chain::FullBody(const BodyModel& model, int root) {
  Chain chain;
  chain.root = root;
  chain.active.assign(model.segments.size(), true);
  chain.matched.assign(model.segments.size(), true);
  return chain;
}

void Chain::Check(const BodyModel& model) const {
  const std::size_t n = model.segments.size();
  if (root < 0 || static_cast<std::size_t>(root) >= n) throw std::invalid_argument("Chain: root out of range");
  if (active.size() != n || matched.size() != n) {
    throw std::invalid_argument("Chain: active/matched must have one entry per segment");
  }
  if (std::none_of(matched.begin(), matched.end(), [](bool b) { return b; })) {
    throw std::invalid_argument("Chain: no segment is matched");
  }
}

void IcpOptions::Check() const {
  using processing::OptionsError;
  if (max_iterations < 1) throw OptionsError("max_iterations", "must be >= 1");
  if (lm_steps_per_iteration < 1) throw OptionsError("lm_steps_per_iteration", "must be >= 1");
  if (!(max_distance > 0)) throw OptionsError("max_distance", "must be > 0");
  if (!(min_normal_dot >= -1 && min_normal_dot <= 1)) throw OptionsError("min_normal_dot", "must be in [-1, 1]");
  if (!(huber_delta > 0)) throw OptionsError("huber_delta", "must be > 0");
  if (!(point_to_point_weight >= 0)) throw OptionsError("point_to_point_weight", "must be >= 0");
  if (!(rotation_weight > 0)) throw OptionsError("rotation_weight", "must be > 0");
  if (!(translation_limit >= 0)) throw OptionsError("translation_limit", "must be >= 0");
  if (!(shoulder_translation_limit >= 0)) throw OptionsError("shoulder_translation_limit", "must be >= 0");
  if (!(translation_stiffness >= 0)) throw OptionsError("translation_stiffness", "must be >= 0");
  if (!(joint_limit_stiffness >= 0)) throw OptionsError("joint_limit_stiffness", "must be >= 0");
  if (!(start_stiffness >= 0) || !std::isfinite(start_stiffness))
    throw OptionsError("start_stiffness", "must be finite and >= 0");
  if (!(convergence_translation > 0)) throw OptionsError("convergence_translation", "must be > 0");
  if (threads < 1 || threads > 64) throw OptionsError("threads", "must be in [1, 64]");
  if (coarse_stride < 1) throw OptionsError("coarse_stride", "must be >= 1");
  if (!(coarse_until > 0)) throw OptionsError("coarse_until", "must be > 0");
  if (!(lost_rms > 0)) throw OptionsError("lost_rms", "must be > 0");
  if (lost_min_correspondences < 0) throw OptionsError("lost_min_correspondences", "must be >= 0");
  if (!(trunk_bend_limit >= 0 && trunk_bend_limit <= std::numbers::pi / 2))
    throw OptionsError("trunk_bend_limit", "must be in [0, pi/2] rad");
  if (observed && (observed->isEmpty() || !observed->min().allFinite() || !observed->max().allFinite()))
    throw OptionsError("observed", "must be a finite box with min <= max");
}

ArticulatedIcp::ArticulatedIcp(const TrackModel& model, Chain chain, IcpOptions options)
    : model_(model), chain_(std::move(chain)), options_(options) {
  if (model_.body == nullptr) throw std::invalid_argument("ArticulatedIcp: TrackModel without body");
  const BodyModel& body = *model_.body;
  chain_.Check(body);
  options_.Check();
  pool_ = SharedPool(options_.threads);
  const int n = static_cast<int>(body.segments.size());
  const auto adjacent = Adjacency(body);
  tree_parent_.assign(n, -1);
  std::vector<bool> seen(n, false);
  order_ = {chain_.root};
  seen[chain_.root] = true;
  for (std::size_t i = 0; i < order_.size(); ++i) {
    for (int next : adjacent[order_[i]]) {
      if (!seen[next]) {
        seen[next] = true;
        tree_parent_[next] = order_[i];
        order_.push_back(next);
      }
    }
  }
  if (static_cast<int>(order_.size()) != n) throw std::invalid_argument("ArticulatedIcp: model tree is not connected");
  subtree_.assign(n, {});
  for (auto it = order_.rbegin(); it != order_.rend(); ++it) {
    subtree_[*it].insert(subtree_[*it].begin(), *it);
    if (tree_parent_[*it] >= 0) {
      auto& p = subtree_[tree_parent_[*it]];
      p.insert(p.end(), subtree_[*it].begin(), subtree_[*it].end());
    }
  }
  outside_.assign(n, {});
  for (int s = 0; s < n; ++s) {
    for (int k = 0; k < n; ++k) {
      if (std::find(subtree_[s].begin(), subtree_[s].end(), k) == subtree_[s].end()) outside_[s].push_back(k);
    }
  }
  unknown_of_.assign(n, -1);
  int unknowns = 0;
  for (int s : order_) {
    if (s == chain_.root || chain_.active[s]) unknown_of_[s] = 6 * unknowns++;
  }
  active_ancestors_.assign(n, {});
  for (int s : order_) {
    if (tree_parent_[s] >= 0) active_ancestors_[s] = active_ancestors_[tree_parent_[s]];
    if (unknown_of_[s] >= 0) active_ancestors_[s].push_back(s);
  }
  joint_in_child_.assign(n, Vector3d::Zero());
  joint_in_parent_.assign(n, Vector3d::Zero());
  anatomical_child_.assign(n, -1);
  reversed_.assign(n, false);
  slip_limit_.assign(n, options_.translation_limit);
  angle_limited_.assign(n, options_.joint_angle_limits);
  trunk_.assign(n, false);
  limits_.assign(n, {});
  for (int s = 0; s < n; ++s) {
    const int p = tree_parent_[s];
    if (p < 0) continue;
    if (body.segments[s].parent == p) {
      joint_in_parent_[s] = body.segments[s].joint_centre_in_parent;
      anatomical_child_[s] = s;
    } else {
      joint_in_child_[s] = body.segments[p].joint_centre_in_parent;
      anatomical_child_[s] = p;
      reversed_[s] = true;
    }
    const std::string& joint = body.segments[anatomical_child_[s]].joint;
    if (joint.find("shoulder") != std::string::npos) {
      slip_limit_[s] = options_.shoulder_translation_limit;
      angle_limited_[s] = options_.joint_angle_limits && options_.shoulder_angle_limits;
    }
    limits_[s] = body.segments[anatomical_child_[s]].limits;
    if (options_.trunk_angle_limits && (joint == "lumbar" || joint == "neck")) {
      angle_limited_[s] = true;
      trunk_[s] = true;
      for (int d = 0; d < 2; ++d) {  // flexion, adduction; the turn about the long axis keeps its range
        limits_[s][d].min = std::max(limits_[s][d].min, -options_.trunk_bend_limit);
        limits_[s][d].max = std::min(limits_[s][d].max, options_.trunk_bend_limit);
      }
    }
  }
  segment_index_.resize(n);
  for (int s = 0; s < n; ++s) {
    auto index = std::make_shared<SegmentIndex>();
    for (std::size_t i = 0; i < model_.segment.size(); ++i) {
      if (model_.segment[i] != s) continue;
      index->points.push_back(model_.point_in_segment[i]);
      index->model.push_back(static_cast<std::uint32_t>(i));
      index->box.extend(model_.point_in_segment[i]);
    }
    if (!index->points.empty()) index->index = std::make_unique<Index>(index->points);
    segment_index_[s] = std::move(index);
  }
}

ArticulatedIcp::~ArticulatedIcp() = default;

// Segments are visited nearest box first: the first tree search bounds the rest, and
// most other segments are then skipped on their box alone.
ArticulatedIcp::PosedBounds ArticulatedIcp::Bounds(const BodyPose& pose) const {
  PosedBounds b;
  const std::size_t n = segment_index_.size();
  b.centre.assign(n, Vector3d::Zero());
  b.radius.assign(n, 0.0);
  for (std::size_t s = 0; s < n; ++s) {
    const SegmentIndex& si = *segment_index_[s];
    if (!si.index) continue;
    b.centre[s] = pose.world_from_segment[s] * si.box.center();
    b.radius[s] = 0.5 * si.box.sizes().norm();
  }
  return b;
}

// A segment whose bounding sphere is already farther than the bound is skipped before its
// box (the box lies inside the sphere, so its test would skip it too; the slack keeps
// rounding from ever skipping one the box test keeps). With `second_sq` the bound that
// prunes is the second-best distance: a segment is searched while it may hold either.
bool ArticulatedIcp::NearestModelPoint(const PosedBounds& bounds, const BodyPose& pose, const Vector3d& q,
                                       double bound_sq,
                                       const std::vector<bool>* without, int& segment, std::uint32_t& model_index,
                                       double& distance_sq, double* second_sq) const {
  struct Candidate {
    double box_sq;
    int segment;
    Vector3d local;
  };
  constexpr std::size_t kMax = 64;  // the humanoid has 15 segments
  std::array<Candidate, kMax> candidates;
  std::size_t count = 0;
  double best = bound_sq, second = bound_sq;
  double& limit = second_sq != nullptr ? second : best;  // what a candidate must beat
  bool found = false;
  auto search = [&](const Candidate& c) {
    std::uint32_t k;
    double dk;
    const SegmentIndex& si = *segment_index_[c.segment];
    if (second_sq == nullptr) {
      if (si.index->NearestWithin(c.local, best, k, dk)) {
        best = dk;
        segment = c.segment;
        model_index = si.model[k];
        found = true;
      }
      return;
    }
    double dk2;
    const int got = si.index->NearestTwoWithin(c.local, second, k, dk, dk2);
    if (got == 0) return;
    if (dk < best) {  // the segment's nearest is the new best; the old best or its second follows
      second = std::min(best, dk2);
      best = dk;
      segment = c.segment;
      model_index = si.model[k];
      found = true;
    } else {
      second = dk;  // dk < second: only the second place changes
    }
  };
  const int n = static_cast<int>(segment_index_.size());
  // Skipped when |q - centre| - radius > reach, compared squared (no root per segment).
  const double reach = std::sqrt(limit * (1 + 1e-9) + 1e-12);
  for (int s = 0; s < n; ++s) {
    const SegmentIndex& si = *segment_index_[s];
    if (!si.index || (without != nullptr && (*without)[s])) continue;
    const double skip_beyond = bounds.radius[s] + reach;
    if ((q - bounds.centre[s]).squaredNorm() > skip_beyond * skip_beyond) continue;
    const Rigid3& w = pose.world_from_segment[s];
    Candidate c{0, s, w.rotation.transpose() * (q - w.translation)};
    c.box_sq = si.box.squaredExteriorDistance(c.local);
    if (c.box_sq >= limit) continue;
    if (count == kMax) {  // a model with more segments: searched in index order
      search(c);
      continue;
    }
    // Insertion by box distance (a handful of candidates).
    std::size_t at = count++;
    while (at > 0 && candidates[at - 1].box_sq > c.box_sq) {
      candidates[at] = candidates[at - 1];
      --at;
    }
    candidates[at] = c;
  }
  for (std::size_t i = 0; i < count && candidates[i].box_sq < limit; ++i) search(candidates[i]);
  distance_sq = best;
  if (second_sq != nullptr) *second_sq = second;
  return found;
}

ArticulatedIcp::Explained ArticulatedIcp::Explain(const PointSet& data, const BodyPose& pose,
                                                  const std::vector<bool>* without) const {
  const int n = static_cast<int>(model_.body->segments.size());
  if (static_cast<int>(pose.world_from_segment.size()) != n) {
    throw std::invalid_argument("ArticulatedIcp::Explain: pose has the wrong number of segments");
  }
  if (without != nullptr && static_cast<int>(without->size()) != n) {
    throw std::invalid_argument("ArticulatedIcp::Explain: `without` has the wrong number of segments");
  }
  const double max_sq = options_.max_distance * options_.max_distance;
  std::vector<int> nearest(data.points_in_world.size(), -1);
  std::vector<double> d2_of(data.points_in_world.size(), max_sq);
  const PosedBounds bounds = Bounds(pose);
  ParallelFor(pool_.get(), data.points_in_world.size(), [&](std::size_t b, std::size_t e, int) {
    for (std::size_t j = b; j < e; ++j) {
      int s = -1;
      std::uint32_t k;
      double best = max_sq;
      if (NearestModelPoint(bounds, pose, data.points_in_world[j], max_sq, without, s, k, best)) nearest[j] = s;
      d2_of[j] = best;
    }
  });
  Explained out;
  out.points_per_segment.assign(n, 0);
  double sum = 0;
  for (std::size_t j = 0; j < nearest.size(); ++j) {
    if (nearest[j] >= 0) ++out.points_per_segment[nearest[j]];
    sum += d2_of[j];
  }
  out.rms = nearest.empty() ? 0 : std::sqrt(sum / static_cast<double>(nearest.size()));
  out.distance.resize(d2_of.size());
  for (std::size_t j = 0; j < d2_of.size(); ++j) out.distance[j] = std::sqrt(d2_of[j]);
  out.nearest_segment = std::move(nearest);
  out.outside_observed = OutsideObserved(pose);
  return out;
}

std::vector<double> ArticulatedIcp::OutsideObserved(const BodyPose& pose) const {
  const std::size_t n = segment_index_.size();
  std::vector<double> out(n, 0.0);
  if (!options_.observed) return out;
  for (std::size_t s = 0; s < n; ++s) {
    const SegmentIndex& si = *segment_index_[s];
    if (si.points.empty()) continue;
    const Rigid3& w = pose.world_from_segment[s];
    const auto outside = std::count_if(si.points.begin(), si.points.end(),
                                       [&](const Vector3d& p) { return !options_.observed->contains(w * p); });
    out[s] = static_cast<double>(outside) / static_cast<double>(si.points.size());
  }
  return out;
}

namespace {
// Moves every segment of `segments` by world transform `motion`.
void MoveSegments(BodyPose& pose, const std::vector<int>& segments, const Rigid3& motion) {
  for (int s : segments) pose.world_from_segment[s] = motion * pose.world_from_segment[s];
}
}  // namespace

void ArticulatedIcp::Clip(BodyPose& pose) const {
  const BodyModel& body = *model_.body;
  for (int s : order_) {
    const int p = tree_parent_[s];
    if (p < 0 || !chain_.active[s]) continue;
    const Rigid3& parent = pose.world_from_segment[p];
    const Rigid3 child = pose.world_from_segment[s];
    const body::Segment& joint = body.segments[anatomical_child_[s]];
    // Joint rotation anatomical parent_from_child.
    Matrix3d joint_rotation = reversed_[s] ? Matrix3d(child.rotation.transpose() * parent.rotation)
                                           : Matrix3d(parent.rotation.transpose() * child.rotation);
    body::ClinicalAngles angles = body::ClinicalFromJointRotation(joint, joint_rotation);
    bool changed = false;
    if (!angle_limited_[s]) angles = {};  // nothing to clamp
    double* values[3] = {&angles.flexion, &angles.adduction, &angles.internal_rotation};
    for (int d = 0; d < 3; ++d) {
      const double clamped = std::clamp(*values[d], limits_[s][d].min, limits_[s][d].max);
      if (clamped != *values[d]) {
        *values[d] = clamped;
        changed = true;
      }
    }
    Rigid3 updated = child;
    if (changed && angle_limited_[s]) {
      const Matrix3d clamped = body::JointRotationFromClinical(joint, angles);
      // Near gimbal lock of the Z-X-Y decomposition a tiny rotation can clamp to a far
      // one; such corrections are skipped (the soft penalty skips them too).
      if (trunk_[s] || body::RotationAngle(joint_rotation.transpose() * clamped) <= options_.max_clip_rotation) {
        updated.rotation = reversed_[s] ? Matrix3d(parent.rotation * clamped.transpose())
                                        : Matrix3d(parent.rotation * clamped);
        const Vector3d pivot = child * joint_in_child_[s];
        updated.translation = pivot - updated.rotation * joint_in_child_[s];
      }
    }
    // Slip: joint centre seen from the child minus seen from the parent.
    const Vector3d slip = updated * joint_in_child_[s] - parent * joint_in_parent_[s];
    const double norm = slip.norm();
    if (norm > slip_limit_[s]) {
      updated.translation -= slip * (1.0 - slip_limit_[s] / norm);
      changed = true;
    }
    if (!changed) continue;
    // The correction moves the anatomically distal side of the joint: the tree subtree
    // for a link pointing down the anatomy; for a reversed link (on the path from a
    // distal root such as the hand) everything else, by the inverse motion. Turning the
    // subtree there would swing the forearm, upper arm and torso about the wrist to fix a
    // wrist angle, throwing the whole chain off its data (the divergence seen on the
    // crawl when limits were first switched on).
    const Rigid3 motion = updated * child.Inverse();
    if (!reversed_[s]) {
      MoveSegments(pose, subtree_[s], motion);
    } else {
      const Rigid3 inverse = motion.Inverse();
      for (int k : outside_[s]) pose.world_from_segment[k] = inverse * pose.world_from_segment[k];
    }
  }
}

FitResult ArticulatedIcp::Fit(const PointSet& data, const BodyPose& initial, int max_iterations) const {
  const BodyModel& body = *model_.body;
  const int n = static_cast<int>(body.segments.size());
  if (data.points_in_world.empty()) throw std::invalid_argument("ArticulatedIcp::Fit: empty point set");
  if (static_cast<int>(initial.world_from_segment.size()) != n) {
    throw std::invalid_argument("ArticulatedIcp::Fit: pose has the wrong number of segments");
  }
  if (!IsFinite(initial)) throw std::invalid_argument("ArticulatedIcp::Fit: start pose is not finite");
  // The start prior's links (both segments flagged) and their turn at the start.
  std::vector<std::optional<Matrix3d>> start_turn(n);
  if (options_.start_stiffness > 0) {
    const auto flagged = [&](int s) {
      return static_cast<std::size_t>(s) < options_.start_segments.size() && options_.start_segments[s];
    };
    for (int s = 0; s < n; ++s) {
      const int p = tree_parent_[s];
      if (p < 0 || unknown_of_[s] < 0 || !flagged(s) || !flagged(p)) continue;
      start_turn[s] = initial.world_from_segment[p].rotation.transpose() * initial.world_from_segment[s].rotation;
    }
  }
  const bool data_normals = data.normals_in_world.size() == data.points_in_world.size();
  const bool use_d2m = options_.matching != Matching::kModelToData;
  const bool use_m2d = options_.matching != Matching::kDataToModel;
  const int unknowns = 6 * static_cast<int>(std::count_if(unknown_of_.begin(), unknown_of_.end(), [](int u) { return u >= 0; }));

  std::vector<std::uint32_t> model_points;  // indices of matched model points
  for (std::size_t i = 0; i < model_.segment.size(); ++i) {
    if (chain_.matched[model_.segment[i]]) model_points.push_back(static_cast<std::uint32_t>(i));
  }
  std::optional<Index> own_index;
  const Index& data_index = IndexOf(data, own_index);

  FitResult result;
  result.pose = initial;
  for (auto& w : result.pose.world_from_segment) w.rotation = NearestRotation(w.rotation);
  Clip(result.pose);
  const BodyPose start = result.pose;

  struct Pair {
    std::uint32_t model;  // index into model_ arrays
    Vector3d target;      // data point in the world
  };
  const double max_sq = options_.max_distance * options_.max_distance;
  std::vector<std::int32_t> matched_slot(model_.segment.size(), -1);  // model index -> k
  for (std::size_t k = 0; k < model_points.size(); ++k) matched_slot[model_points[k]] = static_cast<std::int32_t>(k);
  std::vector<Vector3d> posed(model_points.size()), posed_normals(model_points.size());
  // Data nearest to a segment that is not matched (a rigid passenger such as the head or
  // the legs of the swim chain) gives no pair.
  auto pose_model = [&](const BodyPose& pose) {
    for (std::size_t k = 0; k < model_points.size(); ++k) {
      const std::uint32_t i = model_points[k];
      const Rigid3& w = pose.world_from_segment[model_.segment[i]];
      posed[k] = w * model_.point_in_segment[i];
      posed_normals[k] = w.rotation * model_.normal_in_segment[i];
    }
  };

  const double wp = options_.point_to_point_weight;
  // Cost of a pair at a pose: plane^2 + wp * point^2 with the Huber weight of the distance.
  auto pair_terms = [&](const BodyPose& pose, const Pair& pair, Vector3d& x, Vector3d& normal) {
    const std::uint32_t i = pair.model;
    const Rigid3& w = pose.world_from_segment[model_.segment[i]];
    x = w * model_.point_in_segment[i];
    normal = w.rotation * model_.normal_in_segment[i];
  };

  // Nearest points are found again only where they may have changed. Each search keeps,
  // besides the nearest point, the distance `clear` within which no other point lies (the
  // second-nearest's, or the search radius). A point that has moved by at most m since is
  // at least clear - m away, so the same point is still the nearest while its new
  // distance is below that. For model-to-data the move is the model point's own; for
  // data-to-model it is bounded, per segment whose bounding sphere is within reach, for
  // the segment's points that could now be within reach of the data point. Otherwise the
  // search runs again, bounded from the start by the previous nearest's new distance plus
  // kRecheckMargin, so the trees prune far more. The nearest found is always the one a
  // full search would find.
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  constexpr double kRecheckMargin = 0.005;
  const double search_radius = options_.max_distance + kRecheckMargin;
  struct Nearest {
    std::uint32_t index = kNone;     // kNone: none within `clear`
    double clear = -1;               // no other point closer than this (m); < 0: never searched
    int round = 0;                   // d2m: the search round
    Vector3d at = Vector3d::Zero();  // m2d: the posed model point at the search
  };
  std::vector<Nearest> d2m_state(data.points_in_world.size());
  std::vector<Nearest> m2d_state(model_points.size());
  const std::size_t segments = segment_index_.size();
  // Per search round the pose; and from the current round back to round r, per segment,
  // back[r * segments + s] = world_from_segment(r) * segment_from_world(now) (where a
  // world point q now was then, in the segment's frame) and turn[...] = |R(now) - R(r)|.
  std::vector<BodyPose> round_pose;
  std::vector<Rigid3> back;
  std::vector<double> turn;
  auto advance_to = [&](const BodyPose& pose) {
    round_pose.push_back(pose);
    const std::size_t rounds = round_pose.size();
    back.resize(rounds * segments);
    turn.resize(rounds * segments);
    for (std::size_t r = 0; r < rounds; ++r) {
      for (std::size_t s = 0; s < segments; ++s) {
        const Rigid3& then = round_pose[r].world_from_segment[s];
        const Rigid3& now = pose.world_from_segment[s];
        back[r * segments + s] = then * now.Inverse();
        // Spectral norm of R(now) - R(r): 2 sin(angle / 2) = sqrt(3 - trace(R(r)^T R(now))).
        turn[r * segments + s] = std::sqrt(std::max(0.0, 3.0 - (then.rotation.transpose() * now.rotation).trace())) + 1e-9;
      }
    }
  };
  // Whether no model point but the state's can be nearer than `reach` (m) to data point q
  // at the current pose (`bounds` = Bounds of it). A point x of segment s now within reach
  // of q lies within reach of q's place in the segment's frame, so it moved by at most
  // |q - back q| + turn * reach since the search; it was at least `clear` from q then.
  auto data_clear = [&](const PosedBounds& bounds, const Nearest& state, const Vector3d& q, double reach) {
    if (state.clear < 0) return false;
    const std::size_t at = static_cast<std::size_t>(state.round) * segments;
    for (std::size_t s = 0; s < segments; ++s) {
      if (!segment_index_[s]->index) continue;
      const double beyond = bounds.radius[s] + reach;
      if ((q - bounds.centre[s]).squaredNorm() > beyond * beyond * (1 + 1e-9) + 1e-12) continue;  // too far
      const double moved = ((q - back[at + s] * q).norm() + turn[at + s] * reach) * (1 + 1e-9) + 1e-12;
      if (!(state.clear - moved > reach)) return false;
    }
    return true;
  };
  // The search bound: the previous nearest's new distance plus the margin.
  auto search_bound = [&](const Nearest& state, double dp) {
    if (state.index == kNone || !(dp < search_radius * search_radius)) return search_radius * search_radius;
    const double r = std::sqrt(dp) + kRecheckMargin;
    return r * r;
  };
  // Nearest model point (TrackModel index, kNone beyond max_distance) of data point j.
  auto nearest_model_of = [&](const PosedBounds& bounds, const BodyPose& pose, std::size_t j, double& d2) {
    const Vector3d& q = data.points_in_world[j];
    Nearest& state = d2m_state[j];
    double dp = 0;
    if (state.index != kNone) {
      dp = (pose.world_from_segment[model_.segment[state.index]] * model_.point_in_segment[state.index] - q).squaredNorm();
      if (data_clear(bounds, state, q, std::sqrt(dp))) {
        d2 = std::min(dp, max_sq);
        return dp < max_sq ? state.index : kNone;
      }
    } else if (data_clear(bounds, state, q, options_.max_distance)) {
      d2 = max_sq;
      return kNone;
    }
    const double bound = search_bound(state, dp);
    int segment = -1;
    std::uint32_t found = kNone;
    double found_d2 = max_sq, second_d2 = 0;
    state.index = NearestModelPoint(bounds, pose, q, bound, nullptr, segment, found, found_d2, &second_d2) ? found : kNone;
    state.clear = std::sqrt(second_d2);
    state.round = static_cast<int>(round_pose.size()) - 1;
    const std::uint32_t i = state.index != kNone && found_d2 < max_sq ? state.index : kNone;
    d2 = i != kNone ? found_d2 : max_sq;
    return i;
  };
  // Nearest data point (kNone beyond max_distance) of matched model point k, posed.
  auto nearest_data_of = [&](std::size_t k, double& d2) {
    Nearest& state = m2d_state[k];
    double dp = 0;
    if (state.clear >= 0) {
      const double clear = state.clear - ((posed[k] - state.at).norm() * (1 + 1e-9) + 1e-12);
      if (state.index != kNone) {
        dp = (posed[k] - data.points_in_world[state.index]).squaredNorm();
        if (clear > 0 && dp < clear * clear) {
          d2 = std::min(dp, max_sq);
          return dp < max_sq ? state.index : kNone;
        }
      } else if (clear > options_.max_distance) {
        d2 = max_sq;
        return kNone;
      }
    }
    const double bound = search_bound(state, dp);
    std::uint32_t found = kNone;
    double found_d2 = max_sq, second_d2 = 0;
    state.index = data_index.NearestTwoWithin(posed[k], bound, found, found_d2, second_d2) > 0 ? found : kNone;
    state.clear = std::sqrt(second_d2);
    state.at = posed[k];
    const std::uint32_t j = state.index != kNone && found_d2 < max_sq ? state.index : kNone;
    d2 = j != kNone ? found_d2 : max_sq;
    return j;
  };

  std::vector<Pair> pairs;
  std::vector<std::vector<Pair>> block_pairs(kMaxBlocks);
  double lambda = 1e-3;
  bool coarse = options_.coarse_stride > 1;
  const int iterations = max_iterations > 0 ? max_iterations : options_.max_iterations;
  for (int iteration = 0; iteration < iterations; ++iteration) {
    result.iterations = iteration + 1;
    const BodyPose iteration_start = result.pose;
    pose_model(result.pose);
    advance_to(result.pose);
    // --- correspondences
    for (auto& tp : block_pairs) tp.clear();
    // Coarse to fine: every coarse_stride-th point while the pose still moves a lot.
    const std::size_t stride = coarse ? static_cast<std::size_t>(options_.coarse_stride) : 1;
    if (use_d2m) {
      const PosedBounds bounds = Bounds(result.pose);
      ParallelFor(pool_.get(), data.points_in_world.size(), [&](std::size_t b, std::size_t e, int t) {
        for (std::size_t j = (b + stride - 1) / stride * stride; j < e; j += stride) {
          double d2;
          const std::uint32_t i = nearest_model_of(bounds, result.pose, j, d2);
          if (i == kNone) continue;
          if (matched_slot[i] < 0) continue;  // nearest to a passenger segment
          const auto k = static_cast<std::uint32_t>(matched_slot[i]);
          if (data_normals && posed_normals[k].dot(data.normals_in_world[j]) < options_.min_normal_dot) continue;
          block_pairs[t].push_back({model_points[k], data.points_in_world[j]});
        }
      });
    }
    std::size_t d2m_count = 0;
    pairs.clear();
    for (auto& tp : block_pairs) {
      pairs.insert(pairs.end(), tp.begin(), tp.end());
      tp.clear();
    }
    d2m_count = pairs.size();
    if (use_m2d) {
      ParallelFor(pool_.get(), posed.size(), [&](std::size_t b, std::size_t e, int t) {
        for (std::size_t k = (b + stride - 1) / stride * stride; k < e; k += stride) {
          if (options_.observed && !options_.observed->contains(posed[k])) continue;  // no data can be there
          double d2;
          const std::uint32_t j = nearest_data_of(k, d2);
          if (j == kNone) continue;
          if (data_normals && posed_normals[k].dot(data.normals_in_world[j]) < options_.min_normal_dot) continue;
          block_pairs[t].push_back({model_points[k], data.points_in_world[j]});
        }
      });
      for (auto& tp : block_pairs) pairs.insert(pairs.end(), tp.begin(), tp.end());
    }
    if (pairs.empty()) break;
    const double pair_scale = 1.0 / static_cast<double>(pairs.size());

    // --- cost and normal equations with fixed pairs
    auto prior_cost = [&](const BodyPose& pose, Eigen::MatrixXd* h, Eigen::VectorXd* g) {
      double cost = 0;
      // A residual k^(1/2) * r on the 3 unknowns at `at` whose derivative there is I.
      auto spring = [&](int at, double k, const Vector3d& r) {
        cost += k * r.squaredNorm();
        if (h) {
          h->block<3, 3>(at, at) += k * Matrix3d::Identity();
          g->segment<3>(at) += k * r;
        }
      };
      for (int s : order_) {
        const int p = tree_parent_[s];
        if (p < 0 || unknown_of_[s] < 0) continue;
        const int u = unknown_of_[s];
        const Rigid3& parent = pose.world_from_segment[p];
        const Rigid3& child = pose.world_from_segment[s];
        // Slip spring: residual sqrt(k) * slip / limit; d slip / d v_s = I.
        const double limit = std::max(slip_limit_[s], 1e-4);
        const double ks = options_.translation_stiffness / (limit * limit);
        spring(u + 3, ks, child * joint_in_child_[s] - parent * joint_in_parent_[s]);
        // Start prior: the turn away from the start's link, d e / d w_s = I.
        if (start_turn[s]) {
          spring(u, options_.start_stiffness,
                 body::LogSO3(child.rotation * (parent.rotation * *start_turn[s]).transpose()));
        }
        // Joint limits: rotation error to the clipped rotation, d e / d w_s = I.
        if (!angle_limited_[s]) continue;
        const body::Segment& joint = body.segments[anatomical_child_[s]];
        const Matrix3d joint_rotation = reversed_[s] ? Matrix3d(child.rotation.transpose() * parent.rotation)
                                                     : Matrix3d(parent.rotation.transpose() * child.rotation);
        body::ClinicalAngles angles = body::ClinicalFromJointRotation(joint, joint_rotation);
        body::ClinicalAngles clamped = angles;
        clamped.flexion = std::clamp(angles.flexion, limits_[s][0].min, limits_[s][0].max);
        clamped.adduction = std::clamp(angles.adduction, limits_[s][1].min, limits_[s][1].max);
        clamped.internal_rotation = std::clamp(angles.internal_rotation, limits_[s][2].min, limits_[s][2].max);
        if (clamped.flexion == angles.flexion && clamped.adduction == angles.adduction &&
            clamped.internal_rotation == angles.internal_rotation) {
          continue;
        }
        const Matrix3d target_joint = body::JointRotationFromClinical(joint, clamped);
        const Matrix3d target = reversed_[s] ? Matrix3d(parent.rotation * target_joint.transpose())
                                             : Matrix3d(parent.rotation * target_joint);
        const Vector3d error = body::LogSO3(child.rotation * target.transpose());
        if (!trunk_[s] && error.norm() > options_.max_clip_rotation) continue;
        spring(u, options_.joint_limit_stiffness, error);
      }
      return cost;
    };

    auto data_cost = [&](const BodyPose& pose) {
      std::vector<double> partial(kMaxBlocks, 0.0);
      ParallelFor(pool_.get(), pairs.size(), [&](std::size_t b, std::size_t e, int t) {
        double c = 0;
        Vector3d x, normal;
        for (std::size_t k = b; k < e; ++k) {
          pair_terms(pose, pairs[k], x, normal);
          const Vector3d d = x - pairs[k].target;
          const double w = Huber(d.norm(), options_.huber_delta);
          const double plane = normal.dot(d);
          c += w * (plane * plane + wp * d.squaredNorm());
        }
        partial[t] = c;
      });
      double c = 0;
      for (double p : partial) c += p;
      return c * pair_scale;
    };

    for (int step = 0; step < options_.lm_steps_per_iteration; ++step) {
      // Normal equations. Every pair of segment s is linearised in one twist (w0, v0) at
      // the segment's origin c0: dx = w0 x (x - c0) + v0, and link a's twist maps onto it
      // by (w0, v0) = T_a (w_a, v_a), T_a = [I 0; -[c0 - c_a]x I]. So per segment only a
      // 6x6 moment M_s = sum J0^T W J0 (and g_s) is accumulated over its pairs, and
      // H_ab += T_a^T M_s T_b afterwards: the per-pair cost no longer grows with the
      // chain length.
      const int blocks = Blocks(pairs.size());
      std::vector<std::vector<SegmentMoments>> moments(blocks, std::vector<SegmentMoments>(n));
      std::vector<double> costs(blocks, 0.0);
      ParallelFor(pool_.get(), pairs.size(), [&](std::size_t b, std::size_t e, int t) {
        auto& seg = moments[t];
        Vector3d x, normal;
        double c = 0;
        for (std::size_t k = b; k < e; ++k) {
          const Pair& pair = pairs[k];
          const int s = model_.segment[pair.model];
          pair_terms(result.pose, pair, x, normal);
          const Vector3d d = x - pair.target;
          const double w = Huber(d.norm(), options_.huber_delta);
          const double plane = normal.dot(d);
          c += w * (plane * plane + wp * d.squaredNorm());
          seg[s].AddPair(w, x - result.pose.world_from_segment[s].translation, normal, plane, d);
        }
        costs[t] = c;
      });
      Eigen::MatrixXd h = Eigen::MatrixXd::Zero(unknowns, unknowns);
      Eigen::VectorXd g = Eigen::VectorXd::Zero(unknowns);
      double cost = 0;
      for (int t = 0; t < blocks; ++t) cost += costs[t];
      for (int s = 0; s < n; ++s) {
        SegmentMoments sum;
        for (int t = 0; t < blocks; ++t) sum.Merge(moments[t][s]);
        if (sum.empty()) continue;
        Mat6 m;
        Vec6 gv;
        sum.Add(wp, m, gv);
        const Vector3d c0 = result.pose.world_from_segment[s].translation;
        const auto& links = active_ancestors_[s];
        std::vector<Mat6> tl(links.size());
        for (std::size_t a = 0; a < links.size(); ++a) {
          const Vector3d pivot = result.pose.world_from_segment[links[a]] * joint_in_child_[links[a]];
          tl[a].setIdentity();
          tl[a].block<3, 3>(3, 0) = -Skew(c0 - pivot);
        }
        for (std::size_t a = 0; a < links.size(); ++a) {
          const int ua = unknown_of_[links[a]];
          g.segment<6>(ua) += tl[a].transpose() * gv;
          const Mat6 left = tl[a].transpose() * m;
          for (std::size_t bb = 0; bb < links.size(); ++bb) {
            h.block<6, 6>(ua, unknown_of_[links[bb]]) += left * tl[bb];
          }
        }
      }
      h *= pair_scale;
      g *= pair_scale;
      cost *= pair_scale;
      // The damping scale comes from the data curvature alone: the slip springs are stiff
      // (30 / limit^2) and, mixed in, damped every step to a crawl.
      const double scale = std::max(h.diagonal().mean(), 1e-12);
      cost += prior_cost(result.pose, &h, &g);

      // LM: damping scaled per unknown; rotations weighted by rotation_weight^2.
      Eigen::VectorXd damping(unknowns);
      for (int u = 0; u < unknowns; u += 6) {
        damping.segment<3>(u).setConstant(scale * options_.rotation_weight * options_.rotation_weight);
        damping.segment<3>(u + 3).setConstant(scale);
      }
      bool accepted = false;
      double max_rotation = 0, max_translation = 0;
      for (int attempt = 0; attempt < 8 && !accepted; ++attempt) {
        Eigen::MatrixXd a = h;
        a.diagonal() += lambda * damping;
        const Eigen::VectorXd delta = -a.ldlt().solve(g);
        if (!delta.allFinite()) {
          lambda *= 10;
          continue;
        }
        BodyPose candidate = result.pose;
        // Compose world motions root first: segment motion = parent motion * own twist.
        std::vector<Rigid3> motion(n);
        max_rotation = max_translation = 0;
        for (int s : order_) {
          const int p = tree_parent_[s];
          Rigid3 own;
          if (unknown_of_[s] >= 0) {
            const Vector3d w = delta.segment<3>(unknown_of_[s]);
            const Vector3d v = delta.segment<3>(unknown_of_[s] + 3);
            const Vector3d pivot = result.pose.world_from_segment[s] * joint_in_child_[s];
            own.rotation = body::ExpSO3(w);
            own.translation = pivot - own.rotation * pivot + v;
            max_rotation = std::max(max_rotation, w.norm());
            max_translation = std::max(max_translation, v.norm());
          }
          motion[s] = p >= 0 ? motion[p] * own : own;
          candidate.world_from_segment[s] = motion[s] * result.pose.world_from_segment[s];
        }
        const double new_cost = data_cost(candidate) + prior_cost(candidate, nullptr, nullptr);
        if (new_cost <= cost) {
          result.pose = std::move(candidate);
          lambda = std::max(lambda / 3, 1e-7);
          accepted = true;
        } else {
          lambda *= 4;
        }
      }
      if (!accepted) break;
      (void)max_rotation;
      (void)max_translation;
    }
    Clip(result.pose);
    // Converged when a whole iteration (new correspondences, LM steps, clipping) moved no
    // segment by more than the thresholds. A single LM step is no test: a damped or
    // partly rejected step is small without being at the optimum.
    // Motion is measured at each segment's joint centre (origin) and at the centre of its
    // surface points: a turn about a segment's own long axis (barely observable on a
    // near-cylindrical limb, and irrelevant to joint centres) does not hold the loop.
    double moved = 0;
    for (int s = 0; s < n; ++s) {
      const Rigid3& a = iteration_start.world_from_segment[s];
      const Rigid3& b = result.pose.world_from_segment[s];
      const Vector3d probe = segment_index_[s]->points.empty() ? Vector3d(Vector3d::Zero())
                                                               : Vector3d(segment_index_[s]->box.center());
      moved = std::max({moved, (a.translation - b.translation).norm(), (a * probe - b * probe).norm()});
    }
    if (coarse) {
      if (moved < options_.coarse_until) coarse = false;
      continue;
    }
    if (moved < options_.convergence_translation) {
      result.converged = true;
      break;
    }
    (void)d2m_count;
  }

  // A non-finite solve (every step is checked, so this is a last line of defence) returns
  // the start pose; rotations are projected back onto SO(3) so rounding cannot build up
  // over a sequence.
  if (!IsFinite(result.pose)) {
    result.pose = start;
    result.non_finite = true;
    result.converged = false;
  }
  for (auto& w : result.pose.world_from_segment) w.rotation = NearestRotation(w.rotation);

  // --- residuals per segment with the final pose (fresh pairs, both directions).
  result.segments.assign(n, {});
  std::vector<double> sum_sq(n, 0.0);
  std::vector<int> d2m_per_segment(n, 0);
  double total_sq = 0;
  int total = 0;
  auto residuals = [&] {
    pose_model(result.pose);
    advance_to(result.pose);
    for (auto& f : result.segments) f.correspondences = 0;
    std::fill(sum_sq.begin(), sum_sq.end(), 0.0);
    std::fill(d2m_per_segment.begin(), d2m_per_segment.end(), 0);
    total_sq = 0;
    total = 0;
    // Nearest neighbours in parallel, sums in input order (the same for any thread count).
    std::vector<int> segment_of(data.points_in_world.size(), -1);
    std::vector<double> d2_of(data.points_in_world.size(), 0.0);
    std::vector<double> explained_d2(data.points_in_world.size(), max_sq);
    const PosedBounds bounds = Bounds(result.pose);
    ParallelFor(pool_.get(), data.points_in_world.size(), [&](std::size_t b, std::size_t e, int) {
      for (std::size_t j = b; j < e; ++j) {
        double d2;
        const std::uint32_t i = nearest_model_of(bounds, result.pose, j, d2);
        explained_d2[j] = d2;
        if (i == kNone || matched_slot[i] < 0) continue;
        segment_of[j] = model_.segment[model_points[static_cast<std::uint32_t>(matched_slot[i])]];
        d2_of[j] = d2;
      }
    });
    double explained_sq = 0;
    for (double d2 : explained_d2) explained_sq += d2;
    result.explained_rms = explained_d2.empty() ? 0 : std::sqrt(explained_sq / static_cast<double>(explained_d2.size()));
    for (std::size_t j = 0; j < segment_of.size(); ++j) {
      const int s = segment_of[j];
      if (s < 0) continue;
      sum_sq[s] += d2_of[j];
      ++result.segments[s].correspondences;
      ++d2m_per_segment[s];
      total_sq += d2_of[j];
      ++total;
    }
    std::vector<char> reached(posed.size(), 0);
    ParallelFor(pool_.get(), posed.size(), [&](std::size_t b, std::size_t e, int) {
      for (std::size_t k = b; k < e; ++k) {
        double d2;
        reached[k] = nearest_data_of(k, d2) != kNone;
      }
    });
    for (std::size_t k = 0; k < posed.size(); ++k) {
      if (reached[k]) ++result.segments[model_.segment[model_points[k]]].correspondences;
    }
  };
  residuals();
  // A matched moving link (not the root) reached by too few data points keeps the link of
  // the start pose to its tree parent: a few stray pairs must not steer a limb whose
  // points are gone (its tree descendants keep their fitted links and move with it).
  std::vector<bool> kept(n, result.non_finite);
  if (!result.non_finite) {
    bool any = false;
    std::vector<Rigid3> link(n);
    for (int s : order_) {
      const int p = tree_parent_[s];
      if (p < 0) continue;
      const bool low = unknown_of_[s] >= 0 && chain_.matched[s] && d2m_per_segment[s] < options_.lost_min_correspondences;
      link[s] = low ? start.world_from_segment[p].Inverse() * start.world_from_segment[s]
                    : result.pose.world_from_segment[p].Inverse() * result.pose.world_from_segment[s];
      kept[s] = low;
      any = any || low;
    }
    if (any) {
      for (int s : order_) {
        const int p = tree_parent_[s];
        if (p < 0) continue;
        Rigid3& w = result.pose.world_from_segment[s];
        w = result.pose.world_from_segment[p] * link[s];
        w.rotation = NearestRotation(w.rotation);
      }
      residuals();
    }
  }
  for (int s = 0; s < n; ++s) {
    SegmentFit& fit = result.segments[s];
    fit.matched = chain_.matched[s];
    fit.rms = d2m_per_segment[s] > 0 ? std::sqrt(sum_sq[s] / d2m_per_segment[s]) : 0;
    fit.data_points = d2m_per_segment[s];
    fit.kept_prediction = fit.matched && kept[s];
    fit.lost = fit.matched && (fit.kept_prediction || fit.rms > options_.lost_rms ||
                               d2m_per_segment[s] < options_.lost_min_correspondences);
  }
  result.rms = total > 0 ? std::sqrt(total_sq / total) : 0;
  return result;
}

}  // namespace swimcap::track
