// Helpers shared by the articulated ICP tests: surface samples of a posed model, joint
// errors, random perturbations of a posture and a perturbed swim arm to fit.
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "common/body/humanoid.h"
#include "common/body/motion.h"
#include "common/body/rotation.h"
#include "common/body/surface.h"
#include "common/time.h"
#include "processing/track/articulated_icp.h"

namespace swimcap::track::testing {

using body::BodyPose;
using body::Posture;

inline PointSet SampleData(const body::BodyModel& model, const BodyPose& pose, const std::vector<bool>& keep,
                    std::uint64_t seed, double density = 6000) {
  body::SurfaceSamplingOptions options;
  options.points_per_square_metre = density;
  options.seed = seed;
  PointSet data;
  for (const auto& s : body::SampleSurface(body::Pose(model, pose), options)) {
    if (!keep[s.segment]) continue;
    data.points_in_world.push_back(s.point_in_world);
    data.normals_in_world.push_back(s.normal_in_world);
  }
  return data;
}

inline double MaxJointError(const body::BodyModel& model, const BodyPose& a, const BodyPose& b,
                     const std::vector<std::string>& joints) {
  const auto ca = body::JointCentresInWorld(model, a), cb = body::JointCentresInWorld(model, b);
  double worst = 0;
  for (std::size_t i = 0; i < ca.size(); ++i) {
    if (!joints.empty() && std::find(joints.begin(), joints.end(), ca[i].joint) == joints.end()) continue;
    worst = std::max(worst, (ca[i].point_in_world - cb[i].point_in_world).norm());
  }
  return worst;
}

// Rotates each listed joint by `degrees` about a random axis and shifts the root.
inline Posture Perturb(const Posture& truth, const std::vector<int>& joints, double degrees, double root_mm,
                std::mt19937& rng) {
  std::normal_distribution<double> normal;
  Posture p = truth;
  for (int s : joints) {
    Eigen::Vector3d axis(normal(rng), normal(rng), normal(rng));
    p.joint_rotations[s] = p.joint_rotations[s] * body::ExpSO3(axis.normalized() * degrees * M_PI / 180);
  }
  Eigen::Vector3d dir(normal(rng), normal(rng), normal(rng));
  p.world_from_root.translation += dir.normalized() * root_mm * 1e-3;
  Eigen::Vector3d axis(normal(rng), normal(rng), normal(rng));
  p.world_from_root.rotation = body::ExpSO3(axis.normalized() * 0.3 * degrees * M_PI / 180) * p.world_from_root.rotation;
  return p;
}

inline const std::vector<std::string> kArmJoints = {"right_shoulder", "right_elbow", "right_wrist"};

// The right swim arm `ms` into the crawl: a track model, the swim chain, the true pose,
// surface samples of the chain's matched segments (`sample_seed`, `density` points/m^2) and
// a start with the arm's three joints turned by `degrees` and the root moved by `root_mm`
// (Perturb with `perturb_seed`).
struct SwimArmScene {
  SwimArmScene(const TrackModelOptions& model_options, int ms, std::uint64_t sample_seed, double density,
               unsigned perturb_seed, double degrees, double root_mm)
      : track_model(BuildTrackModel(model, model_options)),
        chain(Chain::SwimArm(model)),
        truth(swim.PostureAt(Milliseconds(ms))),
        truth_pose(body::ForwardKinematics(model, truth)),
        data(SampleData(model, truth_pose, chain.matched, sample_seed, density)) {
    std::mt19937 rng(perturb_seed);
    start = body::ForwardKinematics(
        model, Perturb(truth, {body::kRightUpperArm, body::kRightForearm, body::kRightHand}, degrees, root_mm, rng));
  }
  SwimArmScene(const SwimArmScene&) = delete;
  SwimArmScene& operator=(const SwimArmScene&) = delete;

  body::FrontCrawlMotion swim;
  const body::BodyModel& model = swim.model();
  TrackModel track_model;
  Chain chain;
  Posture truth;
  BodyPose truth_pose;
  PointSet data;
  BodyPose start;
};

}  // namespace swimcap::track::testing
