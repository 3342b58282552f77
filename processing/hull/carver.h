// Visual hull carving: voxels of a volume of interest kept when the cameras' silhouettes
// accept them under one of two stated occupancy rules (below).
//
// Fast path (Carver): cameras are static within a take, so the pixel every voxel centre
// lands on (and, for the footprint rule, the rectangle of pixels its cube covers) is
// computed once per rig + grid (CameraModel::Project, full distortion model) into
// per-camera lookup tables. Per frame, each silhouette's bounding box of inside pixels is
// found and an integral image is built over that box only (outside it the mask is zero).
// The grid is visited as a hierarchy of blocks (16^3 -> 8^3 -> 4^3 voxels): for every
// camera still undecided for a block, rectangles precomputed for the block are summed --
// the rectangle bounding every pixel its voxels can read all zero: every voxel of the block
// is rejected by that camera; the rectangle bounding the pixels its voxel centres land on
// all one: every voxel is accepted (the camera drops out for the block's children); else
// the camera stays undecided and the block descends. In the 4^3 leaves each voxel reads
// its pixel from the tables, stopping at the rejection that makes it fail. Because the
// rectangles bound exactly the pixels the voxels read, the result is bit-identical to
// projecting every voxel into every camera (NaiveCarve) under the same rule. Top-level
// blocks are shared out to `threads` worker threads.
//
// Visibility (both rules): a camera *sees* a voxel when its centre projects in front of
// the camera and inside the image (CameraModel::InImage). A voxel is kept iff
//   (a) at least `min_views` cameras see it (a voxel seen by fewer is unconstrained and
//       carved), and
//   (b) at most n_cams - min_agree of the cameras that see it reject it, n_cams being the
//       number of cameras used (rig cameras minus excluded ones); min_agree = n_cams (the
//       default, 0 means "all") keeps only voxels every seeing camera agrees on.
// Rejection:
//   kCentre (default): the camera rejects the voxel when the pixel nearest to the
//     projected centre is outside the silhouette (value < 128). One sample per camera, so
//     a voxel whose centre lies within about half a pixel footprint inside the true shape
//     can be carved; deeper voxels never are (carver_test.cpp).
//   kFootprint (conservative): the camera rejects the voxel only when no pixel of its
//     footprint rectangle is inside the silhouette. The footprint rectangle (FootprintOf)
//     bounds the pixels nearest to the projected centre and the 8 projected cube corners,
//     clipped to the image; a corner behind the camera, or a side more than 254 pixels
//     from the centre pixel, extends it to the image border. Every voxel that overlaps the
//     shape by more than a pixel's footprint is kept (tested); the hull is fatter by about
//     half a voxel plus half a pixel footprint.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "common/camera.h"
#include "processing/io/worker_pool.h"

namespace swimcap::processing::hull {

using io::RunTasks;
using io::WorkerPool;

/// The reference study's volume of interest (pool6): 2.07 x 1.07 x 1.40 m below the
/// surface, centred on the lane.
Eigen::AlignedBox3d ReferenceVolume();

/// Which voxels a camera rejects (see the top of this file).
enum class OccupancyRule { kCentre, kFootprint };

/// "centre" / "footprint".
const char* OccupancyRuleName(OccupancyRule rule);

struct HullOptions {
  /// Edge of a voxel, metres; (0.001, 0.2].
  double voxel_size = 0.01;
  /// Volume to carve (world, metres); unset: the rig's volume, else ReferenceVolume().
  std::optional<Eigen::AlignedBox3d> volume;
  /// Cameras that must accept a voxel: a voxel survives at most n_cams - min_agree
  /// rejections (cameras that do not see it do not count). 0 = all cameras; else in
  /// [1, n_cams].
  int min_agree = 0;
  /// Cameras that must see a voxel for it to be kept at all; >= 1 (default 2).
  int min_views = 2;
  /// Camera names left out entirely (a broken camera); each must be in the rig.
  std::vector<std::string> exclude_cameras;
  /// Region of interest that follows the subject (CLI: previous frame's hull bbox grown
  /// by this margin, metres; the full volume when the hull touches the ROI's faces or on
  /// the first frame). <= 0 disables it. Carver itself takes the ROI per call.
  double roi_margin = 0.10;
  /// Threads carving (and building the tables): the calling thread plus threads - 1
  /// workers a Carver starts once and keeps until it is destroyed; 1 - 64.
  int threads = 2;
  /// Field-native carving: the cameras are replaced by CameraModel::ForField(field) and
  /// silhouettes must have that field's rows (half height). kFrame: full frames.
  Field field = Field::kFrame;
  /// Per rig camera name, a field overriding `field` for that camera (mixed rigs, or
  /// cameras whose frame sets use different fields); each name must be in the rig.
  std::map<std::string, Field> camera_fields;
  /// Hull voxels seen by fewer than this many cameras are counted as low-view voxels in
  /// the phantom report; 0 = every used camera.
  int report_min_views = 0;
  /// Occupancy rule: kCentre (one pixel per camera) or kFootprint (conservative; the
  /// tables then also hold 4 bytes of footprint extents per voxel per camera).
  OccupancyRule rule = OccupancyRule::kCentre;

