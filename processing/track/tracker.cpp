#include "processing/track/tracker.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <utility>

#include "common/body/rotation.h"
#include "processing/io/point_kdtree.h"

namespace swimcap::track {

namespace {
// Every this many model points scores a re-acquisition start (TrackerOptions::reacquire_prescreen).
constexpr std::size_t kPrescreenStride = 4;
}  // namespace

body::BodyPose PredictConstantVelocity(const ArticulatedIcp& icp, const body::BodyPose& before,
                                       const body::BodyPose& last, bool root_only) {
  const auto& parent = icp.tree_parent();
  const int n = static_cast<int>(parent.size());
  auto link = [&](const body::BodyPose& pose, int s) {
    return parent[s] < 0 ? pose.world_from_segment[s]
                         : pose.world_from_segment[parent[s]].Inverse() * pose.world_from_segment[s];
  };
  std::vector<int> order;  // parents first
  std::vector<bool> placed(n, false);
  while (static_cast<int>(order.size()) < n) {
    for (int s = 0; s < n; ++s) {
      if (!placed[s] && (parent[s] < 0 || placed[parent[s]])) {
        placed[s] = true;
        order.push_back(s);
      }
    }
  }
  body::BodyPose predicted = last;
  for (int s : order) {
    // Links and their step are projected onto SO(3): the transposes taken as inverses
    // here would otherwise grow any rounding drift of the inputs by a factor of about 4
    // per frame (non-finite passenger feet after 28 frames of the demo take).
    Rigid3 l0 = link(before, s), l1 = link(last, s);
    l0.rotation = NearestRotation(l0.rotation);
    l1.rotation = NearestRotation(l1.rotation);
    Rigid3 step = l0.Inverse() * l1;
    if (root_only && parent[s] >= 0) step = Rigid3{};
    step.rotation = NearestRotation(step.rotation);
    Rigid3 l2 = l1 * step;
    l2.rotation = NearestRotation(l2.rotation);
    Rigid3& w = predicted.world_from_segment[s];
    w = parent[s] < 0 ? l2 : predicted.world_from_segment[parent[s]] * l2;
    w.rotation = NearestRotation(w.rotation);
  }
  icp.Clip(predicted);
  return predicted;
}

VisibilityFitter::VisibilityFitter(const ArticulatedIcp& icp, TrackerOptions options)
    : icp_(icp), options_(std::move(options)) {
  if (options_.min_visible_points < 1) throw std::invalid_argument("TrackerOptions: min_visible_points must be >= 1");
  if (!(options_.reacquire_gain >= 0)) throw std::invalid_argument("TrackerOptions: reacquire_gain must be >= 0");
  if (!(options_.max_anchor_step > 0) || !(options_.max_anchor_turn > 0))
    throw std::invalid_argument("TrackerOptions: max_anchor_step and max_anchor_turn must be > 0");
  if (options_.reacquire_screen_iterations < 0)
    throw std::invalid_argument("TrackerOptions: reacquire_screen_iterations must be >= 0");
  if (options_.reacquire_candidates < 1) throw std::invalid_argument("TrackerOptions: reacquire_candidates must be >= 1");
  if (options_.reacquire_prescreen < 0) throw std::invalid_argument("TrackerOptions: reacquire_prescreen must be >= 0");
  if (options_.reacquire_backoff < 0) throw std::invalid_argument("TrackerOptions: reacquire_backoff must be >= 0");
  if (!(options_.reacquire_growth >= 1)) throw std::invalid_argument("TrackerOptions: reacquire_growth must be >= 1");
  const auto& segments = icp_.model().body->segments;
  depth_.assign(segments.size(), 0);
  for (std::size_t s = 0; s < segments.size(); ++s) {
    for (int p = segments[s].parent; p >= 0; p = segments[p].parent) ++depth_[s];
  }
  if (!(options_.max_outside_fraction > 0 && options_.max_outside_fraction <= 1))
    throw std::invalid_argument("TrackerOptions: max_outside_fraction must be in (0, 1]");
  if (!(options_.visible_fraction >= 0 && options_.visible_fraction < 1))
    throw std::invalid_argument("TrackerOptions: visible_fraction must be in [0, 1)");
  typical_.resize(segments.size());
  proximal_depth_ = static_cast<int>(segments.size());
  for (std::size_t s = 0; s < segments.size(); ++s) {
    if (icp_.chain().matched[s] && (icp_.chain().active[s] || static_cast<int>(s) == icp_.chain().root))
      proximal_depth_ = std::min(proximal_depth_, depth_[s]);
  }
  if (options_.anchor >= 0) {
    if (options_.anchor >= static_cast<int>(segments.size()) || !icp_.chain().matched[options_.anchor])
      throw std::invalid_argument("TrackerOptions: anchor must be a matched segment of the chain");
    proximal_depth_ = std::max(proximal_depth_, depth_[options_.anchor]);
  }
  for (const auto& pose : options_.reacquire_poses) {
    if (pose.world_from_segment.size() != segments.size() || !IsFinite(pose))
      throw std::invalid_argument("TrackerOptions: a re-acquisition pose has the wrong size or is not finite");
  }
  children_.resize(segments.size());
  for (std::size_t s = 0; s < segments.size(); ++s)
    if (segments[s].parent >= 0) children_[segments[s].parent].push_back(static_cast<int>(s));
  limited_.assign(segments.size(), false);
  turning_.assign(segments.size(), false);
  for (int s : options_.reacquire_turning) {
    if (s < 0 || s >= static_cast<int>(segments.size()))
      throw std::invalid_argument("TrackerOptions: reacquire_turning names no segment of the model");
    turning_[static_cast<std::size_t>(s)] = true;
  }
  hinge_.assign(segments.size(), false);
  const Workspace& w = options_.workspace;
  if (w.segment >= 0) {
    if (w.segment >= static_cast<int>(segments.size()) || !(w.max_crossing >= 0) ||
        !(std::abs(w.normal_in_segment.norm() - 1) < 1e-6) || !w.point_in_segment.allFinite())
      throw std::invalid_argument("TrackerOptions: bad workspace (segment, unit normal, max_crossing >= 0)");
    for (int s : w.limited) {
      if (s < 0 || s >= static_cast<int>(segments.size()))
        throw std::invalid_argument("TrackerOptions: workspace limits a segment the model does not have");
      limited_[s] = true;
    }
    if (!(w.min_fold >= 0 && w.min_fold < std::numbers::pi)) throw std::invalid_argument("TrackerOptions: workspace min_fold must be in [0, pi)");
    for (int s : w.hinges) {
      if (s < 0 || s >= static_cast<int>(segments.size()) || !limited_[s] || segments[s].parent < 0)
        throw std::invalid_argument("TrackerOptions: a workspace hinge must be a limited segment with a parent");
      hinge_[s] = true;
    }
  }
}

bool VisibilityFitter::OutsideWorkspace(const body::BodyPose& pose, int s) const {
  if (!limited_[s]) return false;
  const Workspace& w = options_.workspace;
  const Rigid3& frame = pose.world_from_segment[w.segment];
  auto beyond = [&](int joint) {  // a segment's origin is its joint centre
    const Eigen::Vector3d local = frame.rotation.transpose() * (pose.world_from_segment[joint].translation - frame.translation);
    return w.normal_in_segment.dot(local - w.point_in_segment) < -w.max_crossing;
  };
  if (beyond(s) || std::any_of(children_[s].begin(), children_[s].end(), beyond)) return true;
  // A hinge folded too tight: the hinge itself and its limited children.
  auto folded = [&](int h) {
    if (!hinge_[h]) return false;
    const int parent = icp_.model().body->segments[h].parent;
    const Eigen::Vector3d joint = pose.world_from_segment[h].translation;
    const Eigen::Vector3d a = pose.world_from_segment[parent].translation - joint;
    for (int c : children_[h]) {
      const Eigen::Vector3d b = pose.world_from_segment[c].translation - joint;
      if (a.norm() > 1e-9 && b.norm() > 1e-9 && std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) < w.min_fold)
        return true;
    }
    return false;
  };
  const int parent = icp_.model().body->segments[s].parent;
  return folded(s) || (parent >= 0 && folded(parent));
}

