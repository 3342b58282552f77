#include "capture/sim/renderer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "capture/sim/raycast.h"

namespace swimcap::sim {

namespace {

enum class ObjectKind : std::uint8_t { kCapsule, kEllipsoid, kBox, kBoard, kMarker };

struct Object {
  ObjectKind kind;
  int index;       // into the WorldState vector of its kind
  bool body;       // part of the ground-truth silhouette
  int segment;
  int x0, y0, x1, y1;  // inclusive screen rectangle
};

struct Sample {
  Colour colour;
  bool body = false;
  int key = -1;  // object * 4 + material; -1 background
};

const Colour kMarkerAlbedo(1.0f, 0.85f, 0.1f);

// Screen rectangle of a world box: project its corners, edge midpoints and face centres
// (27 points of the 3x3x3 grid, so a moderately distorted lens cannot bulge past it), pad by
// two pixels. Anything reaching behind the camera gets the whole image.
bool ScreenRect(const CameraModel& camera, const Eigen::AlignedBox3d& box, int* x0, int* y0, int* x1,
                int* y1) {
  const int w = camera.intrinsics.width, h = camera.intrinsics.height;
  double min_x = std::numeric_limits<double>::infinity(), min_y = min_x;
  double max_x = -min_x, max_y = -min_x;
  bool whole = false;
  for (int i = 0; i < 27 && !whole; ++i) {
    const Eigen::Vector3d f((i % 3) * 0.5, ((i / 3) % 3) * 0.5, (i / 9) * 0.5);
    const Eigen::Vector3d p = box.min() + f.cwiseProduct(box.sizes());
    const Eigen::Vector3d in_cam = camera.cam_from_world * p;
    if (in_cam.z() < 1e-3) {
      whole = true;
      break;
    }
    const auto pixel = camera.Project(p);
    if (!pixel || !pixel->allFinite()) {
      whole = true;
      break;
    }
    min_x = std::min(min_x, pixel->x());
    max_x = std::max(max_x, pixel->x());
    min_y = std::min(min_y, pixel->y());
    max_y = std::max(max_y, pixel->y());
  }
  if (whole) {
    *x0 = 0, *y0 = 0, *x1 = w - 1, *y1 = h - 1;
    return true;
  }
  const double pad = 2.0 + 0.02 * std::max(max_x - min_x, max_y - min_y);
  *x0 = std::max(0, static_cast<int>(std::floor(min_x - pad)));
  *y0 = std::max(0, static_cast<int>(std::floor(min_y - pad)));
  *x1 = std::min(w - 1, static_cast<int>(std::ceil(max_x + pad)));
  *y1 = std::min(h - 1, static_cast<int>(std::ceil(max_y + pad)));
  return *x0 <= *x1 && *y0 <= *y1;
}

body::Box BoardBox(const Scene& scene, const BoardPose& pose) {
  body::Box box;
  box.centre_in_world = pose.centre_in_world;
  box.world_from_box = pose.world_from_board;
  const Eigen::Vector2d half = scene.BoardHalfSize();
  box.half_extents = Eigen::Vector3d(half.x(), half.y(), 0.003);
  return box;
}

class FieldTracer {
 public:
  FieldTracer(const Scene& scene, const WorldState& state, const Eigen::Vector3d& origin)
      : scene_(scene), state_(state), origin_(origin) {
    for (const auto& b : state.boards) boards_.push_back(BoardBox(scene, b));
    casters_.primitives = &state.body;
    casters_.bounds = Bounds(state.body);
  }

  std::vector<body::Box>& boards() { return boards_; }

  std::optional<RayHit> Hit(const Object& o, const Eigen::Vector3d& d) const {
    switch (o.kind) {
      case ObjectKind::kCapsule: return IntersectCapsule(origin_, d, state_.body.capsules[o.index]);
      case ObjectKind::kEllipsoid: return IntersectEllipsoid(origin_, d, state_.body.ellipsoids[o.index]);
      case ObjectKind::kBox: return IntersectBox(origin_, d, state_.body.boxes[o.index]);
      case ObjectKind::kBoard: return IntersectBox(origin_, d, boards_[o.index]);
      case ObjectKind::kMarker:
        return IntersectSphere(origin_, d, state_.markers[o.index].point_in_world, Scene::kMarkerRadius);
    }
    return std::nullopt;
  }

