#include "processing/hull/hull_test_scenes.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "capture/sim/raycast.h"
#include "capture/sim/rigs.h"
#include "capture/sim/world.h"

namespace swimcap::processing::hull::testing {

cv::Mat RenderSilhouette(const CameraModel& camera, const body::PosedPrimitives& solid) {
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
      const Eigen::Vector3d ray = camera.BackProject(Eigen::Vector2d(c, r));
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

body::PosedPrimitives SwimmerAt(Duration t) {
  const Rig rig = sim::Pool6Rig();
  auto motion = sim::MakeMotion("crawl", *rig.volume);
  if (!motion) throw std::runtime_error(motion.error().message);
  return (*motion)->Pose(t);
}

}  // namespace swimcap::processing::hull::testing
