#include "capture/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "capture/sim/raycast.h"

namespace swimcap::sim {

namespace {

// Pool geometry (metres, world frame of scene.h).
constexpr double kPoolBottomZ = -2.4;
constexpr double kPoolSideY = 2.5;   // lane ropes / side walls
constexpr double kPoolEndX = 12.5;   // half of a 25 m pool
constexpr double kTileSize = 0.244;  // classic 244 mm pool tiles
constexpr double kLaneLineHalfWidth = 0.125;
// Critical angle of water -> air: sin = 1/1.333, cos = 0.661 (Snell's window edge).
constexpr double kSnellWindowCos = 0.661;
// Lab geometry.
constexpr double kLabWallX = 5.0;
constexpr double kLabWallY = 4.0;
constexpr double kLabCeilingZ = 3.2;
constexpr double kPi = 3.14159265358979323846;

const Colour kWaterColour(0.04f, 0.20f, 0.28f);

std::uint64_t SplitMix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

/// Uniform in [0, 1) from a hash of the arguments.
double Unit(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0, std::uint64_t c = 0) {
  const std::uint64_t h = SplitMix(SplitMix(SplitMix(seed ^ a) ^ b) ^ c);
  return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);
}

double Seconds(Duration t) { return ToSeconds(t); }

// Textures (ripples, caustics) need sin() several times per pixel; a 4096-entry table
// with linear interpolation is accurate to 3e-7 and several times faster than libm.
class SineTable {
 public:
  SineTable() {
    for (int i = 0; i <= kSize; ++i) table_[i] = std::sin(2 * kPi * i / kSize);
  }
  double operator()(double x) const {
    double u = x * (kSize / (2 * kPi));
    u -= kSize * std::floor(u / kSize);
    const int i = std::min(static_cast<int>(u), kSize - 1);
    const double f = u - i;
    return table_[i] + f * (table_[i + 1] - table_[i]);
  }

 private:
  static constexpr int kSize = 4096;
  double table_[kSize + 1];
};
const SineTable kFastSin;

// Grout lines of a tiled surface: 0 on a grout line, 1 on a tile.
float TileMask(double u, double v) {
  const double fu = u / kTileSize - std::floor(u / kTileSize);
  const double fv = v / kTileSize - std::floor(v / kTileSize);
  const double g = 0.025;
  return (fu < g || fu > 1 - g || fv < g || fv > 1 - g) ? 0.0f : 1.0f;
}

}  // namespace

const char* SceneKindName(SceneKind kind) {
  switch (kind) {
    case SceneKind::kPool: return "pool";
    case SceneKind::kLab: return "lab";
    case SceneKind::kCalibration: return "calibration";
    case SceneKind::kControlPoints: return "control-points";
  }
  return "?";
}

Result<SceneKind> ParseSceneKind(const std::string& name) {
  for (SceneKind kind : {SceneKind::kPool, SceneKind::kLab, SceneKind::kCalibration,
                         SceneKind::kControlPoints}) {
    if (name == SceneKindName(kind)) return kind;
  }
  return MakeError(ErrorCode::kInvalidArgument,
                   "unknown scene '{}' (expected pool, lab, calibration or control-points)", name);
}

Status SceneOptions::Check() const {
  if (foam_patches < 0 || foam_patches > 64) {
    return MakeError(ErrorCode::kInvalidArgument, "scene foam_patches {} outside [0, 64]", foam_patches);
  }
  if (!(attenuation_length_m > 0)) {
    return MakeError(ErrorCode::kInvalidArgument, "scene attenuation_length_m must be > 0 (got {})",
                     attenuation_length_m);
  }
  if (board_squares_x < 2 || board_squares_y < 2 || !(board_square_m > 0)) {
    return MakeError(ErrorCode::kInvalidArgument, "scene checkerboard {}x{} squares of {} m is not a board",
                     board_squares_x, board_squares_y, board_square_m);
  }
  return OkStatus();
}

