#include "common/body/motion.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/body/periodic_spline.h"
#include "common/body/rotation.h"

namespace swimcap::body {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
using internal::PeriodicSpline;
using Keys = std::vector<std::pair<double, double>>;
using VecKeys = std::vector<std::pair<double, Eigen::Vector3d>>;

Status CheckRange(const char* name, double value, double min, double max) {
  if (!(value >= min && value <= max)) {
    return MakeError(ErrorCode::kInvalidArgument, "motion option '{}' = {} is outside [{}, {}]",
                     name, value, min, max);
  }
  return OkStatus();
}

const char* PhaseName(double u, const std::vector<std::pair<double, const char*>>& phases) {
  const char* name = phases.front().second;
  for (const auto& [start, phase] : phases) {
    if (u >= start) name = phase;
  }
  return name;
}

/// Seconds as double for the smooth curves (the interface stays integer ns).
double Seconds(Duration t) {
  return ToSeconds(t);
}

}  // namespace

MotionPhase CyclePosition(Duration t, Duration period) {
  const std::int64_t p = period.count();
  std::int64_t cycle = t.count() / p;
  std::int64_t rest = t.count() % p;
  if (rest < 0) {
    rest += p;
    --cycle;
  }
  return MotionPhase{"", static_cast<double>(rest) / static_cast<double>(p), cycle};
}

std::vector<ClinicalAngles> Motion::JointAnglesAt(Duration t) const {
  const Posture posture = PostureAt(t);
  std::vector<ClinicalAngles> out(model().segments.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (model().segments[i].parent < 0) continue;
    out[i] = ClinicalFromJointRotation(model().segments[i], posture.joint_rotations[i]);
  }
  return out;
}

BodyPose Motion::PoseAt(Duration t) const {
  return ForwardKinematics(model(), PostureAt(t));
}

// ---------------------------------------------------------------------------------------
// Front crawl

namespace {

// Right-arm keyframes at cycle fractions. Wrist path in the swimmer frame, metres for a
// 0.598 m arm reach: forward of the shoulder line, outward of the body mid-line, below
// the body centre line (the water surface is 0.15 m above it by default).
const VecKeys& WristPath() {
  static const VecKeys keys = {
      {0.00, {0.48, 0.10, -0.10}},                              // entry, in front of the shoulder
      {FrontCrawlMotion::kDownsweepStart, {0.56, 0.08, 0.02}},  // end of glide, arm extended
      {FrontCrawlMotion::kInsweepStart, {0.32, 0.48, 0.28}},    // catch: +0.40 out, +0.26 down
      {FrontCrawlMotion::kUpsweepStart, {-0.02, 0.08, 0.40}},   // under the chest, deepest
      {FrontCrawlMotion::kRecoveryStart, {-0.38, 0.26, 0.05}},  // by the hip, before exit
      {0.78, {-0.40, 0.30, -0.18}},                             // out of the water
      {0.88, {0.05, 0.32, -0.30}},                              // mid-recovery, over the water
  };
  return keys;
}

// Where the elbow points (forward, outward, up): high elbow under water and in recovery.
const VecKeys& ElbowPole() {
  static const VecKeys keys = {
      {0.00, {0.0, 0.4, 1.0}},  {0.16, {0.0, 0.6, 1.0}}, {0.38, {-0.2, 1.0, 0.8}},
      {0.55, {0.0, 1.0, 0.3}},  {0.70, {0.0, 1.0, 0.8}}, {0.78, {0.0, 0.6, 1.0}},
      {0.88, {-0.3, 0.3, 1.0}},
  };
  return keys;
}

const Keys& ForearmPronationDeg() {
  static const Keys keys = {{0.00, 60}, {0.16, 40}, {0.38, 30}, {0.55, 20},
                            {0.70, 40}, {0.78, 70}, {0.88, 50}};
  return keys;
}

const Keys& WristFlexionDeg() {
  static const Keys keys = {{0.00, 10},  {0.16, 0}, {0.38, 20}, {0.55, 10},
                            {0.70, -20}, {0.78, 0}, {0.88, 10}};
  return keys;
}

constexpr double kReferenceReach = 0.598;  // arm reach of the default 1.80 m body

struct ArmSolution {
  Eigen::Matrix3d torso_from_upper;
  double elbow_flexion = 0;  // radians
};

// Two-link IK: shoulder at `shoulder`, wrist target `wrist`, elbow pushed towards `pole`.
// Upper arm frame: y from elbow to shoulder, x the side the forearm bends to.
ArmSolution SolveArm(const Rigid3& world_from_torso, const Eigen::Vector3d& shoulder,
                     const Eigen::Vector3d& wrist, const Eigen::Vector3d& pole, double upper,
                     double fore) {
  const Eigen::Vector3d to_wrist = wrist - shoulder;
  const double raw = to_wrist.norm();
  const Eigen::Vector3d u =
      raw > 1e-12 ? Eigen::Vector3d(to_wrist / raw) : Eigen::Vector3d::UnitX();
  const double dist = std::clamp(raw, std::abs(upper - fore) + 1e-6, upper + fore - 1e-9);
  const double cos_alpha =
      std::clamp((upper * upper + dist * dist - fore * fore) / (2 * upper * dist), -1.0, 1.0);
  const double alpha = std::acos(cos_alpha);
  Eigen::Vector3d v = pole - pole.dot(u) * u;
  if (v.norm() < 1e-9) v = u.unitOrthogonal();
  v.normalize();
  const Eigen::Vector3d to_elbow = std::cos(alpha) * u + std::sin(alpha) * v;
  Eigen::Matrix3d world_from_upper;
  world_from_upper.col(0) = std::sin(alpha) * u - std::cos(alpha) * v;
  world_from_upper.col(1) = -to_elbow;
  world_from_upper.col(2) = world_from_upper.col(0).cross(world_from_upper.col(1));
  ArmSolution out;
  out.torso_from_upper = world_from_torso.rotation.transpose() * world_from_upper;
  out.elbow_flexion = std::atan2(dist * std::sin(alpha), dist * std::cos(alpha) - upper);
  return out;
}

}  // namespace