Workspace SwimArmWorkspace(const body::BodyModel& model, bool right, double max_crossing) {
  const int torso = model.FindSegment("torso");
  const int own = model.FindSegment(right ? "right_upper_arm" : "left_upper_arm");
  const int other = model.FindSegment(right ? "left_upper_arm" : "right_upper_arm");
  const std::string side = right ? "right_" : "left_";
  const int forearm = model.FindSegment(side + "forearm"), hand = model.FindSegment(side + "hand");
  if (torso < 0 || own < 0 || other < 0 || forearm < 0 || hand < 0)
    throw std::invalid_argument("SwimArmWorkspace: model lacks torso, upper arm, forearm or hand segments");
  const body::BodyPose rest = body::ForwardKinematics(model, body::Posture::Rest(model));
  const Rigid3& t = rest.world_from_segment[torso];
  auto in_torso = [&](int s) { return Eigen::Vector3d(t.rotation.transpose() * (rest.world_from_segment[s].translation - t.translation)); };
  const Eigen::Vector3d a = in_torso(own), b = in_torso(other);
  if (!((a - b).norm() > 1e-6)) throw std::invalid_argument("SwimArmWorkspace: the shoulders coincide");
  Workspace w;
  w.segment = torso;
  w.normal_in_segment = (a - b).normalized();
  // The sagittal plane: halfway between the shoulders, whatever the model's torso origin.
  w.point_in_segment = 0.5 * (a + b);
  w.max_crossing = max_crossing;
  w.limited = {own, forearm, hand};
  w.hinges = {forearm};
  return w;
}

