#include "capture/sim/frame_renderer.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace swimcap::sim {

using capture::FieldOrder;
using capture::PixelFormat;

cv::Mat ToRgb8(const cv::Mat& colour, double noise_sigma, std::uint64_t seed) {
  cv::Mat scaled = colour * 255.0;
  if (noise_sigma > 0) {
    cv::Mat noise(colour.size(), CV_32FC3);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(noise_sigma));
    scaled += noise;
  }
  cv::Mat out;
  scaled.convertTo(out, CV_8UC3);  // rounds and saturates
  return out;
}

std::vector<std::uint8_t> Rgb8ToYuv420p(const cv::Mat& rgb) {
  const int w = rgb.cols, h = rgb.rows;
  std::vector<std::uint8_t> out(static_cast<std::size_t>(w) * h + 2 * static_cast<std::size_t>((w + 1) / 2) * ((h + 1) / 2));
  std::uint8_t* y_plane = out.data();
  std::uint8_t* u_plane = y_plane + static_cast<std::size_t>(w) * h;
  std::uint8_t* v_plane = u_plane + static_cast<std::size_t>((w + 1) / 2) * ((h + 1) / 2);
  auto clamp8 = [](double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0l, 255l)); };
  for (int y = 0; y < h; ++y) {
    const auto* row = rgb.ptr<cv::Vec3b>(y);
    for (int x = 0; x < w; ++x) {
      const double r = row[x][0], g = row[x][1], b = row[x][2];
      y_plane[static_cast<std::size_t>(y) * w + x] = clamp8(16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0);
    }
  }
  const int cw = (w + 1) / 2;
  for (int cy = 0; cy < (h + 1) / 2; ++cy) {
    for (int cx = 0; cx < cw; ++cx) {
      double r = 0, g = 0, b = 0;
      int n = 0;
      for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
          const int x = 2 * cx + dx, y = 2 * cy + dy;
          if (x >= w || y >= h) continue;
          const cv::Vec3b& p = rgb.at<cv::Vec3b>(y, x);
          r += p[0], g += p[1], b += p[2];
          ++n;
        }
      }
      r /= n, g /= n, b /= n;
      u_plane[static_cast<std::size_t>(cy) * cw + cx] = clamp8(128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0);
      v_plane[static_cast<std::size_t>(cy) * cw + cx] = clamp8(128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255.0);
    }
  }
  return out;
}

std::vector<std::uint8_t> Rgb8ToMono8(const cv::Mat& rgb) {
  cv::Mat grey;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  return std::vector<std::uint8_t>(grey.datastart, grey.dataend);
}

FrameRenderer::FrameRenderer(const World* world, const CameraModel& camera, const FrameRenderOptions& options)
    : world_(world), renderer_(camera, options.render), options_(options) {}

Result<std::unique_ptr<FrameRenderer>> FrameRenderer::Create(const World* world, const CameraModel& camera,
                                                             const FrameRenderOptions& options) {
  switch (options.pixel_format) {
    case PixelFormat::kMono8:
    case PixelFormat::kRgb24:
    case PixelFormat::kBgr24:
    case PixelFormat::kYuv420p:
    case PixelFormat::kDv:
      break;
    default:
      return MakeError(ErrorCode::kUnsupported, "sim camera '{}': cannot produce pixel format {}", camera.name,
                       capture::PixelFormatName(options.pixel_format));
  }
  if (camera.intrinsics.width <= 0 || camera.intrinsics.height <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "sim camera '{}': image size {}x{}", camera.name,
                     camera.intrinsics.width, camera.intrinsics.height);
  }
  std::unique_ptr<FrameRenderer> out(new FrameRenderer(world, camera, options));
  if (options.pixel_format == PixelFormat::kDv) {
    if (camera.intrinsics.width != DvEncoder::kWidth || camera.intrinsics.height != DvEncoder::kHeight) {
      return MakeError(ErrorCode::kUnsupported, "sim camera '{}': DV needs 720x576 (PAL), the rig says {}x{}",
                       camera.name, camera.intrinsics.width, camera.intrinsics.height);
    }
    if (options.field_order != FieldOrder::kBottomFirst) {
      return MakeError(ErrorCode::kUnsupported, "sim camera '{}': PAL DV is bottom field first", camera.name);
    }
    SWIMCAP_ASSIGN_OR_RETURN(out->dv_, DvEncoder::Create());
  }
  return out;
}

