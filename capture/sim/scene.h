// The simulated world around the body: the pool (water volume, animated surface, caustics,
// bottom tiles, foam) or the dry gait lab (floor with shadows, optional grayscale IR look),
// and the calibration props (moving checkerboard, control-point markers).
//
// World frame (metres): x along the lane / walkway, y across it, z up. Pool: the water
// surface is z = 0 and the capture volume sits just below it; lab: the floor is z = 0.
// Scene time is the motion time of the take (ns since the world epoch, see sim_clock.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/body/primitives.h"
#include "common/result.h"
#include "common/time.h"

namespace swimcap::sim {

enum class SceneKind : std::uint8_t {
  kPool,           ///< underwater pool, swimmer
  kLab,            ///< dry gait lab, walker
  kCalibration,    ///< pool or lab backdrop with a moving 13x9 checkerboard, no body
  kControlPoints,  ///< pool or lab backdrop with 12 known markers, no body
};
const char* SceneKindName(SceneKind kind);
Result<SceneKind> ParseSceneKind(const std::string& name);

struct SceneOptions {
  SceneKind kind = SceneKind::kPool;
  /// For kCalibration / kControlPoints: the backdrop (true = pool water, false = lab).
  bool underwater_backdrop = true;
  /// Lab only: grayscale IR-like look (bright body, dark room), as lit by IR illuminators.
  bool infrared = false;
  /// Seeds ripples, caustics and foam (deterministic: same seed, same pictures).
  std::uint64_t seed = 1;
  /// Pool: foam patches alive at once near the body (0 disables foam).
  int foam_patches = 6;
  /// Pool: light attenuation length of the water in metres (murk).
  double attenuation_length_m = 5.0;
  /// Checkerboard: squares along each side and square size (reference study: 13x9, 42 mm).
  int board_squares_x = 13;
  int board_squares_y = 9;
  double board_square_m = 0.042;

  Status Check() const;
  /// A stable one-line description (part of the pre-render cache key).
  std::string Key() const;
};

/// A small sphere marker with a known centre (control-point frame).
struct ControlPoint {
  std::string name;
  Eigen::Vector3d point_in_world;
};

/// The checkerboard's pose: board_from_world maps world points to the board frame whose
/// x/y span the squares (origin at the board centre) and z is the board normal.
struct BoardPose {
  Eigen::Matrix3d world_from_board = Eigen::Matrix3d::Identity();
  Eigen::Vector3d centre_in_world = Eigen::Vector3d::Zero();
};

/// A translucent foam patch (pool): a soft sphere of bubbles with an opacity in [0, 1].
struct FoamPatch {
  Eigen::Vector3d centre_in_world;
  double radius = 0;
  double opacity = 0;
};

/// Linear RGB radiance in [0, 1] (values above 1 clip when converted to 8 bits).
using Colour = Eigen::Vector3f;

/// What can throw shadows on the lab floor during one field, with its bounds (so floor
/// points outside the shadow footprint skip the shadow ray).
struct ShadowCasters {
  const body::PosedPrimitives* primitives = nullptr;
  Eigen::AlignedBox3d bounds;
};

class Scene {
 public:
  explicit Scene(SceneOptions options);
  const SceneOptions& options() const { return options_; }
  bool underwater() const;

  /// Radiance along a ray that hits no object. `origin` is the camera centre.
  Colour Background(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                    Duration scene_time, const ShadowCasters& shadow_casters) const;
  /// Radiance of a body surface point with outward `normal`, before the medium.
  Colour ShadeBody(const Eigen::Vector3d& point, const Eigen::Vector3d& normal, int segment,
                   Duration scene_time) const;
  /// Radiance of a prop (board, marker) surface point with the given albedo.
  Colour ShadeProp(const Eigen::Vector3d& point, const Eigen::Vector3d& normal,
                   const Colour& albedo, Duration scene_time) const;
  /// Water between camera and a surface `distance` metres away (identity in the lab).
  Colour ThroughMedium(const Colour& radiance, double distance) const;

  /// Foam patches alive at `scene_time` near the body (empty outside the pool).
  std::vector<FoamPatch> Foam(Duration scene_time, const Eigen::AlignedBox3d& body_bounds) const;
  /// The checkerboard pose at `scene_time` (kCalibration): it sweeps through `volume`.
  BoardPose Board(Duration scene_time, const Eigen::AlignedBox3d& volume) const;
  /// Albedo of the board at a point given in board coordinates (metres); white margin.
  Colour BoardAlbedo(const Eigen::Vector2d& point_in_board, int* material) const;
  Eigen::Vector2d BoardHalfSize() const;
  /// Twelve markers spread through `volume` (kControlPoints), fixed for the take.
  static std::vector<ControlPoint> ControlPoints(const Eigen::AlignedBox3d& volume);
  static constexpr double kMarkerRadius = 0.015;

  /// Unit vector towards the (directional) key light.
  Eigen::Vector3d LightDirection() const { return light_; }

 private:
  double SurfaceRipple(double x, double y, double t) const;
  double Caustic(double x, double y, double t) const;

  SceneOptions options_;
  Eigen::Vector3d light_;
  struct Wave {
    double kx, ky, omega, phase, amplitude;
  };
  std::vector<Wave> waves_;
};

}  // namespace swimcap::sim