VisibilityFitter::~VisibilityFitter() = default;

int VisibilityFitter::OutOfView(const FitResult& fit) {
  int n = 0;
  for (const auto& s : fit.segments) n += s.out_of_view ? 1 : 0;
  return n;
}

bool VisibilityFitter::AnchorLost(const FitResult& fit, const body::BodyPose* previous) const {
  const Chain& chain = icp_.chain();
  for (std::size_t s = 0; s < fit.segments.size(); ++s) {
    const bool moving = chain.active[s] || static_cast<int>(s) == chain.root;
    if (!chain.matched[s] || !moving || depth_[s] > proximal_depth_) continue;
    if (fit.segments[s].lost || fit.segments[s].data_points < options_.min_visible_points) return true;
    if (previous == nullptr) continue;
    const Rigid3& a = previous->world_from_segment[s];
    const Rigid3& b = fit.pose.world_from_segment[s];
    if ((a.translation - b.translation).norm() > options_.max_anchor_step ||
        body::LogSO3(NearestRotation(b.rotation * a.rotation.transpose())).norm() > options_.max_anchor_turn)
      return true;
  }
  return false;
}

int VisibilityFitter::Threshold(int s) const {
  const auto& history = typical_[s];
  // The chain's segment nearest the model root (the torso of the swim arm) is what a
  // chain re-roots at: only the absolute bound there (a poor prediction that moved it off
  // part of its points must not take it out of the fit).
  if (history.empty() || depth_[s] <= proximal_depth_) return options_.min_visible_points;
  std::vector<int> v(history.begin(), history.end());
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return std::max(options_.min_visible_points, static_cast<int>(options_.visible_fraction * v[v.size() / 2]));
}

void VisibilityFitter::Accept(const FitResult& fit) {
  for (std::size_t s = 0; s < fit.segments.size(); ++s) {
    const SegmentFit& f = fit.segments[s];
    if (!f.matched || f.out_of_view || f.lost) continue;
    typical_[s].push_back(f.data_points);
    while (typical_[s].size() > 9) typical_[s].pop_front();
  }
}

std::vector<bool> VisibilityFitter::Visible(const ArticulatedIcp::Explained& at_start) const {
  const auto& counts = at_start.points_per_segment;
  std::vector<bool> visible(counts.size(), true);
  for (std::size_t s = 0; s < counts.size(); ++s) {
    // The chain's segment nearest the model root (the swim arm's torso, the gait pelvis)
    // anchors the chain and is always fitted: a prediction gone wrong that moved it off
    // its points must not make the chain re-root at a limb and carry the body with it
    // (the demo take's lumbar went 0.5-1.2 m off that way after the arm's correction at
    // one set was extrapolated through the hand-rooted tree onto the torso).
    if (!icp_.chain().matched[s] || depth_[s] <= proximal_depth_) continue;
    if (counts[s] < Threshold(static_cast<int>(s))) visible[s] = false;
    if (at_start.outside_observed[s] > options_.max_outside_fraction) visible[s] = false;
  }
  return visible;
}