Status FrontCrawlOptions::Check() const {
  SWIMCAP_RETURN_IF_ERROR(body.Check());
  SWIMCAP_RETURN_IF_ERROR(CheckRange("stroke_period (s)", ToSeconds(stroke_period), 0.8, 3.0));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("forward_speed", forward_speed, 0.0, 2.5));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("torso_roll_deg", torso_roll_deg, 0.0, 70.0));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("pelvis_roll_fraction", pelvis_roll_fraction, 0.0, 1.0));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("kicks_per_cycle", kicks_per_cycle, 0, 12));
  if (kicks_per_cycle % 2 != 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "motion option 'kicks_per_cycle' = {} must be even (legs alternate)",
                     kicks_per_cycle);
  }
  SWIMCAP_RETURN_IF_ERROR(CheckRange("kick_hip_amplitude_deg", kick_hip_amplitude_deg, 0.0, 30.0));
  if (!pelvis_start_in_world.allFinite()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "motion option 'pelvis_start_in_world' is not finite");
  }
  return OkStatus();
}

FrontCrawlMotion::FrontCrawlMotion(const FrontCrawlOptions& options) : options_(options) {
  options_.Check().ValueOrThrow();
  model_ = BuildHumanoid(options_.body).value();
  const double reach = model_.segments[kRightForearm].joint_centre_in_parent.norm() +
                       model_.segments[kRightHand].joint_centre_in_parent.norm();
  reach_scale_ = reach / kReferenceReach;
}

MotionPhase FrontCrawlMotion::ArmPhaseAt(Duration t, bool right) const {
  MotionPhase phase =
      CyclePosition(right ? t : t - options_.stroke_period / 2, options_.stroke_period);
  phase.name = PhaseName(phase.cycle_fraction, {{0.0, "entry_glide"},
                                                {kDownsweepStart, "downsweep"},
                                                {kInsweepStart, "insweep"},
                                                {kUpsweepStart, "upsweep"},
                                                {kRecoveryStart, "recovery"}});
  return phase;
}

