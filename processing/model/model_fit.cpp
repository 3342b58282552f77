#include "processing/model/model_fit.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <unordered_map>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <fmt/format.h>
#include <nanoflann.hpp>

#include "processing/calib/least_squares.h"
#include "processing/io/input_error.h"
#include "processing/io/point_kdtree.h"

namespace swimcap::processing::model {

namespace {

using Eigen::Vector3d;
constexpr double kDeg = std::numbers::pi / 180.0;

// Parameter vector of the fit.
enum Param : int {
  kHeight = 0,
  kUpperArm,
  kForearm,
  kHand,
  kThigh,
  kShank,
  kFoot,
  kShoulderWidth,
  kHipWidth,
  kGirth,
  kPelvisX,
  kPelvisY,
  kPelvisZ,
  kYaw,
  kArmAbduction,
  kLegAbduction,
  kParamCount
};

using Cloud = processing::io::PointCloudAdaptor;
using KdTree = processing::io::PointKdTree;

double CapsuleDistance(const body::Capsule& c, const Vector3d& p) {
  const Vector3d ab = c.b_in_world - c.a_in_world;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - c.a_in_world).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (c.a_in_world + t * ab)).norm() - c.radius;
}

// Signed distance approximation of an ellipsoid (first order in the implicit function,
// exact on the surface and along the axes; good within a few cm of the surface).
double EllipsoidDistance(const body::Ellipsoid& e, const Vector3d& p) {
  const Vector3d q = e.world_from_ellipsoid.transpose() * (p - e.centre_in_world);
  const double k0 = q.cwiseQuotient(e.radii).norm();
  const double k1 = q.cwiseQuotient(e.radii.cwiseProduct(e.radii)).norm();
  if (k1 < 1e-12) return -e.radii.minCoeff();
  return k0 * (k0 - 1.0) / k1;
}

// d = signed distance to the union; `skip` = index of a primitive to leave out
// (capsules first, then ellipsoids), -1 none.
double UnionDistance(const body::PosedPrimitives& solid, const Vector3d& p, int skip = -1) {
  double d = std::numeric_limits<double>::infinity();
  int index = 0;
  for (const auto& c : solid.capsules) {
    if (index++ != skip) d = std::min(d, CapsuleDistance(c, p));
  }
  for (const auto& e : solid.ellipsoids) {
    if (index++ != skip) d = std::min(d, EllipsoidDistance(e, p));
  }
  return d;
}

// Residual on the expected side: weighted and Huber-capped (r^2 = w (2 c x - c^2) beyond c).
double Excess(double x, double weight, double cap) {
  const double s = std::sqrt(weight);
  return x <= cap ? s * x : s * std::sqrt(2 * cap * x - cap * cap);
}

// Fixed surface samples of a model primitive, parametrized on the primitive so they move
// smoothly with the body parameters: (primitive index, parameters).
struct SampleSpec {
  int primitive = 0;  ///< capsules first, then ellipsoids
  double u = 0, v = 0, w = 0;  ///< capsule: t along the axis (or cap code), angle; ellipsoid: theta, phi
  int kind = 0;                ///< 0 capsule side, 1 cap at a, 2 cap at b, 3 ellipsoid
};

std::vector<SampleSpec> Samples(const body::BodyModel& model) {
  std::vector<SampleSpec> out;
  constexpr int kAlong = 10, kAround = 8;
  int index = 0;
  for (std::size_t c = 0; c < model.capsules.size(); ++c, ++index) {
    for (int j = 0; j < kAround; ++j) {
      const double phi = 2 * std::numbers::pi * (j + 0.5) / kAround;
      for (int k = 0; k < kAlong; ++k) out.push_back({index, (k + 0.5) / kAlong, phi, 0, 0});
      out.push_back({index, 0, phi, 0, 1});
      out.push_back({index, 0, phi, 0, 2});
    }
    out.push_back({index, 1, 0, 0, 1});  // poles (u = 1 marks the pole)
    out.push_back({index, 1, 0, 0, 2});
  }
  constexpr int kTheta = 8, kPhi = 12;
  for (std::size_t e = 0; e < model.ellipsoids.size(); ++e, ++index) {
    for (int i = 0; i < kTheta; ++i) {
      for (int j = 0; j < kPhi; ++j) {
        out.push_back({index, std::numbers::pi * (i + 0.5) / kTheta, 2 * std::numbers::pi * (j + 0.5) / kPhi, 0, 3});
      }
    }
  }
  return out;
}