// The solver for a visible subset: the base chain without its out-of-view segments
// (all_active = false; the base solver itself when everything is visible), or the whole
// base chain re-rooted at the visible active segment nearest the model root (all_active,
// for re-acquisition). Null when no matched chain segment is visible.
const ArticulatedIcp& VisibilityFitter::SolverFor(const std::vector<bool>& visible, bool all_active) {
  const Chain& base = icp_.chain();
  const int n = static_cast<int>(visible.size());
  int root = base.root;
  if (!visible[root] || options_.proximal_root) {
    root = -1;
    for (int s = 0; s < n; ++s) {
      const bool moving = base.active[s] || s == base.root;
      if (moving && base.matched[s] && visible[s] && (root < 0 || depth_[s] < depth_[root])) root = s;
    }
    if (root < 0) throw std::logic_error("VisibilityFitter: no visible chain segment");
  }
  const bool all_visible = std::all_of(visible.begin(), visible.end(), [](bool v) { return v; });
  if (root == base.root && (all_active || all_visible)) return icp_;
  std::vector<bool> key = visible;
  key.push_back(all_active);
  auto& slot = solvers_[key];
  if (!slot) {
    Chain chain = base;
    chain.root = root;
    for (int s = 0; s < n; ++s) {
      const bool moving = base.active[s] || s == base.root;
      chain.active[s] = moving && (all_active || visible[s]);
      chain.matched[s] = base.matched[s] && (all_active || visible[s]);
    }
    slot = std::make_unique<ArticulatedIcp>(icp_.model(), chain, icp_.options());
  }
  return *slot;
}

namespace {
// Flags the matched segments of `fit` that are not `seen` out of view (neither lost nor
// kept: they were not fitted).
void MarkOutOfView(FitResult& fit, const Chain& base, const std::vector<bool>& seen) {
  for (std::size_t s = 0; s < fit.segments.size(); ++s) {
    SegmentFit& f = fit.segments[s];
    f.matched = base.matched[s];
    if (base.matched[s] && !seen[s]) {
      f.out_of_view = true;
      f.lost = false;
      f.kept_prediction = false;
    }
  }
}
}  // namespace

FitResult VisibilityFitter::Fit(const PointSet& data, const body::BodyPose& start, const std::vector<bool>* held,
                                bool use_workspace) {
  if (!options_.out_of_view) return icp_.Fit(data, start);
  const Chain& base = icp_.chain();
  const int n = static_cast<int>(base.matched.size());
  const ArticulatedIcp::Explained with = icp_.Explain(data, start);
  std::vector<bool> visible = Visible(with);
  if (held != nullptr && std::any_of(held->begin(), held->end(), [](bool h) { return h; })) {
    // A held segment that data reaches returns when at least half of the points nearest
    // to it are its own: farther than new_data_distance from the body without the held
    // segments (the hand back in the water below its forearm). Points it merely shares
    // with the visible part (a forearm predicted onto the upper arm) do not bring it back;
    // Reacquire may, from other postures.
    const ArticulatedIcp::Explained without = icp_.Explain(data, start, held);
    std::vector<int> own(n, 0);
    for (std::size_t j = 0; j < with.nearest_segment.size(); ++j) {
      const int s = with.nearest_segment[j];
      if (s >= 0 && without.distance[j] > options_.new_data_distance) ++own[s];
    }
    const auto& parent = icp_.tree_parent();
    std::vector<bool> returned(n, false);
    for (int s : icp_.tree_order()) {
      if (!(*held)[s]) continue;
      const int p = parent[s];
      // From the visible part outward: a segment returns with its parent or not at all
      // (in the hand-rooted tree the torso's side is the parent side of the forearm).
      const bool parent_seen = p < 0 || (visible[p] && (!(*held)[p] || returned[p]));
      returned[s] = visible[s] && parent_seen && 2 * own[s] >= with.points_per_segment[s];
      visible[s] = returned[s];
    }
  }
  FitResult fit;
  for (int pass = 0; pass < 3; ++pass) {
    bool any = false;
    for (int s = 0; s < n; ++s) any = any || (base.matched[s] && visible[s] && (base.active[s] || s == base.root));
    if (!any) {  // nothing of the chain would be seen: a start far off, not a view; fit it all
      visible.assign(n, true);
      fit = icp_.Fit(data, start);
      break;
    }
    fit = SolverFor(visible, false).Fit(data, start);
    bool changed = false;
    const std::vector<double> outside = icp_.OutsideObserved(fit.pose);
    for (int s = 0; s < n; ++s) {
      // After the fit only the absolute bounds, and never for the chain's segment nearest
      // the model root (the swim arm's torso): a fit gone wrong must not declare the torso
      // out of view because it moved off the torso's points (the chain would re-root at a
      // limb and carry the body with it: the demo take's lumbar went 1 m off that way).
      if (base.matched[s] && visible[s] && depth_[s] > proximal_depth_ &&
          (fit.segments[s].data_points < options_.min_visible_points ||
           outside[s] > options_.max_outside_fraction || (use_workspace && OutsideWorkspace(fit.pose, s)))) {
        visible[s] = false;
        changed = true;
      }
    }
    if (!changed) break;
  }
  MarkOutOfView(fit, base, visible);
  return fit;
}

