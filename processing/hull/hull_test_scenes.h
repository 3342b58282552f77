// Test helpers of processing/hull: exact silhouettes of posed primitives (each pixel
// centre's back-projected ray tested against the primitives, capture/sim/raycast.h), and
// the scenes the tests carve.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include <opencv2/core.hpp>

#include "common/body/primitives.h"
#include "common/camera.h"
#include "common/time.h"

namespace swimcap::processing::hull::testing {

/// Pixel-centre rays of one camera (CameraModel::BackProject), each computed on first use:
/// rendering several solids with the same camera pays for each ray once.
class RayCache {
 public:
  explicit RayCache(const CameraModel& camera);
  const Eigen::Vector3d& Ray(int row, int col);

 private:
  const CameraModel* camera_;
  std::vector<Eigen::Vector3d> rays_;
  std::vector<std::uint8_t> done_;
};

/// 0/255 mask: 255 where the ray through the pixel centre hits any primitive.
cv::Mat RenderSilhouette(const CameraModel& camera, const body::PosedPrimitives& solid);
/// The same, reusing (and filling) `rays`, which must belong to `camera`.
cv::Mat RenderSilhouette(const CameraModel& camera, const body::PosedPrimitives& solid, RayCache& rays);
std::vector<cv::Mat> RenderSilhouettes(const std::vector<CameraModel>& cameras, const body::PosedPrimitives& solid);

/// Cheap approximate silhouettes (0/255): capsules and ellipsoids drawn as discs swept
/// along their longest axis, boxes as the convex hull of their projected corners. Not the
/// exact silhouette: for tests that compare two carvers on the same masks (a handful of
/// projections instead of a ray per pixel, so they stay fast under sanitizers).
cv::Mat SplatSilhouette(const CameraModel& camera, const body::PosedPrimitives& solid);
std::vector<cv::Mat> SplatSilhouettes(const std::vector<CameraModel>& cameras, const body::PosedPrimitives& solid);

/// The sim's front-crawl swimmer (capture/sim "crawl" motion over the pool6 volume) at
/// scene time t.
body::PosedPrimitives SwimmerAt(Duration t);

}  // namespace swimcap::processing::hull::testing