  // Shades the nearest of `candidates` along d (or the background), then foam in front.
  Sample Trace(const Eigen::Vector3d& d, const std::vector<const Object*>& candidates,
               const Object* known, const Object* objects_base) const {
    const Object* best = nullptr;
    RayHit best_hit;
    best_hit.distance = std::numeric_limits<double>::infinity();
    if (known != nullptr) {
      if (auto hit = Hit(*known, d)) {
        best = known;
        best_hit = *hit;
      }
    } else {
      for (const Object* o : candidates) {
        if (auto hit = Hit(*o, d); hit && hit->distance < best_hit.distance) {
          best = o;
          best_hit = *hit;
        }
      }
    }
    Sample s;
    if (best == nullptr) {
      s.colour = scene_.Background(origin_, d, state_.scene_time, casters_);
    } else {
      const Eigen::Vector3d p = origin_ + best_hit.distance * d;
      int material = 0;
      Colour c;
      if (best->kind == ObjectKind::kBoard) {
        const body::Box& box = boards_[best->index];
        const Eigen::Vector3d local = box.world_from_box.transpose() * (p - box.centre_in_world);
        // The board's edge faces are plain white like its margin.
        c = scene_.ShadeProp(p, best_hit.normal, scene_.BoardAlbedo(local.head<2>(), &material),
                             state_.scene_time);
      } else if (best->kind == ObjectKind::kMarker) {
        c = scene_.ShadeProp(p, best_hit.normal, kMarkerAlbedo, state_.scene_time);
      } else {
        c = scene_.ShadeBody(p, best_hit.normal, best->segment, state_.scene_time);
      }
      s.colour = scene_.ThroughMedium(c, best_hit.distance);
      s.body = best->body;
      s.key = static_cast<int>(best - objects_base) * 4 + material;
    }
    // Translucent foam in front of whatever was hit.
    for (const FoamPatch& f : state_.foam) {
      const Eigen::Vector3d oc = f.centre_in_world - origin_;
      const double along = oc.dot(d);
      if (along <= 0 || along > best_hit.distance) continue;
      const double miss2 = oc.squaredNorm() - along * along;
      const double r2 = f.radius * f.radius;
      if (miss2 >= r2) continue;
      const Eigen::Vector3d q = origin_ + along * d;
      // Bubbly texture: a cheap 3D interference pattern so foam is not a flat disc.
      const double bubbles = 0.65 + 0.35 * std::sin(90 * q.x()) * std::sin(90 * q.y() + 1.3) *
                                        std::sin(90 * q.z() + 0.7);
      const double edge = 1 - miss2 / r2;
      const float alpha = static_cast<float>(std::clamp(f.opacity * edge * edge * bubbles, 0.0, 1.0));
      s.colour = s.colour * (1 - alpha) + scene_.ThroughMedium(Colour::Constant(0.95f), along) * alpha;
    }
    return s;
  }