bool VisibilityFitter::Reacquire(const PointSet& data, FitResult& current, int min_unexplained, Search* search) {
  if (search != nullptr) *search = {};
  if (!options_.out_of_view) return false;
  const int n = static_cast<int>(current.segments.size());
  std::vector<bool> visible(n);
  for (int s = 0; s < n; ++s) visible[s] = !current.segments[s].out_of_view;
  if (std::all_of(visible.begin(), visible.end(), [&](bool v) { return v; })) return false;
  if (std::none_of(visible.begin(), visible.end(), [&](bool v) { return v; })) return false;
  bool any_chain = false;
  const Chain& base = icp_.chain();
  for (int s = 0; s < n; ++s) any_chain = any_chain || (visible[s] && base.matched[s] && (base.active[s] || s == base.root));
  if (!any_chain) return false;
  const ArticulatedIcp& full = SolverFor(visible, true);
  const auto& parent = full.tree_parent();
  const std::vector<int>& order = full.tree_order();
  // Data the body explains without its out-of-view segments (they ride at a prediction
  // that is no measurement).
  std::vector<bool> unseen(n);
  for (int s = 0; s < n; ++s) unseen[s] = !visible[s];
  const ArticulatedIcp::Explained before = icp_.Explain(data, current.pose, &unseen);
  const double baseline = before.rms;
  // Nothing new to explain: no search (most frames of an arm above the water).
  int unexplained = 0;
  for (double d : before.distance) unexplained += d > options_.new_data_distance ? 1 : 0;
  if (search != nullptr) search->unexplained = unexplained;
  if (unexplained < std::max(options_.min_visible_points, min_unexplained)) return false;
  if (search != nullptr) search->searched = true;
  std::vector<const body::BodyPose*> sources = {nullptr};  // nullptr: the current links
  for (const auto& pose : options_.reacquire_poses) sources.push_back(&pose);
  // The limb: visible moving segments between the anchor and the out-of-view ones (the
  // upper arm of a forearm and hand out of view). A limb left fitted to the wrong data
  // (the upper arm along the torso's side after the exit, while the arm has entered the
  // water in front of the head) keeps its out-of-view children from the data they could
  // explain; template starts that re-place the limb too are tried as well.
  std::vector<bool> limb(n, false);
  for (int s = 0; s < n; ++s) {
    if (visible[s] || !base.matched[s]) continue;
    for (int a = parent[s]; a >= 0 && depth_[a] > proximal_depth_; a = parent[a]) {
      if (visible[a] && (base.active[a] || a == base.root)) limb[a] = true;
    }
  }
  const bool has_limb = std::any_of(limb.begin(), limb.end(), [](bool l) { return l; });
  // Each source's start: its links for the out-of-view segments (and, in limb mode, the
  // limb) on the fitted rest.
  struct Start {
    body::BodyPose pose;
    bool limb = false;  ///< the limb was re-placed too
  };
  std::vector<Start> starts;
  for (const bool limb_mode : {false, true}) {
    if (limb_mode && !has_limb) break;
    for (const body::BodyPose* source : sources) {
      if (limb_mode && source == nullptr) continue;  // the current links are the first mode's
      body::BodyPose start = current.pose;
      std::vector<bool> moved(n, false);
      for (int s : order) {
        const int p = parent[s];
        const bool replaced = !visible[s] || (limb_mode && limb[s]);
        if (p < 0 || (!replaced && !moved[p])) continue;
        const body::BodyPose& links = (replaced && source != nullptr) ? *source : current.pose;
        Rigid3 link = links.world_from_segment[p].Inverse() * links.world_from_segment[s];
        link.rotation = NearestRotation(link.rotation);
        start.world_from_segment[s] = start.world_from_segment[p] * link;
        moved[s] = true;
      }
      starts.push_back({std::move(start), limb_mode});
    }
  }
  // Pre-ranking: only the starts whose re-placed segments lie nearest data are screened.
  // An out-of-view segment must return onto data the visible body left unexplained, a
  // re-placed limb onto any data; a start with its hand in empty water or on the torso's
  // points rarely survives the screen (17 starts per search were a third of a take's
  // tracking time).
  const auto prescreen = static_cast<std::size_t>(options_.reacquire_prescreen);
  if (prescreen > 0 && starts.size() > prescreen) {
    std::vector<Eigen::Vector3d> loose;
    for (std::size_t j = 0; j < before.distance.size(); ++j) {
      if (before.distance[j] > options_.new_data_distance) loose.push_back(data.points_in_world[j]);
    }
    const processing::io::PointIndex loose_index(loose);
    std::optional<processing::io::PointIndex> own_index;
    const processing::io::PointIndex& all_index = IndexOf(data, own_index);
    const TrackModel& model = icp_.model();
    const double cap = icp_.options().max_distance * icp_.options().max_distance;
    auto nearest_sq = [&](const processing::io::PointIndex& index, const Eigen::Vector3d& q) {
      std::uint32_t j;
      double d2 = cap;  // capped: none nearer than max_distance counts as max_distance
      index.NearestWithin(q, cap, j, d2);
      return d2;
    };
    std::vector<std::pair<double, std::size_t>> ranked;
    for (std::size_t k = 0; k < starts.size(); ++k) {
      double sum = 0;
      int count = 0;
      for (std::size_t i = 0; i < model.segment.size(); i += kPrescreenStride) {
        const int s = model.segment[i];
        const bool out = !visible[s] && base.matched[s];
        if (!out && !(starts[k].limb && limb[s])) continue;
        const Eigen::Vector3d q = starts[k].pose.world_from_segment[s] * model.point_in_segment[i];
        sum += nearest_sq(out ? loose_index : all_index, q);
        ++count;
      }
      ranked.emplace_back(count > 0 ? sum / count : cap, k);
    }
    std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<Start> kept;
    for (std::size_t k = 0; k < prescreen; ++k) kept.push_back(std::move(starts[ranked[k].second]));
    starts = std::move(kept);
  }
  // Screening: a short fit of each start, the best few by explained RMS go on (from where
  // their short fit stopped, so the full fit costs no more than one from the start).
  const auto keep = static_cast<std::size_t>(options_.reacquire_candidates);
  if (options_.reacquire_screen_iterations > 0 && starts.size() > keep) {
    std::vector<std::pair<double, std::size_t>> ranked;
    for (std::size_t k = 0; k < starts.size(); ++k) {
      FitResult screen = full.Fit(data, starts[k].pose, options_.reacquire_screen_iterations);
      if (screen.non_finite) continue;
      ranked.emplace_back(screen.explained_rms, k);
      starts[k].pose = std::move(screen.pose);
    }
    std::sort(ranked.begin(), ranked.end());
    std::vector<Start> kept;
    for (std::size_t k = 0; k < std::min(keep, ranked.size()); ++k) kept.push_back(std::move(starts[ranked[k].second]));
    starts = std::move(kept);
  }
  std::optional<FitResult> best;
  double best_explained = baseline - options_.reacquire_gain;
  for (const Start& start : starts) {
    FitResult fit = full.Fit(data, start.pose);
    if (fit.non_finite) continue;
    // The returned segments must fit (not lost, enough points) and explain data the
    // visible part did not (farther than new_data_distance from the whole body before):
    // a forearm folded onto the upper arm or the torso otherwise "re-appears" on their
    // points.
    const ArticulatedIcp::Explained after = icp_.Explain(data, fit.pose);
    std::vector<int> fresh(n, 0);
    for (std::size_t j = 0; j < after.nearest_segment.size(); ++j) {
      const int s = after.nearest_segment[j];
      if (s >= 0 && before.distance[j] > options_.new_data_distance) ++fresh[s];
    }
    // The visible part was fitted already: a candidate may add segments, not move it
    // (a template start that rolls the torso over explains an ellipsoid's data as well).
    bool visible_ok = true;
    for (int s = 0; s < n && visible_ok; ++s) {
      const SegmentFit& f = fit.segments[s];
      if (!base.matched[s] || !visible[s]) continue;
      if (start.limb && limb[s]) {  // re-placed: it must still fit, in its workspace
        visible_ok = !f.lost && f.data_points >= Threshold(s) && !OutsideWorkspace(fit.pose, s);
        continue;
      }
      const Rigid3 shift = fit.pose.world_from_segment[s] * current.pose.world_from_segment[s].Inverse();
      visible_ok = !f.lost && f.data_points >= Threshold(s) &&
                   (turning_[s] || body::LogSO3(NearestRotation(shift.rotation)).norm() <= options_.reacquire_max_rotation) &&
                   (fit.pose.world_from_segment[s].translation - current.pose.world_from_segment[s].translation).norm() <=
                       options_.reacquire_max_translation;
    }
    if (!visible_ok) continue;
    // Those that pass return; with partial_reacquire, the passing ones nearest the visible
    // part (a hand only with its forearm) return while the rest stay out of view (a hand
    // reaching past the end of the volume while its upper arm is back in it).
    std::vector<bool> back = visible;
    int returned = 0, missing = 0;
    for (int s : order) {
      if (visible[s] || !base.matched[s]) continue;
      const SegmentFit& f = fit.segments[s];
      const int p = parent[s];
      const bool ok = (p < 0 || back[p]) && !f.lost && f.data_points >= Threshold(s) &&
                      2 * fresh[s] >= after.points_per_segment[s] &&
                      after.outside_observed[s] <= options_.max_outside_fraction && !OutsideWorkspace(fit.pose, s);
      back[s] = ok;
      (ok ? returned : missing) += 1;
    }
    if (returned == 0 || (missing > 0 && !options_.partial_reacquire)) continue;
    // The chain's end (the swim arm's hand) stays out of view while its parent returns
    // only where it cannot be seen: mostly outside the carving volume (a hand past the
    // volume's end). A hand in the water that does not fit says its returned forearm is in
    // the wrong place: on the hull's phantom under the arm, one set after the exit (two
    // demo takes' elbows 344-472 mm off, unflagged).
    const int end = base.root;
    if (!visible[end] && !back[end] && parent[end] >= 0 && back[parent[end]] && !visible[parent[end]] &&
        after.outside_observed[end] <= options_.max_outside_fraction)
      continue;
    double explained = after.rms;
    if (missing > 0) {  // refit with only the returned ones; the others ride along
      fit = SolverFor(back, false).Fit(data, fit.pose);
      if (fit.non_finite) continue;
      bool still = true;
      for (int s = 0; s < n && still; ++s) {
        const SegmentFit& f = fit.segments[s];
        if (base.matched[s] && back[s]) still = !f.lost && f.data_points >= Threshold(s);
      }
      if (!still) continue;
      explained = icp_.Explain(data, fit.pose).rms;
      MarkOutOfView(fit, base, back);
    }
    if (explained < best_explained) {
      best_explained = explained;
      best = std::move(fit);
    }
  }
  if (!best) return false;
  best->iterations += current.iterations;
  current = std::move(*best);
  return true;
}

