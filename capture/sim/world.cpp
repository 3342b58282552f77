#include "capture/sim/world.h"

#include <cmath>

#include <fmt/format.h>

#include "capture/sim/raycast.h"
#include "common/body/motion.h"

namespace swimcap::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;

class NoMotion final : public Motion {
 public:
  std::string name() const override { return "none"; }
  body::PosedPrimitives Pose(Duration) const override { return {}; }
  std::vector<JointSample> Joints(Duration) const override { return {}; }
  std::vector<SegmentSample> Segments(Duration) const override { return {}; }
};

// A sphere and a capsule circling through the volume (4 s per lap), the capsule tumbling.
class BallMotion final : public Motion {
 public:
  explicit BallMotion(const Eigen::AlignedBox3d& volume) : volume_(volume) {}
  std::string name() const override { return "ball"; }

  body::PosedPrimitives Pose(Duration t) const override {
    body::PosedPrimitives p;
    const auto [ball, capsule_centre, axis] = Place(t);
    p.capsules.push_back(body::Capsule{ball, ball, 0.12, 0});
    p.capsules.push_back(body::Capsule{capsule_centre - 0.25 * axis, capsule_centre + 0.25 * axis, 0.06, 1});
    return p;
  }
  std::vector<JointSample> Joints(Duration t) const override {
    const auto [ball, capsule_centre, axis] = Place(t);
    (void)axis;
    return {{"ball", ball}, {"capsule", capsule_centre}};
  }
  std::vector<SegmentSample> Segments(Duration t) const override {
    const auto [ball, capsule_centre, axis] = Place(t);
    Rigid3 ball_pose;
    ball_pose.translation = ball;
    Rigid3 capsule_pose;
    // The capsule's own z axis is its axis.
    capsule_pose.rotation = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis).toRotationMatrix();
    capsule_pose.translation = capsule_centre;
    return {{"ball", ball_pose}, {"capsule", capsule_pose}};
  }

 private:
  struct Placement {
    Eigen::Vector3d ball, capsule_centre, axis;
  };
  Placement Place(Duration t) const {
    const double s = ToSeconds(t);
    const Eigen::Vector3d c = volume_.center();
    const Eigen::Vector3d h = 0.3 * volume_.sizes();
    const double a = 2 * kPi * s / 4.0;
    const Eigen::Vector3d ball = c + Eigen::Vector3d(h.x() * std::cos(a), h.y() * std::sin(a), 0.5 * h.z() * std::sin(2 * a));
    const Eigen::Vector3d capsule_centre = c - Eigen::Vector3d(h.x() * std::cos(a), h.y() * std::sin(a), 0.0);
    const Eigen::Vector3d axis(std::cos(3 * a), std::sin(3 * a) * 0.6, std::sin(2 * a) * 0.8);
    return {ball, capsule_centre, axis.normalized()};
  }
  Eigen::AlignedBox3d volume_;
};

// The parametric humanoid of common/body performing one of its motions.
class HumanoidMotion final : public Motion {
 public:
  HumanoidMotion(std::string name, std::unique_ptr<body::Motion> motion)
      : name_(std::move(name)), motion_(std::move(motion)) {}
  std::string name() const override { return name_; }
  body::PosedPrimitives Pose(Duration t) const override {
    return body::Pose(motion_->model(), motion_->PoseAt(t));
  }
  std::vector<SegmentSample> Segments(Duration t) const override {
    const body::BodyPose pose = motion_->PoseAt(t);
    std::vector<SegmentSample> out;
    const auto& segments = motion_->model().segments;
    for (std::size_t i = 0; i < segments.size() && i < pose.world_from_segment.size(); ++i) {
      out.push_back({segments[i].name, pose.world_from_segment[i]});
    }
    return out;
  }
  std::vector<JointSample> Joints(Duration t) const override {
    std::vector<JointSample> out;
    for (const auto& j : body::JointCentresInWorld(motion_->model(), motion_->PoseAt(t))) {
      out.push_back({j.joint, j.point_in_world});
    }
    return out;
  }