  /// Throws processing::OptionsError naming the option.
  void Check() const;
};

/// A regular grid over a box: voxel (i, j, k) has centre origin + (i + 0.5, j + 0.5,
/// k + 0.5) * voxel_size; dense index (k * ny + j) * nx + i (x fastest).
struct VoxelGrid {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  ///< min corner, world metres
  double voxel_size = 0.01;
  int nx = 0, ny = 0, nz = 0;

  /// Covers `box` with ceil(extent / voxel_size) voxels per axis, starting at its min.
  static VoxelGrid Covering(const Eigen::AlignedBox3d& box, double voxel_size);
  std::size_t size() const { return static_cast<std::size_t>(nx) * ny * nz; }
  std::size_t Index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * ny + j) * nx + i;
  }
  Eigen::Vector3d Centre(int i, int j, int k) const {
    return origin + voxel_size * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
  }
  /// Grid point (i, j, k): the min corner of voxel (i, j, k).
  Eigen::Vector3d Corner(int i, int j, int k) const { return origin + voxel_size * Eigen::Vector3d(i, j, k); }
  Eigen::AlignedBox3d Bounds() const {
    return {origin, origin + voxel_size * Eigen::Vector3d(nx, ny, nz)};
  }
};

/// Half-open voxel index ranges [lo, hi) per axis.
struct VoxelRange {
  Eigen::Vector3i lo = Eigen::Vector3i::Zero();
  Eigen::Vector3i hi = Eigen::Vector3i::Zero();
  static VoxelRange All(const VoxelGrid& grid) { return {{0, 0, 0}, {grid.nx, grid.ny, grid.nz}}; }
  /// Voxels whose centres lie in `box`, clipped to the grid (possibly empty).
  static VoxelRange FromBox(const VoxelGrid& grid, const Eigen::AlignedBox3d& box);
  bool Empty() const { return (hi.array() <= lo.array()).any(); }
  /// The smallest range holding both (an empty range adds nothing).
  VoxelRange Union(const VoxelRange& other) const {
    if (other.Empty()) return *this;
    if (Empty()) return other;
    return {lo.cwiseMin(other.lo), hi.cwiseMax(other.hi)};
  }
};

/// Dense occupancy (1 = kept), VoxelGrid::Index order.
using Occupancy = std::vector<std::uint8_t>;

/// The nearest pixel's index (row * width + col) the point lands on, or -1 when the
/// camera does not see it (behind it, or outside the image). Shared by the tables and
/// NaiveCarve so that both use the identical rule.
std::int32_t PixelIndexOf(const CameraModel& camera, const Eigen::Vector3d& point_in_world);

/// Inclusive pixel rectangle [x0, x1] x [y0, y1].
struct PixelRect {
  int x0 = 0, y0 = 0, x1 = -1, y1 = -1;
  bool Empty() const { return x1 < x0 || y1 < y0; }
};

/// Footprint rectangle of voxel (i, j, k) in `camera` under OccupancyRule::kFootprint, or
/// nullopt when the camera does not see the voxel (its centre, PixelIndexOf). Shared by
/// the tables and NaiveCarve. The rectangle always contains the centre pixel.
std::optional<PixelRect> FootprintOf(const CameraModel& camera, const VoxelGrid& grid, int i, int j, int k);

struct CarveStats {
  std::uint64_t blocks_visited = 0;    ///< hierarchy nodes classified
  std::uint64_t rect_tests = 0;        ///< integral-image rectangle sums
  std::uint64_t voxel_tests = 0;       ///< per-voxel table look-ups
  std::uint64_t footprint_sums = 0;    ///< per-voxel footprint rectangle sums (kFootprint)
  /// Holds every kept voxel: the union of the blocks that kept any (so up to a leaf wider
  /// than the hull); empty when nothing was kept. Lets AnalyzeHull and SurfaceMesh skip
  /// the empty grid.
  VoxelRange kept;
};

class Carver {
 public:
  /// Starts the worker threads and builds the lookup tables (cost: one Project per voxel
  /// per camera, plus about two more under kFootprint, on options.threads threads).
  /// Throws OptionsError (bad options, excluded camera not in the rig, min_agree larger
  /// than the cameras left).
  Carver(const Rig& rig, const HullOptions& options);
  ~Carver();
  Carver(const Carver&) = delete;
  Carver& operator=(const Carver&) = delete;

