// The simulated world of a take: a scene, a deterministic motion and the capture volume.
// StateAt(t) poses everything at scene time t (ns since the world epoch); the same t
// always gives the same state, which is what makes pre-rendering and ground truth exact.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "common/camera.h"
#include "common/result.h"

namespace swimcap::sim {

struct JointSample {
  std::string name;
  Eigen::Vector3d point_in_world;
};

/// World pose of one body segment (or test object) at an instant.
struct SegmentSample {
  std::string name;
  Rigid3 world_from_segment;
};

/// A body (or test object) moving deterministically.
class Motion {
 public:
  virtual ~Motion() = default;
  virtual std::string name() const = 0;
  virtual body::PosedPrimitives Pose(Duration t) const = 0;
  /// Joint centres (or object centres) at t, the kinematics ground truth.
  virtual std::vector<JointSample> Joints(Duration t) const = 0;
  /// World pose of every segment at t (empty for "none").
  virtual std::vector<SegmentSample> Segments(Duration t) const = 0;
};

/// Motions by name: "none" (empty scene), "ball" (a sphere and a capsule circling through
/// the volume; a simple target for render and hull tests), "crawl" (the common/body
/// humanoid's front-crawl stroke, arms through the volume's centre) and "gait" (walking
/// through the volume along +x). Errors name the unknown motion. A non-zero `time_offset`
/// runs the motion that far ahead of scene time (its pose at scene time t is the one at
/// t + time_offset; the name, and so World::Key, says so): a negative offset starts the
/// crawl further back along its lane.
Result<std::unique_ptr<Motion>> MakeMotion(const std::string& name, const Eigen::AlignedBox3d& volume,
                                           Duration time_offset = Duration::zero());
std::vector<std::string> MotionNames();

class World {
 public:
  World(SceneOptions scene, std::unique_ptr<Motion> motion, const Eigen::AlignedBox3d& volume);
  const Scene& scene() const { return scene_; }
  const Motion& motion() const { return *motion_; }
  const Eigen::AlignedBox3d& volume() const { return volume_; }
  WorldState StateAt(Duration scene_time) const;
  /// Stable description of everything that determines the pictures (cache key part).
  std::string Key() const;

 private:
  Scene scene_;
  std::unique_ptr<Motion> motion_;
  Eigen::AlignedBox3d volume_;
};

}  // namespace swimcap::sim