// The sample's point in the world for the posed model.
Vector3d SamplePoint(const body::BodyModel& model, const body::BodyPose& pose, const SampleSpec& s) {
  const int capsules = static_cast<int>(model.capsules.size());
  if (s.kind != 3) {
    const body::SegmentCapsule& c = model.capsules[static_cast<std::size_t>(s.primitive)];
    Vector3d axis = c.b_in_segment - c.a_in_segment;
    const double length = axis.norm();
    axis = length > 1e-12 ? Vector3d(axis / length) : Vector3d::UnitY();
    const Vector3d e1 = axis.unitOrthogonal();
    const Vector3d e2 = axis.cross(e1);
    const Vector3d ring = std::cos(s.v) * e1 + std::sin(s.v) * e2;
    Vector3d p;
    if (s.kind == 0) {
      p = c.a_in_segment + s.u * (c.b_in_segment - c.a_in_segment) + c.radius * ring;
    } else {
      const Vector3d end = s.kind == 1 ? c.a_in_segment : c.b_in_segment;
      const Vector3d out = s.kind == 1 ? Vector3d(-axis) : axis;
      p = s.u == 1 ? Vector3d(end + c.radius * out)
                   : Vector3d(end + c.radius * (std::sqrt(0.5) * out + std::sqrt(0.5) * ring));
    }
    return pose.world_from_segment[static_cast<std::size_t>(c.segment)] * p;
  }
  const body::SegmentEllipsoid& e = model.ellipsoids[static_cast<std::size_t>(s.primitive - capsules)];
  const Vector3d unit(std::sin(s.u) * std::cos(s.v), std::sin(s.u) * std::sin(s.v), std::cos(s.u));
  const Vector3d p = e.centre_in_segment + e.segment_from_ellipsoid * unit.cwiseProduct(e.radii);
  return pose.world_from_segment[static_cast<std::size_t>(e.segment)] * p;
}

struct Hull {
  std::vector<Vector3d> points, normals;  // full resolution (model-to-data planes)
  std::vector<Vector3d> thinned;          // data-to-model
};

// Per-vertex normals from triangles (area-weighted).
std::vector<Vector3d> NormalsFromTriangles(const body::Mesh& mesh) {
  std::vector<Vector3d> n(mesh.vertices.size(), Vector3d::Zero());
  for (const auto& t : mesh.triangles) {
    const Vector3d f = (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (int k = 0; k < 3; ++k) n[static_cast<std::size_t>(t[k])] += f;
  }
  for (auto& v : n) v = v.norm() > 0 ? Vector3d(v.normalized()) : Vector3d::UnitZ();
  return n;
}

std::vector<Vector3d> Thin(const std::vector<Vector3d>& points, double spacing) {
  std::unordered_map<std::uint64_t, bool> seen;
  std::vector<Vector3d> out;
  for (const auto& p : points) {
    const auto cell = [&](int axis) {
      return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(p[axis] / spacing)) + (1 << 20)) &
             0x1FFFFF;
    };
    const std::uint64_t key = cell(0) | (cell(1) << 21) | (cell(2) << 42);
    if (seen.emplace(key, true).second) out.push_back(p);
  }
  return out;
}

struct Decoded {
  body::HumanoidOptions body;
  Rigid3 world_from_pelvis;
  ReferencePose pose;
};

