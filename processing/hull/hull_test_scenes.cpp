#include "processing/hull/hull_test_scenes.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "capture/sim/raycast.h"
#include "capture/sim/rigs.h"
#include "capture/sim/world.h"

namespace swimcap::processing::hull::testing {

RayCache::RayCache(const CameraModel& camera)
    : camera_(&camera),
      rays_(static_cast<std::size_t>(camera.intrinsics.width) * camera.intrinsics.height),
      done_(rays_.size(), 0) {}

const Eigen::Vector3d& RayCache::Ray(int row, int col) {
  const std::size_t i = static_cast<std::size_t>(row) * camera_->intrinsics.width + col;
  if (!done_[i]) {
    rays_[i] = camera_->BackProject(Eigen::Vector2d(col, row));
    done_[i] = 1;
  }
  return rays_[i];
}

cv::Mat RenderSilhouette(const CameraModel& camera, const body::PosedPrimitives& solid) {
  RayCache rays(camera);
  return RenderSilhouette(camera, solid, rays);
}

cv::Mat RenderSilhouette(const CameraModel& camera, const body::PosedPrimitives& solid, RayCache& rays) {
  const int w = camera.intrinsics.width, h = camera.intrinsics.height;
  cv::Mat mask(h, w, CV_8UC1, cv::Scalar(0));
  const Eigen::AlignedBox3d bounds = sim::Bounds(solid);
  if (bounds.isEmpty()) return mask;
  // Screen rectangle of the bounds (padded: distortion bends the box's edges).
  double x0 = w, y0 = h, x1 = -1, y1 = -1;
  for (int corner = 0; corner < 8; ++corner) {
    const auto p = camera.Project(bounds.corner(static_cast<Eigen::AlignedBox3d::CornerType>(corner)));
    if (!p) {  // part of the box behind the camera: test every pixel
      x0 = 0, y0 = 0, x1 = w - 1, y1 = h - 1;
      break;
    }
    x0 = std::min(x0, p->x()), x1 = std::max(x1, p->x()), y0 = std::min(y0, p->y()), y1 = std::max(y1, p->y());
  }
  const int c0 = std::max(0, static_cast<int>(x0) - 12), c1 = std::min(w - 1, static_cast<int>(x1) + 12);
  const int r0 = std::max(0, static_cast<int>(y0) - 12), r1 = std::min(h - 1, static_cast<int>(y1) + 12);
  const Eigen::Vector3d centre = camera.CentreInWorld();
  for (int r = r0; r <= r1; ++r)
    for (int c = c0; c <= c1; ++c) {
      const Eigen::Vector3d& ray = rays.Ray(r, c);
      if (!ray.allFinite()) continue;
      if (sim::AnyHit(solid, centre, ray, 1e9)) mask.at<std::uint8_t>(r, c) = 255;
    }
  return mask;
}

std::vector<cv::Mat> RenderSilhouettes(const std::vector<CameraModel>& cameras, const body::PosedPrimitives& solid) {
  std::vector<cv::Mat> out;
  for (const CameraModel& camera : cameras) out.push_back(RenderSilhouette(camera, solid));
  return out;
}

namespace {

// Disc of world radius `radius` around `centre`, as the camera sees it (radius scaled by
// fx / depth); nothing when the centre is behind the camera.
void DrawBall(const CameraModel& camera, const Eigen::Vector3d& centre, double radius, cv::Mat& mask) {
  const auto p = camera.Project(centre);
  const double depth = (camera.cam_from_world * centre).z();
  if (!p || depth <= 0) return;
  const int r = std::max(1, static_cast<int>(std::lround(radius * camera.intrinsics.fx / depth)));
  cv::circle(mask, cv::Point(static_cast<int>(std::lround(p->x())), static_cast<int>(std::lround(p->y()))), r,
             cv::Scalar(255), cv::FILLED);
}

// Balls swept from a to b with radius r0 at a and r1 at b, spaced a quarter radius apart.
void DrawSweep(const CameraModel& camera, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r0, double r1,
               cv::Mat& mask) {
  const double spacing = 0.25 * std::max(0.005, std::min(r0, r1));
  const int steps = std::max(1, static_cast<int>(std::ceil((b - a).norm() / spacing)));
  for (int s = 0; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    DrawBall(camera, a + t * (b - a), r0 + t * (r1 - r0), mask);
  }
}

}  // namespace

cv::Mat SplatSilhouette(const CameraModel& camera, const body::PosedPrimitives& solid) {
  cv::Mat mask(camera.intrinsics.height, camera.intrinsics.width, CV_8UC1, cv::Scalar(0));
  for (const body::Capsule& c : solid.capsules) DrawSweep(camera, c.a_in_world, c.b_in_world, c.radius, c.radius, mask);
  for (const body::Ellipsoid& e : solid.ellipsoids) {
    int longest = 0;
    e.radii.maxCoeff(&longest);
    const Eigen::Vector3d axis = e.world_from_ellipsoid.col(longest) * e.radii[longest];
    double cross = 0;  // mean of the other two semi-axes
    for (int a = 0; a < 3; ++a)
      if (a != longest) cross += 0.5 * e.radii[a];
    // Two cones from the centre (full cross-section) to the tips (a quarter of it).
    DrawSweep(camera, e.centre_in_world, e.centre_in_world + 0.9 * axis, cross, 0.25 * cross, mask);
    DrawSweep(camera, e.centre_in_world, e.centre_in_world - 0.9 * axis, cross, 0.25 * cross, mask);
  }
  for (const body::Box& b : solid.boxes) {
    std::vector<cv::Point> corners;
    for (int n = 0; n < 8; ++n) {
      const Eigen::Vector3d local(n & 1 ? 1 : -1, n & 2 ? 1 : -1, n & 4 ? 1 : -1);
      const auto p = camera.Project(b.centre_in_world + b.world_from_box * local.cwiseProduct(b.half_extents));
      if (p) corners.emplace_back(static_cast<int>(std::lround(p->x())), static_cast<int>(std::lround(p->y())));
    }
    if (corners.size() < 3) continue;
    std::vector<cv::Point> hull;
    cv::convexHull(corners, hull);
    cv::fillConvexPoly(mask, hull, cv::Scalar(255));
  }
  return mask;
}

std::vector<cv::Mat> SplatSilhouettes(const std::vector<CameraModel>& cameras, const body::PosedPrimitives& solid) {
  std::vector<cv::Mat> out;
  for (const CameraModel& camera : cameras) out.push_back(SplatSilhouette(camera, solid));
  return out;
}

body::PosedPrimitives SwimmerAt(Duration t) {
  const Rig rig = sim::Pool6Rig();
  auto motion = sim::MakeMotion("crawl", *rig.volume);
  if (!motion) throw std::runtime_error(motion.error().message);
  return (*motion)->Pose(t);
}

}  // namespace swimcap::processing::hull::testing