 private:
  const Scene& scene_;
  const WorldState& state_;
  Eigen::Vector3d origin_;
  std::vector<body::Box> boards_;
  ShadowCasters casters_;
};

}  // namespace

void RenderTarget::Allocate(int width, int height) {
  if (colour.cols != width || colour.rows != height || colour.type() != CV_32FC3) {
    colour = cv::Mat(height, width, CV_32FC3, cv::Scalar::all(0));
  }
  if (coverage.cols != width || coverage.rows != height || coverage.type() != CV_8UC1) {
    coverage = cv::Mat(height, width, CV_8UC1, cv::Scalar::all(0));
  }
}

Renderer::Renderer(const CameraModel& camera, RenderOptions options)
    : camera_(camera), options_(options), centre_(camera.CentreInWorld()),
      width_(camera.intrinsics.width), height_(camera.intrinsics.height) {
  options_.edge_samples = std::clamp(options_.edge_samples, 1, 16);
  const int tw = width_ + 2;
  rays_.resize(static_cast<std::size_t>(tw) * static_cast<std::size_t>(height_ + 2));
  for (int y = -1; y <= height_; ++y) {
    for (int x = -1; x <= width_; ++x) {
      const Eigen::Vector3d d = camera_.BackProject(Eigen::Vector2d(x, y));
      rays_[static_cast<std::size_t>(y + 1) * tw + (x + 1)] =
          d.allFinite() ? Eigen::Vector3f(d.cast<float>()) : Eigen::Vector3f::Zero();
    }
  }
}

Eigen::Vector3d Renderer::Ray(double x, double y) const {
  const int tw = width_ + 2;
  const double fx = std::clamp(x + 1, 0.0, static_cast<double>(width_ + 1) - 1e-9);
  const double fy = std::clamp(y + 1, 0.0, static_cast<double>(height_ + 1) - 1e-9);
  const int ix = std::min(static_cast<int>(fx), width_);
  const int iy = std::min(static_cast<int>(fy), height_);
  const float ax = static_cast<float>(fx - ix), ay = static_cast<float>(fy - iy);
  const auto at = [&](int cx, int cy) -> const Eigen::Vector3f& {
    return rays_[static_cast<std::size_t>(cy) * tw + cx];
  };
  const Eigen::Vector3f& r00 = at(ix, iy);
  const Eigen::Vector3f& r10 = at(ix + 1, iy);
  const Eigen::Vector3f& r01 = at(ix, iy + 1);
  const Eigen::Vector3f& r11 = at(ix + 1, iy + 1);
  if (r00.isZero() || r10.isZero() || r01.isZero() || r11.isZero()) return Eigen::Vector3d::Zero();
  const Eigen::Vector3f r = (r00 * (1 - ax) + r10 * ax) * (1 - ay) + (r01 * (1 - ax) + r11 * ax) * ay;
  return r.cast<double>().normalized();
}

void Renderer::Render(const Scene& scene, const WorldState& state, Field field,
                      RenderTarget* target) const {
  target->Allocate(width_, height_);
  const int first_row = field == Field::kBottom ? 1 : 0;
  const int row_step = field == Field::kFrame ? 1 : 2;
  FieldTracer tracer(scene, state, centre_);

  // Objects with their screen rectangles (culling).
  std::vector<Object> objects;
  auto add = [&](ObjectKind kind, int index, bool is_body, int segment, const Eigen::AlignedBox3d& box) {
    Object o{kind, index, is_body, segment, 0, 0, 0, 0};
    if (!options_.cull) {
      o.x1 = width_ - 1, o.y1 = height_ - 1;
      objects.push_back(o);
    } else if (ScreenRect(camera_, box, &o.x0, &o.y0, &o.x1, &o.y1)) {
      objects.push_back(o);
    }
  };
  for (std::size_t i = 0; i < state.body.capsules.size(); ++i) {
    add(ObjectKind::kCapsule, static_cast<int>(i), true, state.body.capsules[i].segment,
        Bounds(state.body.capsules[i]));
  }
  for (std::size_t i = 0; i < state.body.ellipsoids.size(); ++i) {
    add(ObjectKind::kEllipsoid, static_cast<int>(i), true, state.body.ellipsoids[i].segment,
        Bounds(state.body.ellipsoids[i]));
  }
  for (std::size_t i = 0; i < state.body.boxes.size(); ++i) {
    add(ObjectKind::kBox, static_cast<int>(i), true, state.body.boxes[i].segment,
        Bounds(state.body.boxes[i]));
  }
  for (std::size_t i = 0; i < tracer.boards().size(); ++i) {
    add(ObjectKind::kBoard, static_cast<int>(i), false, -1, Bounds(tracer.boards()[i]));
  }
  for (std::size_t i = 0; i < state.markers.size(); ++i) {
    const Eigen::Vector3d r = Eigen::Vector3d::Constant(Scene::kMarkerRadius);
    add(ObjectKind::kMarker, static_cast<int>(i), false, -1,
        Eigen::AlignedBox3d(state.markers[i].point_in_world - r, state.markers[i].point_in_world + r));
  }

  // Primary pass: nearest object per pixel centre, inside each object's rectangle only.
  const std::size_t n = static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  std::vector<float> depth(n, std::numeric_limits<float>::infinity());
  std::vector<std::int32_t> nearest(n, -1);
  RenderStats stats;
  for (std::size_t oi = 0; oi < objects.size(); ++oi) {
    const Object& o = objects[oi];
    int y = o.y0 + ((o.y0 - first_row) % row_step + row_step) % row_step;
    for (; y <= o.y1; y += row_step) {
      for (int x = o.x0; x <= o.x1; ++x) {
        const std::size_t idx = static_cast<std::size_t>(y) * width_ + x;
        const Eigen::Vector3f& rf = rays_[static_cast<std::size_t>(y + 1) * (width_ + 2) + (x + 1)];
        if (rf.isZero()) continue;
        ++stats.ray_tests;
        if (auto hit = tracer.Hit(o, rf.cast<double>()); hit && hit->distance < depth[idx]) {
          depth[idx] = static_cast<float>(hit->distance);
          nearest[idx] = static_cast<std::int32_t>(oi);
        }
      }
    }
  }

  // Shading pass at pixel centres; remembers each pixel's object+material key.
  std::vector<std::int32_t> keys(n, -1);
  const std::vector<const Object*> none;
  for (int y = first_row; y < height_; y += row_step) {
    auto* colour_row = target->colour.ptr<cv::Vec3f>(y);
    auto* coverage_row = target->coverage.ptr<std::uint8_t>(y);
    for (int x = 0; x < width_; ++x) {
      const std::size_t idx = static_cast<std::size_t>(y) * width_ + x;
      const Eigen::Vector3f& rf = rays_[static_cast<std::size_t>(y + 1) * (width_ + 2) + (x + 1)];
      if (rf.isZero()) {  // outside the lens' invertible field: black, like a vignette
        colour_row[x] = cv::Vec3f(0, 0, 0);
        coverage_row[x] = 0;
        keys[idx] = -2;
        continue;
      }
      const Object* known = nearest[idx] >= 0 ? &objects[static_cast<std::size_t>(nearest[idx])] : nullptr;
      const Sample s = tracer.Trace(rf.cast<double>(), none, known, objects.data());
      colour_row[x] = cv::Vec3f(s.colour.x(), s.colour.y(), s.colour.z());
      coverage_row[x] = s.body ? 255 : 0;
      keys[idx] = s.key;
      ++stats.pixels;
    }
  }

  // Edge pass: supersample pixels whose field neighbours see another object or material.
  const int ns = options_.edge_samples;
  if (ns > 1) {
    std::vector<const Object*> candidates;
    std::vector<std::pair<int, int>> edges;
    for (int y = first_row; y < height_; y += row_step) {
      for (int x = 0; x < width_; ++x) {
        const std::int32_t k = keys[static_cast<std::size_t>(y) * width_ + x];
        if (k == -2) continue;
        bool edge = false;
        const std::array<std::pair<int, int>, 4> nbrs{{{x - 1, y}, {x + 1, y}, {x, y - row_step}, {x, y + row_step}}};
        for (const auto& [nx, ny] : nbrs) {
          if (nx < 0 || ny < 0 || nx >= width_ || ny >= height_) continue;
          if (keys[static_cast<std::size_t>(ny) * width_ + nx] != k) edge = true;
        }
        if (edge) edges.emplace_back(x, y);
      }
    }
    for (const auto& [x, y] : edges) {
      candidates.clear();
      for (const Object& o : objects) {
        if (x >= o.x0 - 1 && x <= o.x1 + 1 && y >= o.y0 - 1 && y <= o.y1 + 1) candidates.push_back(&o);
      }
      Colour sum = Colour::Zero();
      int covered = 0;
      for (int sy = 0; sy < ns; ++sy) {
        for (int sx = 0; sx < ns; ++sx) {
          const double px = x + (sx + 0.5) / ns - 0.5;
          const double py = y + (sy + 0.5) / ns - 0.5;
          const Eigen::Vector3d d = Ray(px, py);
          if (d.isZero()) continue;
          const Sample s = tracer.Trace(d, candidates, nullptr, objects.data());
          sum += s.colour;
          covered += s.body ? 1 : 0;
        }
      }
      const float inv = 1.0f / static_cast<float>(ns * ns);
      target->colour.at<cv::Vec3f>(y, x) = cv::Vec3f(sum.x() * inv, sum.y() * inv, sum.z() * inv);
      target->coverage.at<std::uint8_t>(y, x) =
          static_cast<std::uint8_t>(std::lround(255.0 * covered / (ns * ns)));
    }
    stats.edge_pixels = edges.size();
  }
  target->stats = stats;
}

cv::Mat SilhouetteFromCoverage(const cv::Mat& coverage) {
  cv::Mat out;
  cv::threshold(coverage, out, 127, 255, cv::THRESH_BINARY);
  return out;
}

}  // namespace swimcap::sim