MotionPhase FrontCrawlMotion::PhaseAt(Duration t) const {
  return ArmPhaseAt(t, true);
}

Eigen::Vector3d FrontCrawlMotion::WristTargetInWorld(Duration t, bool right) const {
  static const PeriodicSpline<Eigen::Vector3d> path(WristPath());
  const double u = ArmPhaseAt(t, right).cycle_fraction;
  const Eigen::Vector3d p = path(u) * reach_scale_;
  const Eigen::Vector3d pelvis =
      options_.pelvis_start_in_world + Eigen::Vector3d(options_.forward_speed * Seconds(t), 0, 0);
  const double shoulder_forward = model_.segments[kTorso].joint_centre_in_parent.y() +
                                  model_.segments[kRightUpperArm].joint_centre_in_parent.y();
  // Swimmer frame -> world: forward +x, outward -y (right) / +y (left), down -z.
  return {pelvis.x() + shoulder_forward + p.x(), pelvis.y() + (right ? -p.y() : p.y()),
          pelvis.z() - p.z()};
}

Posture FrontCrawlMotion::PostureAt(Duration t) const {
  static const PeriodicSpline<Eigen::Vector3d> pole_curve(ElbowPole());
  static const PeriodicSpline<double> pronation_curve(ForearmPronationDeg());
  static const PeriodicSpline<double> wrist_curve(WristFlexionDeg());
  const double u = CyclePosition(t, options_.stroke_period).cycle_fraction;
  Posture posture = Posture::Rest(model_);

  // Roll about the heading (+x): positive puts the right side down; it peaks in the
  // middle of the right arm's pull (u = 0.5) and the left arm's (u = 0).
  const double roll = options_.torso_roll_deg * kDeg * std::sin(2 * kPi * (u - 0.25));
  const double pelvis_roll = options_.pelvis_roll_fraction * roll;
  const Eigen::Vector3d pelvis =
      options_.pelvis_start_in_world + Eigen::Vector3d(options_.forward_speed * Seconds(t), 0, 0);
  posture.world_from_root = Rigid3{RotationX(pelvis_roll) * ProneHeadingX(), pelvis};
  // The torso's y axis is the heading, so the extra roll is a rotation about torso y.
  posture.joint_rotations[kTorso] = RotationY(roll - pelvis_roll);
  // Look slightly forward (neck extension) and turn the head back against the roll.
  posture.joint_rotations[kHead] =
      JointRotationFromClinical(model_.segments[kHead], {-10 * kDeg, 0, 0}) *
      RotationY(-0.6 * roll);

  const Rigid3 world_from_torso =
      posture.world_from_root *
      Rigid3{posture.joint_rotations[kTorso], model_.segments[kTorso].joint_centre_in_parent};
  for (bool right : {true, false}) {
    const int upper = right ? kRightUpperArm : kLeftUpperArm;
    const int fore = right ? kRightForearm : kLeftForearm;
    const int hand = right ? kRightHand : kLeftHand;
    const double arm_u = ArmPhaseAt(t, right).cycle_fraction;
    const Eigen::Vector3d pole_swimmer = pole_curve(arm_u);
    const Eigen::Vector3d pole(pole_swimmer.x(), right ? -pole_swimmer.y() : pole_swimmer.y(),
                               pole_swimmer.z());
    const Eigen::Vector3d shoulder =
        world_from_torso * model_.segments[upper].joint_centre_in_parent;
    const ArmSolution arm = SolveArm(world_from_torso, shoulder, WristTargetInWorld(t, right), pole,
                                     model_.segments[fore].joint_centre_in_parent.norm(),
                                     model_.segments[hand].joint_centre_in_parent.norm());
    posture.joint_rotations[upper] = arm.torso_from_upper;
    posture.joint_rotations[fore] = JointRotationFromClinical(
        model_.segments[fore], {arm.elbow_flexion, 0, pronation_curve(arm_u) * kDeg});
    posture.joint_rotations[hand] =
        JointRotationFromClinical(model_.segments[hand], {wrist_curve(arm_u) * kDeg, 0, 0});
  }

  // Flutter kick: the legs alternate; the knee lags the hip; the feet stay pointed.
  const double kick = 2 * kPi * (options_.kicks_per_cycle / 2) * u;
  for (bool right : {true, false}) {
    const double phase = kick + (right ? 0.0 : kPi);
    const double hip = options_.kick_hip_amplitude_deg * std::sin(phase);
    const double knee = 15.0 + 15.0 * std::sin(phase - 0.8);
    const double ankle = -60.0 + 8.0 * std::sin(phase - 1.2);
    const int thigh = right ? kRightThigh : kLeftThigh;
    const int shank = right ? kRightShank : kLeftShank;
    const int foot = right ? kRightFoot : kLeftFoot;
    posture.joint_rotations[thigh] =
        JointRotationFromClinical(model_.segments[thigh], {hip * kDeg, 0, 0});
    posture.joint_rotations[shank] =
        JointRotationFromClinical(model_.segments[shank], {knee * kDeg, 0, 0});
    posture.joint_rotations[foot] =
        JointRotationFromClinical(model_.segments[foot], {ankle * kDeg, 0, 0});
  }
  return posture;
}

