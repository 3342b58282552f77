// The parametric humanoid: 15 segments (the reference study's full-body model) built
// from capsules and ellipsoids, scaled from the standing height and optional segment
// lengths. Segment index = label in meshes (HumanoidSegment).
//
//   auto model = BuildHumanoid({.height = 1.72});   // Result<BodyModel>
//   BodyModel adult = DefaultHumanoid();             // 1.80 m adult swimmer
#pragma once

#include "common/body/body_model.h"
#include "common/result.h"

namespace swimcap::body {

enum HumanoidSegment : int {
  kPelvis = 0,
  kTorso,
  kHead,
  kRightUpperArm,
  kRightForearm,
  kRightHand,
  kLeftUpperArm,
  kLeftForearm,
  kLeftHand,
  kRightThigh,
  kRightShank,
  kRightFoot,
  kLeftThigh,
  kLeftShank,
  kLeftFoot,
};
inline constexpr int kHumanoidSegmentCount = 15;

/// Anthropometric defaults are fractions of the height H after Winter, "Biomechanics and
/// Motor Control of Human Movement" (4th ed., fig. 4.1, Drillis & Contini).
struct HumanoidOptions {
  double height = 1.80;         ///< standing height, floor to vertex, metres (1.0 - 2.5)
  double upper_arm_length = 0;  ///< shoulder to elbow centre; 0 = 0.186 H
  double forearm_length = 0;    ///< elbow to wrist centre; 0 = 0.146 H
  double hand_length = 0;       ///< wrist centre to fingertip; 0 = 0.108 H
  double thigh_length = 0;      ///< hip to knee centre; 0 = 0.245 H
  double shank_length = 0;      ///< knee to ankle centre; 0 = 0.246 H
  double foot_length = 0;       ///< heel to toe tip; 0 = 0.152 H
  double shoulder_width = 0;    ///< between the shoulder joint centres; 0 = 0.21 H
  double hip_width = 0;         ///< between the hip joint centres; 0 = 0.10 H
  double girth = 1.0;           ///< scales every radius (1 = lean athletic adult), 0.5 - 2

  /// Fields in range, and legs leave at least 0.3 H for pelvis, trunk and head.
  Status Check() const;
};

/// Builds the humanoid; errors name the offending option.
Result<BodyModel> BuildHumanoid(const HumanoidOptions& options);
/// BuildHumanoid({}) (cannot fail).
BodyModel DefaultHumanoid();

/// Rotation world_from_pelvis of a subject standing upright facing world +x in the world
/// frame of capture/sim/scene.h (x along the walkway, y across, z up): anterior -> +x,
/// superior -> +z, right -> -y.
Eigen::Matrix3d UprightFacingX();
/// Rotation world_from_pelvis of a prone swimmer heading +x (face down): superior -> +x,
/// anterior -> -z, right -> -y.
Eigen::Matrix3d ProneHeadingX();

}  // namespace swimcap::body