// Parameters -> body options within HumanoidOptions::Check's ranges (clamped, so the LM
// may step anywhere); the arm abduction stays within 25 deg of the named pose's, so a
// subject in another pose is refused by the outside check rather than fitted.
Decoded Decode(const Eigen::VectorXd& x, const ReferencePose& nominal) {
  Decoded d;
  body::HumanoidOptions& b = d.body;
  b.height = std::clamp(x[kHeight], 1.0, 2.5);
  const double h = b.height;
  auto in = [&](double value, double lo, double hi) { return std::clamp(value, lo * h * 1.001, hi * h * 0.999); };
  b.upper_arm_length = in(x[kUpperArm], 0.1, 0.3);
  b.forearm_length = in(x[kForearm], 0.08, 0.25);
  b.hand_length = in(x[kHand], 0.05, 0.16);
  b.thigh_length = in(x[kThigh], 0.15, 0.35);
  b.shank_length = in(x[kShank], 0.15, 0.35);
  b.foot_length = in(x[kFoot], 0.08, 0.22);
  b.shoulder_width = in(x[kShoulderWidth], 0.12, 0.32);
  b.hip_width = in(x[kHipWidth], 0.05, 0.2);
  b.girth = std::clamp(x[kGirth], 0.5, 2.0);
  // Legs must leave 0.3 H for pelvis, trunk and head (humanoid.cpp; ankle height 0.039 H).
  const double legs = b.thigh_length + b.shank_length, most = h * (1 - 0.039 - 0.3) * 0.999;
  if (legs > most) {
    b.thigh_length *= most / legs;
    b.shank_length *= most / legs;
  }
  const Eigen::Matrix3d yaw = Eigen::AngleAxisd(x[kYaw], Vector3d::UnitZ()).toRotationMatrix();
  d.world_from_pelvis.rotation = yaw * body::UprightFacingX();
  d.world_from_pelvis.translation = Vector3d(x[kPelvisX], x[kPelvisY], x[kPelvisZ]);
  d.pose.arm_abduction = std::clamp(x[kArmAbduction], std::max(-5 * kDeg, nominal.arm_abduction - 25 * kDeg),
                                    nominal.arm_abduction + 25 * kDeg);
  d.pose.leg_abduction = std::clamp(x[kLegAbduction], -5 * kDeg, 30 * kDeg);
  return d;
}

class Problem {
 public:
  Problem(const Hull& hull, const ModelFitOptions& options)
      : hull_(hull), options_(options), nominal_(ReferencePoseByName(options.pose)), cloud_{&hull.points},
        tree_(3, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(12)) {
    tree_.buildIndex();
    samples_ = Samples(body::DefaultHumanoid());
  }
  std::size_t residual_count() const { return hull_.thinned.size() + samples_.size(); }

  struct Evaluation {
    Eigen::VectorXd residuals;
    double excess_rms = 0;
    double outside_fraction = 0;
    int visible_samples = 0;
  };

  Evaluation Evaluate(const Eigen::VectorXd& x) const {
    Evaluation ev;
    ev.residuals = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(residual_count()));
    const Decoded d = Decode(x, nominal_);
    Result<body::BodyModel> built = body::BuildHumanoid(d.body);
    if (!built) {
      ev.residuals.setConstant(1.0);
      return ev;
    }
    const body::BodyModel& model = *built;
    const body::BodyPose pose = body::ForwardKinematics(model, ReferencePosture(model, d.pose, d.world_from_pelvis));
    const body::PosedPrimitives solid = body::Pose(model, pose);
    const double w = options_.excess_weight, cap = options_.excess_cap;
    Eigen::Index i = 0;
    double excess_sum = 0;
    int excess_n = 0;
    for (const Vector3d& h : hull_.thinned) {
      const double dist = UnionDistance(solid, h);
      ev.residuals[i++] = dist < 0 ? dist : Excess(dist, w, cap);
      if (dist > 0) {
        excess_sum += dist * dist;
        ++excess_n;
      }
    }
    int outside = 0;
    for (const SampleSpec& s : samples_) {
      const Vector3d m = SamplePoint(model, pose, s);
      if (UnionDistance(solid, m, s.primitive) < -1e-3) {  // buried in another primitive
        ev.residuals[i++] = 0;
        continue;
      }
      ++ev.visible_samples;
      std::uint32_t nearest = 0;
      double d2 = 0;
      nanoflann::KNNResultSet<double, std::uint32_t> result(1);
      result.init(&nearest, &d2);
      tree_.findNeighbors(result, m.data(), nanoflann::SearchParams(32, 0.0f, false));
      // Signed distance to the hull: the plane of the nearest hull point, or the plain
      // distance far from the hull (a limb where the hull has none).
      const Vector3d delta = m - hull_.points[nearest];
      double s_dist = delta.dot(hull_.normals[nearest]);
      if (std::sqrt(d2) > 0.05) s_dist = s_dist > -0.02 ? std::sqrt(d2) : s_dist;
      ev.residuals[i++] = s_dist > 0 ? s_dist : -Excess(-s_dist, w, cap);
      if (s_dist > options_.outside_distance) ++outside;
    }
    ev.excess_rms = excess_n > 0 ? std::sqrt(excess_sum / excess_n) : 0;
    ev.outside_fraction = ev.visible_samples > 0 ? static_cast<double>(outside) / ev.visible_samples : 1.0;
    return ev;
  }

 private:
  const Hull& hull_;
  const ModelFitOptions& options_;
  ReferencePose nominal_;
  Cloud cloud_;
  KdTree tree_;
  std::vector<SampleSpec> samples_;
};

}  // namespace