// ---------------------------------------------------------------------------------------
// Gait

namespace {

constexpr double kPelvicTiltDeg = 10;  // anterior tilt of the pelvis (superior axis forward)

struct GaitCurves {
  PeriodicSpline<double> hip_flexion{
      Keys{{0.00, 30}, {0.12, 27}, {0.30, 8}, {0.52, -10}, {0.62, 0}, {0.75, 22}, {0.87, 32}}};
  PeriodicSpline<double> hip_adduction{Keys{{0.00, 0}, {0.15, 6}, {0.50, 0}, {0.72, -5}}};
  PeriodicSpline<double> knee_flexion{Keys{
      {0.00, 3}, {0.14, 18}, {0.38, 4}, {0.50, 10}, {0.62, 40}, {0.73, 62}, {0.87, 30}, {0.95, 2}}};
  PeriodicSpline<double> ankle_flexion{
      Keys{{0.00, 0}, {0.07, -6}, {0.30, 5}, {0.47, 10}, {0.62, -15}, {0.75, -2}, {0.88, 2}}};
};

const GaitCurves& Curves() {
  static const GaitCurves curves;
  return curves;
}

}  // namespace

Status GaitOptions::Check() const {
  SWIMCAP_RETURN_IF_ERROR(body.Check());
  SWIMCAP_RETURN_IF_ERROR(CheckRange("period (s)", ToSeconds(period), 0.7, 2.0));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("speed", speed, 0.0, 3.0));
  if (!start_on_floor.allFinite()) {
    return MakeError(ErrorCode::kInvalidArgument, "motion option 'start_on_floor' is not finite");
  }
  return OkStatus();
}

std::vector<ClinicalAngles> GaitMotion::JointAnglesAt(Duration t) const {
  const GaitCurves& c = Curves();
  const double u = CyclePosition(t, options_.period).cycle_fraction;
  std::vector<ClinicalAngles> a(model_.segments.size());
  for (bool right : {true, false}) {
    const double v = right ? u : u + 0.5;      // the left leg half a cycle later
    const double other = right ? u + 0.5 : u;  // the arm swings with the opposite leg
    a[right ? kRightThigh : kLeftThigh] = {c.hip_flexion(v) * kDeg, c.hip_adduction(v) * kDeg, 0};
    a[right ? kRightShank : kLeftShank] = {c.knee_flexion(v) * kDeg, 0, 0};
    a[right ? kRightFoot : kLeftFoot] = {c.ankle_flexion(v) * kDeg, 0, 0};
    const double shoulder = 0.6 * (c.hip_flexion(other) - 10.0);
    a[right ? kRightUpperArm : kLeftUpperArm] = {shoulder * kDeg, -8 * kDeg, 0};
    a[right ? kRightForearm : kLeftForearm] = {(20.0 + 0.5 * std::max(shoulder, 0.0)) * kDeg, 0, 0};
  }
  // The pelvis is tilted anteriorly by kPelvicTiltDeg (world_from_root); the lumbar joint
  // extends by as much so the trunk leans only 3 deg forward.
  a[kTorso] = {(3.0 - kPelvicTiltDeg) * kDeg, 0, 0};
  return a;
}

