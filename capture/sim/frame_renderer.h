// One virtual camera's frames: renders a frame's field(s) at their own instants and
// converts to the output pixel format (yuv420p, rgb24, mono8, or PAL DV via libavcodec).
//
// Interlaced formats render the first field (bottom for FieldOrder::kBottomFirst) at the
// frame's capture instant and the second field half a frame period later, into the rows
// of one frame. Progressive formats render every row at the capture instant.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/camera.h"
#include "capture/sim/dv_encoder.h"
#include "capture/sim/renderer.h"
#include "capture/sim/world.h"

namespace swimcap::sim {

struct FrameRenderOptions {
  capture::PixelFormat pixel_format = capture::PixelFormat::kYuv420p;
  capture::FieldOrder field_order = capture::FieldOrder::kBottomFirst;
  /// Sensor noise, standard deviation in 8-bit levels (deterministic per frame and seed).
  double noise_sigma = 1.0;
  std::uint64_t seed = 1;
  RenderOptions render;
};

struct RenderedFrame {
  std::vector<std::uint8_t> payload;  ///< exactly as the pixel format says
  cv::Mat rgb;                        ///< the 8-bit RGB picture the payload was made from
  cv::Mat silhouette;                 ///< 0/255 body mask, each field's rows at its instant
  Duration first_field_time{0};       ///< scene time of the first field (or the frame)
  Duration second_field_time{0};      ///< scene time of the second field (= first if progressive)
  RenderStats stats;
};

class FrameRenderer {
 public:
  /// Fails for formats the sim cannot make (MJPEG, packed 4:2:2) or DV at a non-PAL size.
  static Result<std::unique_ptr<FrameRenderer>> Create(const World* world, const CameraModel& camera,
                                                       const FrameRenderOptions& options);

  /// Renders frame `index` whose first field is at scene time `first_field`; the second
  /// field follows `field_interval` later (half the frame period for interlaced video).
  Result<RenderedFrame> Render(std::int64_t index, Duration first_field, Duration field_interval);

  std::size_t PayloadBytes() const;
  const CameraModel& camera() const { return renderer_.camera(); }
  bool interlaced() const;

 private:
  FrameRenderer(const World* world, const CameraModel& camera, const FrameRenderOptions& options);
  const World* world_;
  Renderer renderer_;
  FrameRenderOptions options_;
  std::unique_ptr<DvEncoder> dv_;
  RenderTarget target_;
};

/// Linear float RGB -> 8-bit RGB with Gaussian noise (sigma in levels), seeded.
cv::Mat ToRgb8(const cv::Mat& colour, double noise_sigma, std::uint64_t seed);
/// 8-bit RGB -> planar yuv420p, BT.601 limited range (what DV and FFV1 expect).
std::vector<std::uint8_t> Rgb8ToYuv420p(const cv::Mat& rgb);
/// 8-bit RGB -> 8-bit luma (BT.601, full range).
std::vector<std::uint8_t> Rgb8ToMono8(const cv::Mat& rgb);

}  // namespace swimcap::sim