SequenceTracker::SequenceTracker(const ArticulatedIcp& icp, TrackerOptions options)
    : icp_(icp), options_(options), fitter_(icp, options) {
  if (options_.rms_window < 1) throw std::invalid_argument("TrackerOptions: rms_window must be >= 1");
}

namespace {
int Lost(const FitResult& fit) {
  int lost = 0;
  for (const auto& s : fit.segments) lost += s.lost ? 1 : 0;
  return lost;
}
double Score(const FitResult& fit) { return fit.rms + 0.01 * Lost(fit); }
}  // namespace

void SequenceTracker::Hold(const FitResult& fit) {
  // Only moving segments: a rigid passenger (the swim chain's head or pelvis) has no
  // posture of its own to re-acquire, its pose is its parent's.
  const Chain& chain = icp_.chain();
  held_.assign(fit.segments.size(), false);
  for (std::size_t s = 0; s < fit.segments.size(); ++s)
    held_[s] = fit.segments[s].out_of_view && (chain.active[s] || static_cast<int>(s) == chain.root);
}

bool SequenceTracker::ReacquireWithBackoff(const PointSet& data, FitResult& fit) {
  std::vector<bool> unseen(fit.segments.size());
  for (std::size_t s = 0; s < unseen.size(); ++s) unseen[s] = fit.segments[s].out_of_view;
  int min_unexplained = 0;
  if (backoff_left_ > 0 && unseen == backoff_unseen_) {
    min_unexplained = static_cast<int>(std::ceil(options_.reacquire_growth * backoff_unexplained_));
  } else {
    backoff_left_ = 0;
  }
  VisibilityFitter::Search search;
  const bool accepted = fitter_.Reacquire(data, fit, min_unexplained, &search);
  searches_ += search.searched ? 1 : 0;
  if (accepted) {
    ++reacquired_;
    backoff_left_ = 0;
    return true;
  }
  if (search.searched && options_.reacquire_backoff > 0) {
    backoff_left_ = options_.reacquire_backoff;
    backoff_unexplained_ = search.unexplained;
    backoff_unseen_ = std::move(unseen);
  } else if (backoff_left_ > 0) {
    --backoff_left_;
  }
  return false;
}