std::string SceneOptions::Key() const {
  return fmt::format("scene={} underwater={} ir={} seed={} foam={} att={:.6f} board={}x{}@{:.6f}",
                     SceneKindName(kind), underwater_backdrop, infrared, seed, foam_patches,
                     attenuation_length_m, board_squares_x, board_squares_y, board_square_m);
}

Scene::Scene(SceneOptions options) : options_(options) {
  light_ = underwater() ? Eigen::Vector3d(0.15, 0.1, 1.0).normalized()
                        : Eigen::Vector3d(0.55, 0.35, 0.75).normalized();
  // Surface waves: wavelengths 0.3..1.5 m, deep-water dispersion omega = sqrt(g k).
  for (int i = 0; i < 6; ++i) {
    const double wavelength = 0.3 + 1.2 * Unit(options_.seed, 101, i);
    const double angle = 2 * kPi * Unit(options_.seed, 102, i);
    const double k = 2 * kPi / wavelength;
    waves_.push_back({k * std::cos(angle), k * std::sin(angle), std::sqrt(9.81 * k),
                      2 * kPi * Unit(options_.seed, 103, i), 0.5 + 0.5 * Unit(options_.seed, 104, i)});
  }
}

bool Scene::underwater() const {
  switch (options_.kind) {
    case SceneKind::kPool: return true;
    case SceneKind::kLab: return false;
    case SceneKind::kCalibration:
    case SceneKind::kControlPoints: return options_.underwater_backdrop;
  }
  return true;
}

double Scene::SurfaceRipple(double x, double y, double t) const {
  double sum = 0, norm = 0;
  for (const Wave& w : waves_) {
    sum += w.amplitude * kFastSin(w.kx * x + w.ky * y - w.omega * t + w.phase);
    norm += w.amplitude;
  }
  return sum / norm;  // [-1, 1]
}

double Scene::Caustic(double x, double y, double t) const {
  // Caustics are the focusing of sunlight by the surface waves: a network of bright lines
  // where the wave sum crosses zero, drifting with the waves. Range about [0.6, 1.7].
  double sum = 0;
  for (int i = 0; i < 3; ++i) {
    const Wave& w = waves_[i];
    sum += kFastSin(2.7 * (w.kx * x + w.ky * y) - 1.6 * w.omega * t + w.phase);
  }
  const double line = std::max(0.0, 1.0 - std::abs(sum) / 1.1);
  return 0.6 + 1.1 * line * line * line;
}

Colour Scene::ThroughMedium(const Colour& radiance, double distance) const {
  if (!underwater()) return radiance;
  const float keep = static_cast<float>(std::exp(-distance / options_.attenuation_length_m));
  return kWaterColour + (radiance - kWaterColour) * keep;
}

Colour Scene::ShadeBody(const Eigen::Vector3d& point, const Eigen::Vector3d& normal, int segment,
                        Duration scene_time) const {
  // Per-segment albedo variation (a few percent) so limbs are not one flat colour.
  const float vary = 0.92f + 0.16f * static_cast<float>(Unit(7, static_cast<std::uint64_t>(segment + 1)));
  if (!underwater() && options_.infrared) {
    // IR ring lights sit at the cameras: skin and clothes reflect them brightly.
    const float lit = 0.55f + 0.4f * static_cast<float>(std::max(0.0, normal.dot(light_)));
    return Colour::Constant(std::min(1.0f, 0.9f * vary * lit));
  }
  const Colour albedo = Colour(0.82f, 0.62f, 0.50f) * vary;
  const double lambert = std::max(0.0, normal.dot(light_));
  // Hemisphere ambient: light scattered by room or water comes mostly from above.
  const double ambient = 0.5 + 0.5 * normal.z();
  double light = 0.15 + 0.25 * ambient + 0.6 * lambert;
  if (underwater()) {
    // Light reaching depth |z| is attenuated and modulated by the caustics; seen from below,
    // the unlit underside stays far darker than the bright surface behind it.
    const double depth = std::max(0.0, -point.z());
    light = 0.06 + 0.3 * ambient +
            0.75 * lambert * Caustic(point.x(), point.y(), Seconds(scene_time)) *
                std::exp(-depth / options_.attenuation_length_m);
  }
  return albedo * static_cast<float>(light);
}