Posture GaitMotion::PostureAtHeight(Duration t, double pelvis_height) const {
  const std::vector<ClinicalAngles> angles = JointAnglesAt(t);
  Posture posture = Posture::Rest(model_);
  for (std::size_t i = 0; i < angles.size(); ++i) {
    if (model_.segments[i].parent < 0) continue;
    posture.joint_rotations[i] = JointRotationFromClinical(model_.segments[i], angles[i]);
  }
  // Clinical hip flexion is thigh relative to pelvis; with the usual anterior pelvic tilt
  // the thigh's angle to the vertical is ~10 deg less, as in real walking.
  posture.world_from_root =
      Rigid3{UprightFacingX() * RotationZ(-kPelvicTiltDeg * kDeg),
             options_.start_on_floor + Eigen::Vector3d(speed_ * Seconds(t), 0, pelvis_height)};
  return posture;
}

Posture GaitMotion::PostureAt(Duration t) const {
  // Pose at the standing height, then lower the body so the lowest sole touches z = 0.
  Posture posture = PostureAtHeight(t, model_.standing_root_height);
  const BodyPose pose = ForwardKinematics(model_, posture);
  double lowest = 1e9;
  for (const SegmentCapsule& c : model_.capsules) {
    if (c.segment != kRightFoot && c.segment != kLeftFoot) continue;
    const Rigid3& world_from_foot = pose.world_from_segment[c.segment];
    lowest = std::min({lowest, (world_from_foot * c.a_in_segment).z() - c.radius,
                       (world_from_foot * c.b_in_segment).z() - c.radius});
  }
  posture.world_from_root.translation.z() -= lowest - options_.start_on_floor.z();
  return posture;
}

GaitMotion::GaitMotion(const GaitOptions& options) : options_(options) {
  options_.Check().ValueOrThrow();
  model_ = BuildHumanoid(options_.body).value();
  speed_ = options_.speed;
  if (speed_ == 0) {
    // The right ankle moves backwards relative to the pelvis during stance (heel strike
    // at 0 to toe-off at 0.62); walking at that mean rate keeps the stance foot in place.
    const Duration toe_off = Duration(static_cast<std::int64_t>(0.62 * options_.period.count()));
    const BodyPose strike = ForwardKinematics(model_, PostureAtHeight(Duration(0), 1.0));
    const BodyPose off = ForwardKinematics(model_, PostureAtHeight(toe_off, 1.0));
    const double ankle_back = (strike.world_from_segment[kRightFoot].translation -
                               strike.world_from_segment[kPelvis].translation)
                                  .x() -
                              (off.world_from_segment[kRightFoot].translation -
                               off.world_from_segment[kPelvis].translation)
                                  .x();
    speed_ = ankle_back / ToSeconds(toe_off);
  }
}

MotionPhase GaitMotion::PhaseAt(Duration t) const {
  MotionPhase phase = CyclePosition(t, options_.period);
  phase.name = PhaseName(phase.cycle_fraction, {{0.0, "loading_response"},
                                                {0.12, "mid_stance"},
                                                {0.31, "terminal_stance"},
                                                {0.50, "pre_swing"},
                                                {0.62, "initial_swing"},
                                                {0.75, "mid_swing"},
                                                {0.87, "terminal_swing"}});
  return phase;
}

Result<std::unique_ptr<Motion>> MakeMotion(const std::string& name, const HumanoidOptions& body) {
  try {
    if (name == "front_crawl") {
      FrontCrawlOptions options;
      options.body = body;
      return std::unique_ptr<Motion>(std::make_unique<FrontCrawlMotion>(options));
    }
    if (name == "gait") {
      GaitOptions options;
      options.body = body;
      return std::unique_ptr<Motion>(std::make_unique<GaitMotion>(options));
    }
  } catch (const ErrorException& e) {
    return e.error();
  }
  return MakeError(ErrorCode::kInvalidArgument,
                   "unknown motion '{}' (expected 'front_crawl' or 'gait')", name);
}

}  // namespace swimcap::body