std::vector<std::string> ReferencePoseNames() { return {"t-pose", "anatomical"}; }

ReferencePose ReferencePoseByName(const std::string& name) {
  if (name == "t-pose") return {90 * kDeg, 8 * kDeg};
  if (name == "anatomical") return {0, 0};
  throw OptionsError("pose", fmt::format("unknown reference pose '{}' (expected one of: {})", name,
                                         fmt::join(ReferencePoseNames(), ", ")));
}

body::Posture ReferencePosture(const body::BodyModel& model, const ReferencePose& pose,
                               const Rigid3& world_from_pelvis) {
  body::Posture posture = body::Posture::Rest(model, world_from_pelvis);
  for (const char* joint : {"right_shoulder", "left_shoulder", "right_hip", "left_hip"}) {
    const int s = model.FindJoint(joint);
    if (s < 0) throw std::invalid_argument(fmt::format("ReferencePosture: the model has no joint '{}'", joint));
    const bool shoulder = std::string(joint).find("shoulder") != std::string::npos;
    body::ClinicalAngles a;
    a.adduction = -(shoulder ? pose.arm_abduction : pose.leg_abduction);
    posture.joint_rotations[static_cast<std::size_t>(s)] =
        body::JointRotationFromClinical(model.segments[static_cast<std::size_t>(s)], a);
  }
  return posture;
}

void ModelFitOptions::Check() const {
  ReferencePoseByName(pose);
  if (height != 0 && !(height >= 1.0 && height <= 2.5)) throw OptionsError("height", "must be 0 (fitted) or 1.0 - 2.5 m");
  if (!(data_spacing > 0)) throw OptionsError("data-spacing", "must be > 0");
  if (!(excess_weight > 0 && excess_weight <= 1)) throw OptionsError("excess-weight", "must be in (0, 1]");
  if (!(excess_cap > 0)) throw OptionsError("excess-cap", "must be > 0");
  if (max_iterations < 1) throw OptionsError("iterations", "must be >= 1");
  if (!(max_outside_fraction > 0 && max_outside_fraction <= 1))
    throw OptionsError("max-outside-fraction", "must be in (0, 1]");
  if (!(outside_distance > 0)) throw OptionsError("outside-distance", "must be > 0");
}