 private:
  std::string name_;
  std::unique_ptr<body::Motion> motion_;
};

// Another motion running `offset` ahead of scene time (behind when negative).
class ShiftedMotion final : public Motion {
 public:
  ShiftedMotion(std::unique_ptr<Motion> motion, Duration offset) : motion_(std::move(motion)), offset_(offset) {}
  std::string name() const override { return fmt::format("{}@{}ns", motion_->name(), offset_.count()); }
  body::PosedPrimitives Pose(Duration t) const override { return motion_->Pose(t + offset_); }
  std::vector<JointSample> Joints(Duration t) const override { return motion_->Joints(t + offset_); }
  std::vector<SegmentSample> Segments(Duration t) const override { return motion_->Segments(t + offset_); }

 private:
  std::unique_ptr<Motion> motion_;
  Duration offset_;
};

}  // namespace

Result<std::unique_ptr<Motion>> MakeMotion(const std::string& name, const Eigen::AlignedBox3d& volume,
                                           Duration time_offset) {
  if (time_offset != Duration::zero()) {
    auto motion = MakeMotion(name, volume);
    if (!motion) return motion.error();
    return std::unique_ptr<Motion>(new ShiftedMotion(std::move(*motion), time_offset));
  }
  if (name == "none") return std::unique_ptr<Motion>(new NoMotion());
  if (name == "ball") return std::unique_ptr<Motion>(new BallMotion(volume));
  try {
    if (name == "crawl") {
      // The stroking arms pass through the middle of the volume: pelvis behind its centre.
      body::FrontCrawlOptions options;
      options.pelvis_start_in_world = Eigen::Vector3d(volume.center().x() - 0.75, volume.center().y(), -0.18);
      return std::unique_ptr<Motion>(new HumanoidMotion(name, std::make_unique<body::FrontCrawlMotion>(options)));
    }
    if (name == "gait") {
      // Enters the volume at its -x end and walks through it along +x.
      body::GaitOptions options;
      options.start_on_floor = Eigen::Vector3d(volume.min().x() + 0.2, volume.center().y(), 0);
      return std::unique_ptr<Motion>(new HumanoidMotion(name, std::make_unique<body::GaitMotion>(options)));
    }
  } catch (const ErrorException& e) {
    return e.error().Context(fmt::format("motion '{}'", name));
  }
  return MakeError(ErrorCode::kInvalidArgument, "unknown motion '{}' (expected one of: {})", name,
                   fmt::join(MotionNames(), ", "));
}

std::vector<std::string> MotionNames() { return {"none", "ball", "crawl", "gait"}; }

World::World(SceneOptions scene, std::unique_ptr<Motion> motion, const Eigen::AlignedBox3d& volume)
    : scene_(scene), motion_(std::move(motion)), volume_(volume) {}

WorldState World::StateAt(Duration scene_time) const {
  WorldState s;
  s.scene_time = scene_time;
  const SceneKind kind = scene_.options().kind;
  if (kind == SceneKind::kPool || kind == SceneKind::kLab) {
    s.body = motion_->Pose(scene_time);
    s.foam = scene_.Foam(scene_time, Bounds(s.body));
  } else if (kind == SceneKind::kCalibration) {
    s.boards.push_back(scene_.Board(scene_time, volume_));
  } else {
    s.markers = Scene::ControlPoints(volume_);
  }
  return s;
}

std::string World::Key() const {
  const auto& lo = volume_.min();
  const auto& hi = volume_.max();
  return fmt::format("{} motion={} volume=[{:.6f},{:.6f},{:.6f}]-[{:.6f},{:.6f},{:.6f}]", scene_.options().Key(),
                     motion_->name(), lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z());
}

}  // namespace swimcap::sim