Colour Scene::ShadeProp(const Eigen::Vector3d& point, const Eigen::Vector3d& normal,
                        const Colour& albedo, Duration scene_time) const {
  // Props are lit from both sides (a board is seen from both faces).
  const double lambert = std::abs(normal.dot(light_));
  double light = 0.35 + 0.65 * lambert;
  if (underwater()) {
    light *= 0.9 + 0.1 * Caustic(point.x(), point.y(), Seconds(scene_time));
  }
  Colour c = albedo * static_cast<float>(light);
  if (!underwater() && options_.infrared) c = Colour::Constant(c.mean());
  return c;
}

Colour Scene::Background(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                         Duration scene_time, const ShadowCasters& shadow_casters) const {
  const double t = Seconds(scene_time);
  const double inf = std::numeric_limits<double>::infinity();
  auto plane = [&](double o, double d, double at) {
    if (std::abs(d) < 1e-12) return inf;
    const double s = (at - o) / d;
    return s > 0 ? s : inf;
  };
  if (underwater()) {
    // Up to one bounce: total internal reflection at the surface outside Snell's window.
    Eigen::Vector3d o = origin;
    Eigen::Vector3d d = direction;
    double travelled = 0;
    float reflectance = 1.0f;
    for (int bounce = 0; bounce < 2; ++bounce) {
      const double s_surface = d.z() > 0 ? plane(o.z(), d.z(), 0.0) : inf;
      const double s_bottom = d.z() < 0 ? plane(o.z(), d.z(), kPoolBottomZ) : inf;
      const double s_side = std::min(plane(o.y(), d.y(), kPoolSideY), plane(o.y(), d.y(), -kPoolSideY));
      const double s_end = std::min(plane(o.x(), d.x(), kPoolEndX), plane(o.x(), d.x(), -kPoolEndX));
      const double s = std::min({s_surface, s_bottom, s_side, s_end});
      if (!std::isfinite(s)) return kWaterColour;
      const Eigen::Vector3d p = o + s * d;
      travelled += s;
      if (s == s_surface) {
        const double ripple = SurfaceRipple(p.x(), p.y(), t);
        // Ripples tilt the surface normal: the window's edge wobbles and the sky flickers.
        const double cos_up = d.z() + 0.06 * ripple;
        if (cos_up > kSnellWindowCos || bounce == 1) {
          const float sky = static_cast<float>(1.15 + 0.2 * ripple);
          return ThroughMedium(Colour(0.92f, 1.0f, 1.0f) * sky * reflectance, travelled);
        }
        reflectance *= 0.85f;
        o = p;
        d.z() = -d.z();
        continue;
      }
      Colour albedo;
      double illumination;
      if (s == s_bottom) {
        const bool lane_line = std::abs(p.y()) < kLaneLineHalfWidth && std::abs(p.x()) < kPoolEndX - 2;
        albedo = lane_line ? Colour(0.08f, 0.08f, 0.12f)
                           : (TileMask(p.x(), p.y()) > 0 ? Colour(0.80f, 0.88f, 0.92f)
                                                          : Colour(0.45f, 0.50f, 0.55f));
        illumination = 0.55 * Caustic(p.x(), p.y(), t) *
                       std::exp(-(-kPoolBottomZ) / options_.attenuation_length_m);
      } else {
        const double u = (s == s_side) ? p.x() : p.y();
        albedo = TileMask(u, p.z()) > 0 ? Colour(0.55f, 0.75f, 0.85f) : Colour(0.35f, 0.45f, 0.5f);
        illumination = 0.35 * std::exp(-(-p.z()) / options_.attenuation_length_m);
      }
      return ThroughMedium(albedo * static_cast<float>(illumination) * reflectance, travelled);
    }
    return kWaterColour;
  }

  // Lab: floor, four walls, ceiling.
  const double s_floor = direction.z() < 0 ? plane(origin.z(), direction.z(), 0.0) : inf;
  const double s_ceiling = direction.z() > 0 ? plane(origin.z(), direction.z(), kLabCeilingZ) : inf;
  const double s_wall = std::min({plane(origin.x(), direction.x(), kLabWallX),
                                  plane(origin.x(), direction.x(), -kLabWallX),
                                  plane(origin.y(), direction.y(), kLabWallY),
                                  plane(origin.y(), direction.y(), -kLabWallY)});
  const double s = std::min({s_floor, s_ceiling, s_wall});
  const bool ir = options_.infrared;
  if (!std::isfinite(s)) return Colour::Constant(0.1f);
  const Eigen::Vector3d p = origin + s * direction;
  if (s == s_floor) {
    // Floor: grey vinyl with 0.5 m seams; shadow of the body from the key light.
    const bool seam = TileMask(p.x() * (kTileSize / 0.5), p.y() * (kTileSize / 0.5)) == 0;
    float albedo = ir ? 0.22f : (seam ? 0.32f : 0.5f);
    double light = 0.3 + 0.7 * light_.z();
    if (shadow_casters.primitives != nullptr && !shadow_casters.bounds.isEmpty()) {
      // Shadow footprint: the casters' bounds projected along the light onto the floor.
      const Eigen::AlignedBox3d& b = shadow_casters.bounds;
      const double reach = b.max().z() / light_.z();
      const double min_x = std::min(b.min().x(), b.min().x() - reach * light_.x());
      const double max_x = std::max(b.max().x(), b.max().x() - reach * light_.x());
      const double min_y = std::min(b.min().y(), b.min().y() - reach * light_.y());
      const double max_y = std::max(b.max().y(), b.max().y() - reach * light_.y());
      if (p.x() >= min_x && p.x() <= max_x && p.y() >= min_y && p.y() <= max_y &&
          AnyHit(*shadow_casters.primitives, p, light_, inf)) {
        light = 0.3;
      }
    }
    return Colour::Constant(albedo * static_cast<float>(light)) +
           (ir ? Colour::Zero() : Colour(0.02f, 0.0f, -0.02f));
  }
  if (s == s_ceiling) return Colour::Constant(ir ? 0.05f : 0.6f);
  const bool seam = TileMask(p.x() + p.y(), p.z()) == 0;
  return ir ? Colour::Constant(0.08f)
            : (seam ? Colour(0.25f, 0.27f, 0.3f) : Colour(0.38f, 0.40f, 0.44f));
}