ModelFitResult FitHumanoidToHull(const body::Mesh& mesh, const ModelFitOptions& options, const std::string& source) {
  options.Check();
  if (mesh.vertices.empty()) throw InputError(source, "vertex", "the hull has no points");
  Hull hull;
  hull.points = mesh.vertices;
  if (mesh.normals.size() == mesh.vertices.size()) {
    hull.normals = mesh.normals;
  } else if (!mesh.triangles.empty()) {
    hull.normals = NormalsFromTriangles(mesh);
  } else {
    throw InputError(source, "normals",
                     "the hull points have no normals and no faces (write them with the hull stage: .points.ply or a mesh)");
  }
  for (const auto& p : hull.points) {
    if (!p.allFinite() || p.cwiseAbs().maxCoeff() > 1e4)
      throw InputError(source, "vertex", "coordinates not finite or beyond 10 km (not metres?)");
  }
  hull.thinned = Thin(hull.points, options.data_spacing);
  if (hull.thinned.size() < 200)
    throw InputError(source, "vertex",
                     fmt::format("{} points after thinning to {} m: too few for a person's hull", hull.thinned.size(),
                                 options.data_spacing));
  Eigen::AlignedBox3d box;
  Vector3d mean = Vector3d::Zero();
  for (const auto& p : hull.thinned) {
    box.extend(p);
    mean += p;
  }
  mean /= static_cast<double>(hull.thinned.size());
  const double tall = box.sizes().z();
  if (tall < 0.9 || tall > 2.7)
    throw InputError(source, "vertex",
                     fmt::format("the hull is {:.2f} m tall (z): not a standing person (1.0 - 2.5 m; world z must be up)",
                                 tall));

  // Start: height from the hull's extent, the lateral axis from the horizontal spread of
  // its upper half (arm span or shoulders), both headings tried.
  const ReferencePose pose = ReferencePoseByName(options.pose);
  const double h0 = options.height > 0 ? options.height : std::clamp(tall, 1.0, 2.5);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  int upper = 0;
  for (const auto& p : hull.thinned) {
    if (p.z() < box.min().z() + 0.6 * tall) continue;
    centre += p.head<2>();
    ++upper;
  }
  centre /= std::max(upper, 1);
  for (const auto& p : hull.thinned) {
    if (p.z() < box.min().z() + 0.6 * tall) continue;
    const Eigen::Vector2d q = p.head<2>() - centre;
    cov += q * q.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const Eigen::Vector2d lateral = eig.eigenvectors().col(1);
  const body::BodyModel start_model = body::BuildHumanoid({.height = h0}).value();
  Eigen::VectorXd x0(kParamCount);
  x0 << h0, 0.186 * h0, 0.146 * h0, 0.108 * h0, 0.245 * h0, 0.246 * h0, 0.152 * h0, 0.21 * h0, 0.10 * h0, 1.0,
      centre.x(), centre.y(), box.min().z() + start_model.standing_root_height, 0, pose.arm_abduction,
      pose.leg_abduction;

  const Problem problem(hull, options);
  // Unknowns: all but the height when it is given.
  std::vector<int> free;
  for (int p = 0; p < kParamCount; ++p) {
    if (!(p == kHeight && options.height > 0)) free.push_back(p);
  }
  ModelFitResult best;
  double best_cost = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x;
  for (int heading = 0; heading < 2; ++heading) {
    // Pelvis right axis (UprightFacingX: -y) turned by yaw onto +-lateral.
    const Eigen::Vector2d right = heading == 0 ? lateral : Eigen::Vector2d(-lateral);
    Eigen::VectorXd start = x0;
    start[kYaw] = std::atan2(right.x(), -right.y());
    auto full = [&](const Eigen::VectorXd& v) {
      Eigen::VectorXd x = start;
      for (std::size_t k = 0; k < free.size(); ++k) x[free[k]] = v[static_cast<Eigen::Index>(k)];
      return x;
    };
    Eigen::VectorXd v0(static_cast<Eigen::Index>(free.size()));
    for (std::size_t k = 0; k < free.size(); ++k) v0[static_cast<Eigen::Index>(k)] = start[free[k]];
    calib::LmOptions lm;
    lm.max_iterations = options.max_iterations;
    lm.relative_step = 1e-4;
    lm.function_tolerance = 1e-7;
    const calib::LmSummary summary =
        calib::MinimizeLm([&](const Eigen::VectorXd& v) { return problem.Evaluate(full(v)).residuals; }, v0, lm);
    if (summary.final_cost < best_cost) {
      best_cost = summary.final_cost;
      best_x = full(summary.x);
      best.iterations = summary.iterations;
    }
  }
  const Decoded d = Decode(best_x, pose);
  const Problem::Evaluation ev = problem.Evaluate(best_x);
  best.body = d.body;
  best.world_from_pelvis = d.world_from_pelvis;
  best.pose = d.pose;
  best.hull_points = static_cast<int>(hull.thinned.size());
  best.model_samples = ev.visible_samples;
  best.excess_rms = ev.excess_rms;
  best.outside_fraction = ev.outside_fraction;
  if (ev.outside_fraction > options.max_outside_fraction) {
    throw InputError(source, "pose",
                     fmt::format("the hull does not match the '{}' pose: after the fit {:.0f}% of the model's surface "
                                 "lies more than {:.0f} mm outside the hull (limit {:.0f}%); is the subject standing in "
                                 "that pose?",
                                 options.pose, 100 * ev.outside_fraction, 1e3 * options.outside_distance,
                                 100 * options.max_outside_fraction));
  }
  return best;
}

body::BodyModel FittedModel(const ModelFitResult& result) {
  return body::BuildHumanoid(result.body).value();
}

}  // namespace swimcap::processing::model
