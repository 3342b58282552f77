// CPU ray caster for the simulator: one virtual camera, one field (or progressive frame)
// at a time.
//
// Per field: every object's world bounds are projected to a screen rectangle (culling);
// inside it, each pixel's ray (the camera's BackProject, so lens distortion is exact) is
// tested against the object exactly (ray-capsule, ray-ellipsoid, ray-box). Pixels whose
// neighbours see a different object or material are edges: they are supersampled
// (edge_samples^2 rays) for anti-aliased edges and a fractional body coverage.
// Interlaced frames are made by rendering the two fields at their own instants into the
// same buffers (field rows: frame row 2r + offset, offset 1 for the bottom field).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/sim/scene.h"
#include "common/body/primitives.h"
#include "common/camera.h"

namespace swimcap::sim {

/// Everything posed at one instant of scene time.
struct WorldState {
  Duration scene_time{0};
  body::PosedPrimitives body;  ///< the solid whose silhouette is ground truth
  std::vector<BoardPose> boards;
  std::vector<ControlPoint> markers;
  std::vector<FoamPatch> foam;
};

struct RenderOptions {
  /// Supersampling per axis at edge pixels (4 -> 16 rays); 1 disables anti-aliasing.
  int edge_samples = 4;
  /// Screen-rectangle culling per object; off tests every object at every pixel (the
  /// benchmark's baseline, never needed otherwise).
  bool cull = true;
};

struct RenderStats {
  std::uint64_t pixels = 0;          ///< pixels shaded
  std::uint64_t ray_tests = 0;       ///< primary ray/object tests (after culling)
  std::uint64_t edge_pixels = 0;     ///< pixels supersampled
};

/// Output of rendering. colour: linear RGB in [0, 1] (CV_32FC3, RGB order); coverage:
/// fraction of the pixel covered by the body, 0..255 (CV_8UC1). Both full-frame size;
/// rendering a field writes only that field's rows.
struct RenderTarget {
  cv::Mat colour;
  cv::Mat coverage;
  RenderStats stats;
  void Allocate(int width, int height);
};

class Renderer {
 public:
  Renderer(const CameraModel& camera, RenderOptions options = {});
  const CameraModel& camera() const { return camera_; }

  /// Renders the rows of `field` (every row for Field::kFrame) into `target`, which is
  /// (re)allocated to the camera's size if needed.
  void Render(const Scene& scene, const WorldState& state, Field field, RenderTarget* target) const;

  /// Unit ray through a (sub)pixel, from the precomputed table (bilinear between pixel
  /// centres; the table holds camera.BackProject at every centre). Zero if invalid.
  Eigen::Vector3d Ray(double x, double y) const;

 private:
  CameraModel camera_;
  RenderOptions options_;
  Eigen::Vector3d centre_;
  int width_ = 0, height_ = 0;
  std::vector<Eigen::Vector3f> rays_;  // (width+2) x (height+2), pixel -1 .. width
};

/// Binary silhouette (coverage >= 50 %) as 0/255, the ground-truth mask.
cv::Mat SilhouetteFromCoverage(const cv::Mat& coverage);

}  // namespace swimcap::sim
