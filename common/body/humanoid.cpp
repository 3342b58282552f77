#include "common/body/humanoid.h"

#include <cmath>

namespace swimcap::body {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

DofLimit Deg(double min, double max) {
  return {min * kDeg, max * kDeg};
}

struct Resolved {
  double h, upper_arm, forearm, hand, thigh, shank, foot, shoulder_width, hip_width;
  double ankle_height, pelvis, torso, head;  // vertical lengths
  double s;                                  // radius scale = girth * H / 1.8
};

double Or(double value, double fallback) {
  return value > 0 ? value : fallback;
}

Resolved Resolve(const HumanoidOptions& o) {
  Resolved r{};
  r.h = o.height;
  r.upper_arm = Or(o.upper_arm_length, 0.186 * r.h);
  r.forearm = Or(o.forearm_length, 0.146 * r.h);
  r.hand = Or(o.hand_length, 0.108 * r.h);
  r.thigh = Or(o.thigh_length, 0.245 * r.h);
  r.shank = Or(o.shank_length, 0.246 * r.h);
  r.foot = Or(o.foot_length, 0.152 * r.h);
  r.shoulder_width = Or(o.shoulder_width, 0.21 * r.h);
  r.hip_width = Or(o.hip_width, 0.10 * r.h);
  r.ankle_height = 0.039 * r.h;
  // What the legs leave is shared like Winter's 0.06 : 0.24 : 0.17 (hip centre to L5/S1,
  // L5/S1 to C7/T1, C7/T1 to vertex).
  const double rest = r.h - r.ankle_height - r.shank - r.thigh;
  r.pelvis = rest * 0.06 / 0.47;
  r.torso = rest * 0.24 / 0.47;
  r.head = rest * 0.17 / 0.47;
  r.s = o.girth * r.h / 1.8;
  return r;
}

Status CheckRange(const char* name, double value, double min, double max, bool zero_ok) {
  if (zero_ok && value == 0) return OkStatus();
  if (!(value >= min && value <= max)) {
    return MakeError(ErrorCode::kInvalidArgument, "humanoid option '{}' = {} is outside [{}, {}]{}",
                     name, value, min, max, zero_ok ? " (0 = derive from height)" : "");
  }
  return OkStatus();
}

}  // namespace

Status HumanoidOptions::Check() const {
  SWIMCAP_RETURN_IF_ERROR(CheckRange("height", height, 1.0, 2.5, false));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("girth", girth, 0.5, 2.0, false));
  const double h = height;
  SWIMCAP_RETURN_IF_ERROR(CheckRange("upper_arm_length", upper_arm_length, 0.1 * h, 0.3 * h, true));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("forearm_length", forearm_length, 0.08 * h, 0.25 * h, true));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("hand_length", hand_length, 0.05 * h, 0.16 * h, true));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("thigh_length", thigh_length, 0.15 * h, 0.35 * h, true));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("shank_length", shank_length, 0.15 * h, 0.35 * h, true));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("foot_length", foot_length, 0.08 * h, 0.22 * h, true));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("shoulder_width", shoulder_width, 0.12 * h, 0.32 * h, true));
  SWIMCAP_RETURN_IF_ERROR(CheckRange("hip_width", hip_width, 0.05 * h, 0.2 * h, true));
  const Resolved r = Resolve(*this);
  const double rest = r.h - r.ankle_height - r.shank - r.thigh;
  if (rest < 0.3 * h) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "humanoid options: thigh_length + shank_length = {:.3f} m leave {:.3f} m "
                     "of the height {:.3f} m for pelvis, trunk and head (need >= 0.3 H)",
                     r.thigh + r.shank, rest, h);
  }
  return OkStatus();
}