std::vector<FoamPatch> Scene::Foam(Duration scene_time, const Eigen::AlignedBox3d& body_bounds) const {
  std::vector<FoamPatch> out;
  if (options_.kind != SceneKind::kPool || options_.foam_patches == 0 || body_bounds.isEmpty()) return out;
  // Foam forms where the body breaks the surface: only when the body reaches near it.
  if (body_bounds.max().z() < -0.35) return out;
  const double t = Seconds(scene_time);
  for (int i = 0; i < options_.foam_patches; ++i) {
    const double period = 0.7 + 0.6 * Unit(options_.seed, 201, i);
    const double shifted = t / period + Unit(options_.seed, 202, i);
    const double cycle = std::floor(shifted);
    const double life = shifted - cycle;  // [0, 1)
    if (life > 0.6) continue;             // gaps between patches: "occasional"
    const auto n = static_cast<std::uint64_t>(static_cast<std::int64_t>(cycle) + (1ll << 40));
    FoamPatch patch;
    const Eigen::Vector3d lo = body_bounds.min(), hi = body_bounds.max();
    patch.centre_in_world =
        Eigen::Vector3d(lo.x() - 0.1 + (hi.x() - lo.x() + 0.2) * Unit(options_.seed, 203 + i, n, 1),
                        lo.y() - 0.1 + (hi.y() - lo.y() + 0.2) * Unit(options_.seed, 203 + i, n, 2),
                        -0.02 - 0.12 * Unit(options_.seed, 203 + i, n, 3) + 0.05 * life);  // rises
    patch.radius = 0.04 + 0.07 * Unit(options_.seed, 203 + i, n, 4);
    patch.opacity = 0.8 * std::sin(kPi * life / 0.6);
    out.push_back(patch);
  }
  return out;
}

