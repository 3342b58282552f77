// Test helpers of processing/hull: exact silhouettes of posed primitives (each pixel
// centre's back-projected ray tested against the primitives, capture/sim/raycast.h), and
// the scenes the tests carve.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "common/body/primitives.h"
#include "common/camera.h"
#include "common/time.h"

namespace swimcap::processing::hull::testing {

/// 0/255 mask: 255 where the ray through the pixel centre hits any primitive.
cv::Mat RenderSilhouette(const CameraModel& camera, const body::PosedPrimitives& solid);
std::vector<cv::Mat> RenderSilhouettes(const std::vector<CameraModel>& cameras, const body::PosedPrimitives& solid);

/// The sim's front-crawl swimmer (capture/sim "crawl" motion over the pool6 volume) at
/// scene time t.
body::PosedPrimitives SwimmerAt(Duration t);

}  // namespace swimcap::processing::hull::testing