Result<BodyModel> BuildHumanoid(const HumanoidOptions& options) {
  SWIMCAP_RETURN_IF_ERROR(options.Check());
  const Resolved r = Resolve(options);
  const double s = r.s;
  BodyModel m;
  m.height = r.h;
  m.standing_root_height = r.ankle_height + r.shank + r.thigh;
  m.segments.resize(kHumanoidSegmentCount);

  auto segment = [&](int index, const char* name, int parent, const char* joint,
                     const Eigen::Vector3d& centre, std::array<DofLimit, 3> limits,
                     std::array<double, 3> sign) {
    m.segments[index] = Segment{name, parent, joint, centre, limits, sign};
  };
  auto capsule = [&](int seg, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius) {
    m.capsules.push_back({seg, a, b, radius});
  };
  auto ellipsoid = [&](int seg, const Eigen::Vector3d& centre, const Eigen::Vector3d& radii) {
    m.ellipsoids.push_back({seg, centre, Eigen::Matrix3d::Identity(), radii});
  };
  const Eigen::Vector3d down(0, -1, 0);

  // Trunk and head. Trunk/neck flexion bends the superior axis anteriorly, which is a
  // negative rotation about z, hence sign -1.
  segment(kPelvis, "pelvis", -1, "", Eigen::Vector3d::Zero(), {}, {1, 1, 1});
  segment(kTorso, "torso", kPelvis, "lumbar", {0, r.pelvis, 0},
          {Deg(-30, 60), Deg(-35, 35), Deg(-45, 45)}, {-1, 1, 1});
  segment(kHead, "head", kTorso, "neck", {0, r.torso, 0},
          {Deg(-60, 70), Deg(-45, 45), Deg(-80, 80)}, {-1, 1, 1});
  ellipsoid(kPelvis, {0, 0.035 * s, 0}, Eigen::Vector3d(0.10, 0.11, 0.165) * s);
  ellipsoid(kTorso, {0, 0.23 * r.torso, 0}, Eigen::Vector3d(0.10, 0.14, 0.145) * s);
  ellipsoid(kTorso, {0, 0.63 * r.torso, 0}, Eigen::Vector3d(0.115 * s, 0.40 * r.torso, 0.165 * s));
  const double shoulder_y = r.torso - 0.02 * r.h;
  const double shoulder_z = 0.5 * r.shoulder_width;
  capsule(kTorso, {0, shoulder_y - 0.01 * s, -(shoulder_z - 0.03 * s)},
          {0, shoulder_y - 0.01 * s, shoulder_z - 0.03 * s}, 0.055 * s);
  capsule(kHead, {0, 0, 0}, {0.01 * s, 0.09 * s, 0}, 0.055 * s);
  const Eigen::Vector3d head_radii(0.10 * s, 0.5 * r.head * 0.115 / 0.153, 0.085 * s);
  ellipsoid(kHead, {0.015 * s, r.head - head_radii.y(), 0}, head_radii);
  m.landmarks.push_back({"head_top", kHead, {0.015 * s, r.head, 0}});

  // Arms, legs. Adduction moves the limb medially: for the right side that is towards -z,
  // a positive rotation about x; mirrored (sign -1) on the left. Internal rotation turns
  // the anterior axis medially: positive about y on the right, negative on the left.
  for (int side = 0; side < 2; ++side) {
    const bool right = side == 0;
    const double lateral = right ? 1.0 : -1.0;  // +z is the subject's right
    const double mirror = right ? 1.0 : -1.0;
    const std::string p = right ? "right_" : "left_";
    const int upper = right ? kRightUpperArm : kLeftUpperArm;
    const int fore = right ? kRightForearm : kLeftForearm;
    const int hand = right ? kRightHand : kLeftHand;
    const int thigh = right ? kRightThigh : kLeftThigh;
    const int shank = right ? kRightShank : kLeftShank;
    const int foot = right ? kRightFoot : kLeftFoot;
    auto name = [&](const char* base) { return p + base; };
    auto add = [&](int index, const char* seg_name, int parent, const char* joint,
                   const Eigen::Vector3d& centre, std::array<DofLimit, 3> limits,
                   double flex_sign) {
      m.segments[index] =
          Segment{name(seg_name), parent, name(joint), centre, limits, {flex_sign, mirror, mirror}};
    };
    add(upper, "upper_arm", kTorso, "shoulder", {0, shoulder_y, lateral * shoulder_z},
        {Deg(-60, 180), Deg(-180, 50), Deg(-90, 90)}, 1);
    add(fore, "forearm", upper, "elbow", r.upper_arm * down,
        {Deg(0, 150), Deg(-10, 10), Deg(-90, 90)}, 1);
    add(hand, "hand", fore, "wrist", r.forearm * down, {Deg(-70, 80), Deg(-35, 20), Deg(-5, 5)}, 1);
    add(thigh, "thigh", kPelvis, "hip", {0, 0, lateral * 0.5 * r.hip_width},
        {Deg(-30, 125), Deg(-45, 30), Deg(-45, 45)}, 1);
    // Knee flexion swings the shank posteriorly: a negative rotation about z.
    add(shank, "shank", thigh, "knee", r.thigh * down, {Deg(0, 150), Deg(-10, 10), Deg(-30, 30)},
        -1);
    // Ankle: positive z lifts the toes (dorsiflexion).
    add(foot, "foot", shank, "ankle", r.shank * down, {Deg(-80, 30), Deg(-35, 25), Deg(-20, 20)},
        1);

    capsule(upper, Eigen::Vector3d::Zero(), r.upper_arm * down, 0.048 * s);
    capsule(fore, Eigen::Vector3d::Zero(), r.forearm * down, 0.037 * s);
    ellipsoid(hand, 0.5 * r.hand * down, Eigen::Vector3d(0.016 * s, 0.5 * r.hand, 0.045 * s));
    capsule(thigh, Eigen::Vector3d::Zero(), r.thigh * down, 0.072 * s);
    capsule(shank, Eigen::Vector3d::Zero(), r.shank * down, 0.048 * s);
    const double foot_radius = std::min(0.5 * r.ankle_height, 0.035 * s);
    const double heel_back = 0.22 * r.foot;
    const double sole_y = -(r.ankle_height - foot_radius);
    capsule(foot, {-heel_back + foot_radius, sole_y, 0},
            {r.foot - heel_back - foot_radius, sole_y, 0}, foot_radius);

    m.landmarks.push_back({p + "fingertip", hand, r.hand * down});
    m.landmarks.push_back({p + "toe", foot, {r.foot - heel_back, sole_y, 0}});
    m.landmarks.push_back({p + "heel", foot, {-heel_back, sole_y, 0}});
  }
  return m;
}

BodyModel DefaultHumanoid() {
  return BuildHumanoid(HumanoidOptions{}).value();
}

Eigen::Matrix3d UprightFacingX() {
  Eigen::Matrix3d world_from_pelvis;
  world_from_pelvis.col(0) = Eigen::Vector3d::UnitX();   // anterior
  world_from_pelvis.col(1) = Eigen::Vector3d::UnitZ();   // superior
  world_from_pelvis.col(2) = -Eigen::Vector3d::UnitY();  // right
  return world_from_pelvis;
}

Eigen::Matrix3d ProneHeadingX() {
  Eigen::Matrix3d world_from_pelvis;
  world_from_pelvis.col(0) = -Eigen::Vector3d::UnitZ();  // anterior: face down
  world_from_pelvis.col(1) = Eigen::Vector3d::UnitX();   // superior: heading
  world_from_pelvis.col(2) = -Eigen::Vector3d::UnitY();  // right
  return world_from_pelvis;
}

}  // namespace swimcap::body