FitResult SequenceTracker::Next(const PointSet& data, const body::BodyPose* first_pose) {
  // Every fit of a frame (retries, re-acquisition) searches the same data: one tree.
  if (!data.index) return Next(IndexPoints(data), first_pose);
  last_attempts_ = 1;
  if (history_.empty()) {
    if (first_pose == nullptr) throw std::invalid_argument("SequenceTracker::Next: the first frame needs a start pose");
    // The workspace is judged in the fitted torso's frame; a first pose from the automatic
    // start is a coarse placement (shoulder 14-17 cm off in processing/track_stage) whose
    // torso frame is no reference yet.
    FitResult fit = fitter_.Fit(data, *first_pose, nullptr, false);
    if (ReacquireWithBackoff(data, fit)) ++last_attempts_;
    fitter_.Accept(fit);
    history_ = {fit.pose};
    accepted_rms_ = {fit.rms};
    last_lost_ = Lost(fit);
    Hold(fit);
    return fit;
  }
  const body::BodyPose& last = history_.back();
  const body::BodyPose predicted =
      history_.size() == 1 ? last : PredictConstantVelocity(icp_, history_.front(), last);
  FitResult best = fitter_.Fit(data, predicted, &held_);
  std::vector<double> window(accepted_rms_.begin(), accepted_rms_.end());
  std::nth_element(window.begin(), window.begin() + static_cast<long>(window.size() / 2), window.end());
  const double bound = options_.retry_rms_ratio * window[window.size() / 2];
  // A fit that lost the anchor left the body: always doubtful, and worse than any that kept it.
  const body::BodyPose previous = last;  // `last` may be replaced below
  auto score = [&](const FitResult& fit) { return Score(fit) + (fitter_.AnchorLost(fit, &previous) ? 1.0 : 0.0); };
  const bool bad = fitter_.AnchorLost(best, &previous) ||
                   (options_.retry_rms_ratio > 0 && (best.rms > bound || Lost(best) > last_lost_));
  bool accepted = !bad;
  if (bad) {
    // With one pose in the history the prediction is that pose: the fit from it is the one
    // just made (a fit is deterministic), so only a velocity has something to retry.
    std::vector<body::BodyPose> retries;
    if (history_.size() == 2) retries = {last, PredictConstantVelocity(icp_, history_.front(), last, true)};
    double best_score = score(best);
    for (const auto& start : retries) {
      FitResult fit = fitter_.Fit(data, start, &held_);
      ++last_attempts_;
      if (score(fit) < best_score) {
        best_score = score(fit);
        best = std::move(fit);
      }
    }
    accepted = best.rms <= bound && !fitter_.AnchorLost(best, &previous);
  }
  if (ReacquireWithBackoff(data, best)) {
    ++last_attempts_;
    accepted = false;  // no velocity across a re-acquisition
  }
  last_lost_ = Lost(best);
  if (fitter_.AnchorLost(best, &previous)) {
    // No fit kept the body: the next frame starts again from the last pose that did (a
    // broken pose fed forward drifted the demo take's swimmer metres away).
    return best;
  }
  Hold(best);
  if (best.rms <= bound) fitter_.Accept(best);
  if (accepted) {
    history_.push_back(best.pose);
    if (history_.size() > 2) history_.erase(history_.begin());
    accepted_rms_.push_back(best.rms);
    while (static_cast<int>(accepted_rms_.size()) > options_.rms_window) accepted_rms_.pop_front();
  } else {
    history_ = {best.pose};  // no velocity from a doubtful fit
  }
  return best;
}

std::vector<FitResult> TrackSequence(const ArticulatedIcp& icp, const std::vector<PointSet>& frames,
                                     const body::BodyPose& first_pose, TrackerOptions options) {
  SequenceTracker tracker(icp, options);
  std::vector<FitResult> results;
  results.reserve(frames.size());
  for (const PointSet& frame : frames) results.push_back(tracker.Next(frame, &first_pose));
  return results;
}

}  // namespace swimcap::track