bool FrameRenderer::interlaced() const {
  return options_.field_order == FieldOrder::kBottomFirst || options_.field_order == FieldOrder::kTopFirst;
}

std::size_t FrameRenderer::PayloadBytes() const {
  const std::size_t w = static_cast<std::size_t>(renderer_.camera().intrinsics.width);
  const std::size_t h = static_cast<std::size_t>(renderer_.camera().intrinsics.height);
  switch (options_.pixel_format) {
    case PixelFormat::kMono8: return w * h;
    case PixelFormat::kRgb24:
    case PixelFormat::kBgr24: return 3 * w * h;
    case PixelFormat::kYuv420p: return w * h + 2 * ((w + 1) / 2) * ((h + 1) / 2);
    case PixelFormat::kDv: return DvEncoder::kPalFrameBytes;
    default: return 0;
  }
}

Result<RenderedFrame> FrameRenderer::Render(std::int64_t index, Duration first_field, Duration field_interval) {
  RenderedFrame out;
  out.first_field_time = first_field;
  RenderStats total;
  auto accumulate = [&] {
    total.pixels += target_.stats.pixels;
    total.ray_tests += target_.stats.ray_tests;
    total.edge_pixels += target_.stats.edge_pixels;
  };
  if (interlaced()) {
    const Field first = options_.field_order == FieldOrder::kBottomFirst ? Field::kBottom : Field::kTop;
    const Field second = first == Field::kBottom ? Field::kTop : Field::kBottom;
    out.second_field_time = first_field + field_interval;
    renderer_.Render(world_->scene(), world_->StateAt(first_field), first, &target_);
    accumulate();
    renderer_.Render(world_->scene(), world_->StateAt(out.second_field_time), second, &target_);
    accumulate();
  } else {
    out.second_field_time = first_field;
    renderer_.Render(world_->scene(), world_->StateAt(first_field), Field::kFrame, &target_);
    accumulate();
  }
  out.stats = total;
  const std::uint64_t noise_seed = options_.seed * 0x9e3779b97f4a7c15ull + static_cast<std::uint64_t>(index) + 1;
  out.rgb = ToRgb8(target_.colour, options_.noise_sigma, noise_seed);
  if (world_->scene().options().infrared && !world_->scene().underwater()) {
    cv::Mat grey;
    cv::cvtColor(out.rgb, grey, cv::COLOR_RGB2GRAY);
    cv::cvtColor(grey, out.rgb, cv::COLOR_GRAY2RGB);
  }
  out.silhouette = SilhouetteFromCoverage(target_.coverage);
  switch (options_.pixel_format) {
    case PixelFormat::kMono8: out.payload = Rgb8ToMono8(out.rgb); break;
    case PixelFormat::kRgb24: out.payload.assign(out.rgb.datastart, out.rgb.dataend); break;
    case PixelFormat::kBgr24: {
      cv::Mat bgr;
      cv::cvtColor(out.rgb, bgr, cv::COLOR_RGB2BGR);
      out.payload.assign(bgr.datastart, bgr.dataend);
      break;
    }
    case PixelFormat::kYuv420p: out.payload = Rgb8ToYuv420p(out.rgb); break;
    case PixelFormat::kDv: {
      SWIMCAP_ASSIGN_OR_RETURN(out.payload, dv_->Encode(Rgb8ToYuv420p(out.rgb)));
      break;
    }
    default: return MakeError(ErrorCode::kInternal, "sim: unexpected pixel format");
  }
  return out;
}

}  // namespace swimcap::sim