  const VoxelGrid& grid() const { return grid_; }
  /// The cameras carving (after exclusion and ForField), in rig order.
  const std::vector<CameraModel>& cameras() const { return cameras_; }
  /// Index into rig.cameras of each used camera.
  const std::vector<int>& rig_indices() const { return rig_indices_; }
  /// Rejections a voxel may have and still be kept (n_cams - min_agree).
  int allowed_rejections() const { return allowed_rejections_; }
  const HullOptions& options() const { return options_; }
  /// Bytes of the lookup tables and block rectangles.
  std::size_t table_bytes() const;
  /// Leaf tables (of one camera) holding full pixel indices: leaves spanning more than
  /// 255 pixels in a camera (right in front of it); the others use 2 bytes per voxel.
  std::size_t wide_leaf_tables() const { return wide_lut_.size() / 64; }
  /// Cameras seeing each voxel (dense order), static for the rig and grid.
  const std::vector<std::uint8_t>& views() const { return views_; }
  /// The carver's threads (options.threads slots), for other work between carves such as
  /// SurfaceMesh; jobs on it run one at a time (a mesh job waits for a running carve).
  WorkerPool& pool() const { return *pool_; }

  /// Carves one frame set. `silhouettes[c]` is the mask of cameras()[c] (CV_8UC1, the
  /// camera's size; pixel inside iff >= 128). Voxels outside `roi` are carved. Throws
  /// InputError (field = camera name) on a missing or wrongly sized mask.
  Occupancy Carve(const std::vector<cv::Mat>& silhouettes, const VoxelRange& roi,
                  CarveStats* stats = nullptr) const;
  Occupancy Carve(const std::vector<cv::Mat>& silhouettes) const {
    return Carve(silhouettes, VoxelRange::All(grid_));
  }
  /// As Carve, into `out` (resized to grid().size(); reuse it across frames to save the
  /// allocation). Calls on one Carver are serialized (the binarized masks and integral
  /// images are kept between calls). Masks need not be continuous.
  void CarveInto(const std::vector<cv::Mat>& silhouettes, const VoxelRange& roi, Occupancy& out,
                 CarveStats* stats = nullptr) const;

 private:
  struct Node {  // one block of the hierarchy seen by one camera
    std::int16_t x0 = 0, y0 = 0, x1 = -1, y1 = -1;      // inclusive rectangle of its voxels' centre pixels
    std::int16_t fx0 = 0, fy0 = 0, fx1 = -1, fy1 = -1;  // ... of every pixel they read (= centre rectangle
                                                        // under kCentre; footprints' union under kFootprint)
    std::uint8_t vis = 0;                               // 0 sees none, 1 sees every eligible voxel, 2 some
  };
  struct CameraFrame;
  struct Frame;
  void CarveNode(const Frame& frame, int level, int bx, int by, int bz, int rejections,
                 const int* active, int n_active, std::uint8_t* out, CarveStats& stats) const;

  HullOptions options_;
  VoxelGrid grid_;
  std::vector<CameraModel> cameras_;
  std::vector<int> rig_indices_;
  int allowed_rejections_ = 0;
  int pnx_ = 0, pny_ = 0, pnz_ = 0;  // grid padded to multiples of the top block
  // lut_[c][leaf * 64 + local], leaves in level-0 block order: the pixel a voxel centre
  // lands on as dy << 8 | dx from its leaf's centre rectangle corner (nodes_[0]); 0xFFFF
  // unseen. A leaf whose rectangle is wider or taller than 255 pixels has wide_[leaf *
  // n_cams + c] >= 0: the offset of its 64 pixel indices (-1 unseen) in wide_lut_.
  std::vector<std::vector<std::uint16_t>> lut_;
  std::vector<std::int32_t> wide_;
  std::vector<std::int32_t> wide_lut_;
  // kFootprint only, same order: footprint extents left, up, right, down from the centre
  // pixel (one byte each, 255 = to the image border).
  std::vector<std::vector<std::array<std::uint8_t, 4>>> footprint_;
  std::vector<std::uint64_t> eligible_;  // per leaf, bit l: voxel l seen by >= min_views cameras
  std::vector<std::uint8_t> views_;     // dense order
  // nodes_[level][block * n_cams + c]
  std::vector<std::vector<Node>> nodes_;
  std::vector<std::vector<std::uint8_t>> node_eligibility_;  // [level][block]: 0 none, 1 all, 2 some
  int level_dims_[3][3] = {};
  std::unique_ptr<WorkerPool> pool_;  // options.threads - 1 worker threads, started once
  mutable std::mutex scratch_mutex_;
  mutable std::vector<cv::Mat> binary_, integral_, continuous_;
  mutable std::vector<std::vector<std::uint8_t>> column_or_, bits_;
};

/// Reference implementation of the same rules: every voxel centre of `roi` projected into
/// every camera (Project, full distortion), single thread, stopping at the rejection
/// that makes the voxel fail; under kFootprint a camera whose centre pixel is outside
/// projects the voxel's corners (FootprintOf) and scans the rectangle's pixels. `cameras`
/// as Carver::cameras().
Occupancy NaiveCarve(const std::vector<CameraModel>& cameras, const VoxelGrid& grid,
                     const std::vector<cv::Mat>& silhouettes, int allowed_rejections, int min_views,
                     const VoxelRange& roi, OccupancyRule rule = OccupancyRule::kCentre);

/// Field rows (frame row 2r + offset) of a full-frame silhouette, for field-native
/// carving with CameraModel::ForField; kFrame returns the image.
cv::Mat FieldRows(const cv::Mat& frame, Field field);

}  // namespace swimcap::processing::hull