BoardPose Scene::Board(Duration scene_time, const Eigen::AlignedBox3d& volume) const {
  const double t = Seconds(scene_time);
  const Eigen::Vector3d centre = volume.center();
  const Eigen::Vector3d half = 0.3 * volume.sizes();
  BoardPose pose;
  // A slow Lissajous sweep through the central part of the volume...
  pose.centre_in_world = centre + Eigen::Vector3d(half.x() * std::sin(2 * kPi * t / 7.0),
                                                  half.y() * std::sin(2 * kPi * t / 5.0 + 1.0),
                                                  half.z() * std::sin(2 * kPi * t / 6.0 + 2.0));
  // ...turning about the vertical once per 8 s and tilting between nearly flat (seen by
  // bottom cameras) and upright (seen by the lateral ones).
  const double yaw = 2 * kPi * t / 8.0;
  const double tilt = (55.0 + 35.0 * std::sin(2 * kPi * t / 4.0)) * kPi / 180.0;
  const double roll = 15.0 * std::sin(2 * kPi * t / 3.0) * kPi / 180.0;
  pose.world_from_board = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                           Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()) *
                           Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()))
                              .toRotationMatrix();
  return pose;
}

Eigen::Vector2d Scene::BoardHalfSize() const {
  const double margin = options_.board_square_m * 0.75;
  return Eigen::Vector2d(0.5 * options_.board_squares_x * options_.board_square_m + margin,
                         0.5 * options_.board_squares_y * options_.board_square_m + margin);
}

Colour Scene::BoardAlbedo(const Eigen::Vector2d& point_in_board, int* material) const {
  const double s = options_.board_square_m;
  const double u = point_in_board.x() / s + 0.5 * options_.board_squares_x;
  const double v = point_in_board.y() / s + 0.5 * options_.board_squares_y;
  if (u < 0 || v < 0 || u >= options_.board_squares_x || v >= options_.board_squares_y) {
    *material = 2;  // margin
    return Colour::Constant(0.9f);
  }
  const int parity = (static_cast<int>(std::floor(u)) + static_cast<int>(std::floor(v))) & 1;
  *material = parity;
  return parity == 0 ? Colour::Constant(0.04f) : Colour::Constant(0.9f);
}

std::vector<ControlPoint> Scene::ControlPoints(const Eigen::AlignedBox3d& volume) {
  // The 8 corners of the volume shrunk to 80 %, and 4 points in the mid-plane: spread in
  // all three directions so a DLT/PnP is well conditioned.
  std::vector<ControlPoint> out;
  const Eigen::Vector3d c = volume.center();
  const Eigen::Vector3d h = 0.4 * volume.sizes();
  int n = 1;
  for (int iz : {-1, 1}) {
    for (int iy : {-1, 1}) {
      for (int ix : {-1, 1}) {
        out.push_back({fmt::format("CP{:02}", n++), c + Eigen::Vector3d(ix * h.x(), iy * h.y(), iz * h.z())});
      }
    }
  }
  for (const auto& offset : {Eigen::Vector3d(0.5, 0.0, 0.2), Eigen::Vector3d(-0.5, 0.0, -0.2),
                             Eigen::Vector3d(0.0, 0.5, -0.4), Eigen::Vector3d(0.0, -0.5, 0.4)}) {
    out.push_back({fmt::format("CP{:02}", n++), c + offset.cwiseProduct(h)});
  }
  return out;
}

}  // namespace swimcap::sim
