#include "processing/hull/carver.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <condition_variable>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "processing/io/input_error.h"

namespace swimcap::processing::hull {

namespace {

constexpr int kLevels = 3;    // block sides 4, 8, 16 voxels
constexpr int kLeafSide = 4;  // leaves: 4^3 = 64 voxels, contiguous in the tables
constexpr int kTopSide = kLeafSide << (kLevels - 1);
constexpr int kMaxExtent = 254;  // footprint sides farther from the centre pixel go to the border
constexpr std::uint8_t kToBorder = 255;
constexpr std::uint16_t kNotSeen = 0xFFFF;  // table code of a voxel the camera does not see

enum Visibility : std::uint8_t { kNone = 0, kAll = 1, kPartial = 2 };

int RoundUp(int n, int m) { return (n + m - 1) / m * m; }

// Bit 7 of any of the n bytes (some byte >= 128), 8 bytes at a time.
bool AnyHighBit(const std::uint8_t* p, int n) {
  std::uint64_t acc = 0;
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);
    acc |= w;
  }
  for (; i < n; ++i) acc |= p[i];
  return (acc & 0x8080808080808080ull) != 0;
}

// dst[i] |= src[i], 8 bytes at a time.
void OrInto(std::uint8_t* dst, const std::uint8_t* src, int n) {
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t a, b;
    std::memcpy(&a, dst + i, 8);
    std::memcpy(&b, src + i, 8);
    a |= b;
    std::memcpy(dst + i, &a, 8);
  }
  for (; i < n; ++i) dst[i] |= src[i];
}

// Nearest pixel coordinate (pixel centres at integers), kept in int range.
int NearestPixel(double v) { return static_cast<int>(std::floor(std::clamp(v, -1e6, 1e6) + 0.5)); }

// Footprint rule rectangle from the centre pixel and the 8 corner projections.
PixelRect FootprintFrom(const CameraModel& camera, int cx, int cy, const std::optional<Eigen::Vector2d>* const* corners) {
  const int w = camera.intrinsics.width, h = camera.intrinsics.height;
  PixelRect r{cx, cy, cx, cy};
  for (int n = 0; n < 8; ++n) {
    const std::optional<Eigen::Vector2d>& p = *corners[n];
    if (!p || !p->allFinite()) return {0, 0, w - 1, h - 1};  // a corner behind the camera
    const int x = NearestPixel(p->x()), y = NearestPixel(p->y());
    r.x0 = std::min(r.x0, x), r.x1 = std::max(r.x1, x), r.y0 = std::min(r.y0, y), r.y1 = std::max(r.y1, y);
  }
  r.x0 = std::max(r.x0, 0), r.y0 = std::max(r.y0, 0), r.x1 = std::min(r.x1, w - 1), r.y1 = std::min(r.y1, h - 1);
  if (cx - r.x0 > kMaxExtent) r.x0 = 0;
  if (cy - r.y0 > kMaxExtent) r.y0 = 0;
  if (r.x1 - cx > kMaxExtent) r.x1 = w - 1;
  if (r.y1 - cy > kMaxExtent) r.y1 = h - 1;
  return r;
}

}  // namespace

const char* OccupancyRuleName(OccupancyRule rule) {
  return rule == OccupancyRule::kFootprint ? "footprint" : "centre";
}

Eigen::AlignedBox3d ReferenceVolume() {
  return {Eigen::Vector3d(-1.035, -0.535, -1.40), Eigen::Vector3d(1.035, 0.535, 0.0)};
}

void HullOptions::Check() const {
  if (!(voxel_size > 0.001 && voxel_size <= 0.2))
    throw OptionsError("voxel_size", fmt::format("must be in (0.001, 0.2] m, got {}", voxel_size));
  if (volume) {
    if (!volume->min().allFinite() || !volume->max().allFinite() ||
        (volume->max().array() <= volume->min().array()).any())
      throw OptionsError("volume", "min corner must be below the max corner on every axis");
    const Eigen::Vector3d cells = volume->sizes() / voxel_size;
    if (cells.prod() > 2.0e9)
      throw OptionsError("voxel_size", fmt::format("{:.0f} voxels is too many (> 2e9)", cells.prod()));
  }
  if (min_agree < 0) throw OptionsError("min_agree", "must be >= 0 (0 = all cameras)");
  if (min_views < 1) throw OptionsError("min_views", "must be >= 1");
  if (report_min_views < 0) throw OptionsError("report_min_views", "must be >= 0");
  if (threads < 1 || threads > 64) throw OptionsError("threads", "must be in [1, 64]");
  if (!std::isfinite(roi_margin)) throw OptionsError("roi_margin", "must be finite");
}

VoxelGrid VoxelGrid::Covering(const Eigen::AlignedBox3d& box, double voxel_size) {
  VoxelGrid grid;
  grid.origin = box.min();
  grid.voxel_size = voxel_size;
  const Eigen::Vector3d n = (box.sizes() / voxel_size).array() - 1e-9;
  grid.nx = std::max(1, static_cast<int>(std::ceil(n.x())));
  grid.ny = std::max(1, static_cast<int>(std::ceil(n.y())));
  grid.nz = std::max(1, static_cast<int>(std::ceil(n.z())));
  return grid;
}

VoxelRange VoxelRange::FromBox(const VoxelGrid& grid, const Eigen::AlignedBox3d& box) {
  VoxelRange r;
  const int dims[3] = {grid.nx, grid.ny, grid.nz};
  for (int a = 0; a < 3; ++a) {
    // centre (i + 0.5) * s + origin in [min, max]
    const double lo = (box.min()[a] - grid.origin[a]) / grid.voxel_size - 0.5;
    const double hi = (box.max()[a] - grid.origin[a]) / grid.voxel_size - 0.5;
    r.lo[a] = std::clamp(static_cast<int>(std::ceil(lo)), 0, dims[a]);
    r.hi[a] = std::clamp(static_cast<int>(std::floor(hi)) + 1, 0, dims[a]);
  }
  return r;
}

std::int32_t PixelIndexOf(const CameraModel& camera, const Eigen::Vector3d& point_in_world) {
  const std::optional<Eigen::Vector2d> pixel = camera.Project(point_in_world);
  if (!pixel || !pixel->allFinite() || !camera.InImage(*pixel)) return -1;
  const int col = static_cast<int>(std::floor(pixel->x() + 0.5));
  const int row = static_cast<int>(std::floor(pixel->y() + 0.5));
  const int w = camera.intrinsics.width;
  if (col < 0 || col >= w || row < 0 || row >= camera.intrinsics.height) return -1;
  return row * w + col;
}

std::optional<PixelRect> FootprintOf(const CameraModel& camera, const VoxelGrid& grid, int i, int j, int k) {
  const std::int32_t p = PixelIndexOf(camera, grid.Centre(i, j, k));
  if (p < 0) return std::nullopt;
  std::optional<Eigen::Vector2d> corners[8];
  const std::optional<Eigen::Vector2d>* refs[8];
  for (int n = 0; n < 8; ++n) {
    corners[n] = camera.Project(grid.Corner(i + (n & 1), j + ((n >> 1) & 1), k + (n >> 2)));
    refs[n] = &corners[n];
  }
  const int w = camera.intrinsics.width;
  return FootprintFrom(camera, p % w, p / w, refs);
}

cv::Mat FieldRows(const cv::Mat& frame, Field field) {
  if (field == Field::kFrame) return frame;
  const int offset = field == Field::kTop ? 0 : 1;
  const int rows = (frame.rows - offset + 1) / 2;
  cv::Mat out(rows, frame.cols, frame.type());
  for (int r = 0; r < rows; ++r) frame.row(2 * r + offset).copyTo(out.row(r));
  return out;
}

// One camera's silhouette prepared for a frame: the mask as bits (read per voxel) and an
// integral image of its inside pixels over their bounding box only (zero outside it).
struct Carver::CameraFrame {
  const std::uint8_t* bits = nullptr;  // inside pixels, bit p % 8 of byte p / 8 for pixel index p
  int width = 0, height = 0;
  const std::int32_t* sum = nullptr;   // (box width + 1) x (box height + 1)
  std::size_t stride = 0;
  PixelRect box;                       // inside pixels' bounding box; empty: none

  // Inside pixels in [x0, x1] x [y0, y1].
  std::int64_t Sum(int x0, int y0, int x1, int y1) const {
    x0 = std::max(x0, box.x0), y0 = std::max(y0, box.y0), x1 = std::min(x1, box.x1), y1 = std::min(y1, box.y1);
    if (x1 < x0 || y1 < y0) return 0;
    const std::int32_t* top = sum + static_cast<std::size_t>(y0 - box.y0) * stride;
    const std::int32_t* bottom = sum + static_cast<std::size_t>(y1 - box.y0 + 1) * stride;
    const int a = x0 - box.x0, b = x1 - box.x0 + 1;
    return static_cast<std::int64_t>(bottom[b]) - bottom[a] - top[b] + top[a];
  }
};

struct Carver::Frame {
  std::vector<CameraFrame> cams;
  VoxelRange roi;
};

Carver::Carver(const Rig& rig, const HullOptions& options) : options_(options) {
  options_.Check();
  for (const std::string& name : options_.exclude_cameras)
    if (!rig.Find(name)) throw OptionsError("exclude_cameras", fmt::format("camera '{}' is not in the rig", name));
  for (const auto& [name, field] : options_.camera_fields)
    if (!rig.Find(name)) throw OptionsError("camera_fields", fmt::format("camera '{}' is not in the rig", name));
  for (std::size_t i = 0; i < rig.cameras.size(); ++i) {
    const CameraModel& cam = rig.cameras[i];
    if (std::find(options_.exclude_cameras.begin(), options_.exclude_cameras.end(), cam.name) !=
        options_.exclude_cameras.end())
      continue;
    if (cam.intrinsics.width > 32767 || cam.intrinsics.height > 32767)
      throw OptionsError("rig", fmt::format("camera '{}': image larger than 32767 pixels", cam.name));
    const auto own = options_.camera_fields.find(cam.name);
    cameras_.push_back(cam.ForField(own != options_.camera_fields.end() ? own->second : options_.field));
    rig_indices_.push_back(static_cast<int>(i));
  }
  const int n_cams = static_cast<int>(cameras_.size());
  if (n_cams == 0) throw OptionsError("exclude_cameras", "no camera left to carve with");
  if (n_cams > 255) throw OptionsError("rig", "more than 255 cameras");
  const int min_agree = options_.min_agree == 0 ? n_cams : options_.min_agree;
  if (min_agree > n_cams)
    throw OptionsError("min_agree", fmt::format("{} is more than the {} cameras used", min_agree, n_cams));
  if (options_.min_views > n_cams)
    throw OptionsError("min_views", fmt::format("{} is more than the {} cameras used", options_.min_views, n_cams));
  allowed_rejections_ = n_cams - min_agree;
  const bool footprint = options_.rule == OccupancyRule::kFootprint;
  pool_ = std::make_unique<WorkerPool>(options_.threads);

  grid_ = VoxelGrid::Covering(options_.volume ? *options_.volume : rig.volume ? *rig.volume : ReferenceVolume(),
                              options_.voxel_size);
  pnx_ = RoundUp(grid_.nx, kTopSide);
  pny_ = RoundUp(grid_.ny, kTopSide);
  pnz_ = RoundUp(grid_.nz, kTopSide);
  for (int l = 0; l < kLevels; ++l) {
    const int side = kLeafSide << l;
    level_dims_[l][0] = pnx_ / side;
    level_dims_[l][1] = pny_ / side;
    level_dims_[l][2] = pnz_ / side;
  }
  const int* d0 = level_dims_[0];
  const int n_leaves = d0[0] * d0[1] * d0[2];
  const std::size_t n_padded = static_cast<std::size_t>(n_leaves) * 64;
  lut_.assign(n_cams, std::vector<std::uint16_t>(n_padded, kNotSeen));
  wide_.assign(static_cast<std::size_t>(n_leaves) * n_cams, -1);
  std::mutex wide_mutex;
  if (footprint) footprint_.assign(n_cams, std::vector<std::array<std::uint8_t, 4>>(n_padded));
  eligible_.assign(n_leaves, 0);
  views_.assign(grid_.size(), 0);
  nodes_.resize(kLevels);
  node_eligibility_.resize(kLevels);
  nodes_[0].resize(static_cast<std::size_t>(n_leaves) * n_cams);
  node_eligibility_[0].assign(n_leaves, 0);

  // Tables and leaf rectangles, leaves shared out to the threads.
  pool_->Run(n_leaves, [&](int leaf, int) {
    const int bx = leaf % d0[0], by = (leaf / d0[0]) % d0[1], bz = leaf / (d0[0] * d0[1]);
    const std::size_t base = static_cast<std::size_t>(leaf) * 64;
    thread_local std::vector<std::int32_t> pixels;  // [c * 64 + l]: PixelIndexOf, -1 unseen
    pixels.assign(static_cast<std::size_t>(n_cams) * 64, -1);
    int n_eligible = 0;
    for (int l = 0; l < 64; ++l) {
      const int i = bx * 4 + (l & 3), j = by * 4 + ((l >> 2) & 3), k = bz * 4 + (l >> 4);
      if (i >= grid_.nx || j >= grid_.ny || k >= grid_.nz) continue;
      const Eigen::Vector3d centre = grid_.Centre(i, j, k);
      int seen = 0;
      for (int c = 0; c < n_cams; ++c) {
        const std::int32_t p = PixelIndexOf(cameras_[c], centre);
        pixels[static_cast<std::size_t>(c) * 64 + l] = p;
        seen += p >= 0;
      }
      views_[grid_.Index(i, j, k)] = static_cast<std::uint8_t>(seen);
      if (seen >= options_.min_views) {
        eligible_[leaf] |= std::uint64_t{1} << l;
        ++n_eligible;
      }
    }
    node_eligibility_[0][leaf] = n_eligible == 0 ? 0 : n_eligible == 64 ? 1 : 2;
    // Footprints: the leaf's 5^3 grid points projected once per camera (the same Project
    // calls FootprintOf makes, so the tables equal it exactly).
    std::optional<Eigen::Vector2d> corners[125];
    for (int c = 0; c < n_cams; ++c) {
      Node& node = nodes_[0][static_cast<std::size_t>(leaf) * n_cams + c];
      const int w = cameras_[c].intrinsics.width;
      if (footprint && n_eligible > 0)
        for (int n = 0; n < 125; ++n)
          corners[n] = cameras_[c].Project(grid_.Corner(bx * 4 + n % 5, by * 4 + (n / 5) % 5, bz * 4 + n / 25));
      int visible = 0;
      int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
      int fx0 = 1 << 30, fy0 = 1 << 30, fx1 = -1, fy1 = -1;
      const std::int32_t* leaf_pixels = pixels.data() + static_cast<std::size_t>(c) * 64;
      for (int l = 0; l < 64; ++l) {
        const std::int32_t p = leaf_pixels[l];
        if (!((eligible_[leaf] >> l) & 1) || p < 0) continue;
        ++visible;
        const int x = p % w, y = p / w;
        x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
        if (!footprint) continue;
        const int li = l & 3, lj = (l >> 2) & 3, lk = l >> 4;
        const std::optional<Eigen::Vector2d>* refs[8];
        for (int n = 0; n < 8; ++n)
          refs[n] = &corners[(lk + (n >> 2)) * 25 + (lj + ((n >> 1) & 1)) * 5 + li + (n & 1)];
        const PixelRect r = FootprintFrom(cameras_[c], x, y, refs);
        footprint_[c][base + l] = {static_cast<std::uint8_t>(std::min(x - r.x0, 255)),
                                   static_cast<std::uint8_t>(std::min(y - r.y0, 255)),
                                   static_cast<std::uint8_t>(std::min(r.x1 - x, 255)),
                                   static_cast<std::uint8_t>(std::min(r.y1 - y, 255))};
        fx0 = std::min(fx0, r.x0), fx1 = std::max(fx1, r.x1), fy0 = std::min(fy0, r.y0), fy1 = std::max(fy1, r.y1);
      }
      if (visible == 0) continue;
      // Pixels as 8-bit offsets (dx, dy) from the rectangle's corner when it spans at most
      // 255 x 255 pixels (every leaf but those right in front of a camera), else full
      // indices in wide_lut_.
      if (x1 - x0 < 255 && y1 - y0 < 255) {
        for (int l = 0; l < 64; ++l) {
          const std::int32_t p = leaf_pixels[l];
          if (!((eligible_[leaf] >> l) & 1) || p < 0) continue;
          lut_[c][base + l] = static_cast<std::uint16_t>((p / w - y0) << 8 | (p % w - x0));
        }
      } else {
        std::lock_guard<std::mutex> lock(wide_mutex);
        wide_[static_cast<std::size_t>(leaf) * n_cams + c] = static_cast<std::int32_t>(wide_lut_.size());
        for (int l = 0; l < 64; ++l) wide_lut_.push_back((eligible_[leaf] >> l) & 1 ? leaf_pixels[l] : -1);
      }
      if (!footprint) fx0 = x0, fy0 = y0, fx1 = x1, fy1 = y1;
      node.vis = visible == n_eligible ? kAll : kPartial;
      node.x0 = static_cast<std::int16_t>(x0), node.y0 = static_cast<std::int16_t>(y0);
      node.x1 = static_cast<std::int16_t>(x1), node.y1 = static_cast<std::int16_t>(y1);
      node.fx0 = static_cast<std::int16_t>(fx0), node.fy0 = static_cast<std::int16_t>(fy0);
      node.fx1 = static_cast<std::int16_t>(fx1), node.fy1 = static_cast<std::int16_t>(fy1);
    }
  });

  // Coarser levels: union of the 8 children (children without eligible voxels ignored).
  for (int lev = 1; lev < kLevels; ++lev) {
    const int* d = level_dims_[lev];
    const int* dc = level_dims_[lev - 1];
    const int n_blocks = d[0] * d[1] * d[2];
    nodes_[lev].resize(static_cast<std::size_t>(n_blocks) * n_cams);
    node_eligibility_[lev].assign(n_blocks, 0);
    for (int b = 0; b < n_blocks; ++b) {
      const int bx = b % d[0], by = (b / d[0]) % d[1], bz = b / (d[0] * d[1]);
      int n_none = 0, n_all = 0, n_children = 0;
      for (int ch = 0; ch < 8; ++ch) {
        const int cb = ((bz * 2 + (ch >> 2)) * dc[1] + by * 2 + ((ch >> 1) & 1)) * dc[0] + bx * 2 + (ch & 1);
        const std::uint8_t e = node_eligibility_[lev - 1][cb];
        n_none += e == 0, n_all += e == 1;
        if (e == 0) continue;
        ++n_children;
        for (int c = 0; c < n_cams; ++c) {
          const Node& child = nodes_[lev - 1][static_cast<std::size_t>(cb) * n_cams + c];
          Node& node = nodes_[lev][static_cast<std::size_t>(b) * n_cams + c];
          if (child.vis == kNone) continue;
          if (node.x1 < node.x0) {  // first visible child
            node = child;
          } else {
            node.x0 = std::min(node.x0, child.x0), node.y0 = std::min(node.y0, child.y0);
            node.x1 = std::max(node.x1, child.x1), node.y1 = std::max(node.y1, child.y1);
            node.fx0 = std::min(node.fx0, child.fx0), node.fy0 = std::min(node.fy0, child.fy0);
            node.fx1 = std::max(node.fx1, child.fx1), node.fy1 = std::max(node.fy1, child.fy1);
          }
          node.vis = kPartial;  // kAll or kPartial: decided below
        }
      }
      node_eligibility_[lev][b] = n_none == 8 ? 0 : n_all == 8 ? 1 : 2;
      // A camera that saw no child before a visible one must not end as kAll.
      for (int c = 0; c < n_cams && n_children > 0; ++c) {
        Node& node = nodes_[lev][static_cast<std::size_t>(b) * n_cams + c];
        if (node.vis == kNone) continue;
        bool every = true;
        for (int ch = 0; ch < 8 && every; ++ch) {
          const int cb = ((bz * 2 + (ch >> 2)) * dc[1] + by * 2 + ((ch >> 1) & 1)) * dc[0] + bx * 2 + (ch & 1);
          if (node_eligibility_[lev - 1][cb] == 0) continue;
          every = nodes_[lev - 1][static_cast<std::size_t>(cb) * n_cams + c].vis == kAll;
        }
        node.vis = every ? kAll : kPartial;
      }
    }
  }
}

Carver::~Carver() = default;

std::size_t Carver::table_bytes() const {
  std::size_t bytes = eligible_.size() * sizeof(std::uint64_t) + views_.size();
  for (const auto& t : lut_) bytes += t.size() * sizeof(std::uint16_t);
  bytes += wide_.size() * sizeof(std::int32_t) + wide_lut_.size() * sizeof(std::int32_t);
  for (const auto& t : footprint_) bytes += t.size() * sizeof(t[0]);
  for (const auto& n : nodes_) bytes += n.size() * sizeof(Node);
  for (const auto& n : node_eligibility_) bytes += n.size();
  return bytes;
}

void Carver::CarveNode(const Frame& frame, int level, int bx, int by, int bz, int rejections,
                       const int* active, int n_active, std::uint8_t* out, CarveStats& stats) const {
  const int side = kLeafSide << level;
  const Eigen::Vector3i lo(bx * side, by * side, bz * side);
  const Eigen::Vector3i hi = lo.array() + side;
  const Eigen::Vector3i clo = lo.cwiseMax(frame.roi.lo), chi = hi.cwiseMin(frame.roi.hi);
  if ((chi.array() <= clo.array()).any()) return;
  const int* d = level_dims_[level];
  const int block = (bz * d[1] + by) * d[0] + bx;
  const std::uint8_t eligibility = node_eligibility_[level][block];
  if (eligibility == 0) return;
  ++stats.blocks_visited;

  const bool footprint = options_.rule == OccupancyRule::kFootprint;
  const int n_cams = static_cast<int>(cameras_.size());
  int still[256];
  float inside[256];  // fraction of the still camera's centre rectangle inside its silhouette
  int n_still = 0;
  // Undecided cameras sorted by that fraction, the most rejecting first: voxels they
  // reject are not looked up in the others.
  auto keep_undecided = [&](int c, float fraction) {
    int at = n_still++;
    for (; at > 0 && inside[at - 1] > fraction; --at) still[at] = still[at - 1], inside[at] = inside[at - 1];
    still[at] = c, inside[at] = fraction;
  };
  for (int a = 0; a < n_active; ++a) {
    const int c = active[a];
    const Node& node = nodes_[level][static_cast<std::size_t>(block) * n_cams + c];
    if (node.vis == kNone) continue;
    const CameraFrame& cam = frame.cams[c];
    ++stats.rect_tests;
    // Every pixel the block's voxels read is outside: each seen voxel rejected.
    const std::int64_t read = cam.Sum(node.fx0, node.fy0, node.fx1, node.fy1);
    if (read == 0) {
      if (node.vis == kAll && ++rejections > allowed_rejections_) return;
      if (node.vis != kAll) keep_undecided(c, 0.0f);
      continue;
    }
    // Every centre pixel inside: each seen voxel accepted.
    const std::int64_t area = static_cast<std::int64_t>(node.x1 - node.x0 + 1) * (node.y1 - node.y0 + 1);
    if (footprint) ++stats.rect_tests;
    const std::int64_t centres = footprint ? cam.Sum(node.x0, node.y0, node.x1, node.y1) : read;
    if (centres == area) continue;
    keep_undecided(c, static_cast<float>(centres) / static_cast<float>(area));
  }

  const int* d0 = level_dims_[0];
  if (n_still == 0) {  // decided: keep every eligible voxel of the block within the ROI
    stats.kept = stats.kept.Union(VoxelRange{clo, chi});
    for (int k = clo.z(); k < chi.z(); ++k)
      for (int j = clo.y(); j < chi.y(); ++j) {
        std::uint8_t* row = out + grid_.Index(0, j, k);
        if (eligibility == 1) {
          std::fill(row + clo.x(), row + chi.x(), std::uint8_t{1});
          continue;
        }
        for (int i = clo.x(); i < chi.x(); ++i) {
          const std::size_t leaf = (static_cast<std::size_t>(k >> 2) * d0[1] + (j >> 2)) * d0[0] + (i >> 2);
          row[i] = (eligible_[leaf] >> ((i & 3) + 4 * (j & 3) + 16 * (k & 3))) & 1;
        }
      }
    return;
  }
  if (level > 0) {
    for (int ch = 0; ch < 8; ++ch)
      CarveNode(frame, level - 1, bx * 2 + (ch & 1), by * 2 + ((ch >> 1) & 1), bz * 2 + (ch >> 2), rejections,
                still, n_still, out, stats);
    return;
  }
  // Leaf: the 64 voxels as bits (bit l = voxel l of the leaf), cameras outermost so that
  // each reads one table column and one mask; a voxel's bit is cleared at the rejection
  // that makes it fail, and later cameras only visit the voxels still alive.
  const std::size_t base = static_cast<std::size_t>(block) * 64;
  std::uint64_t alive = eligible_[block];
  if (!(clo == lo && chi == hi))
    for (int l = 0; l < 64; ++l) {
      const int i = lo.x() + (l & 3), j = lo.y() + ((l >> 2) & 3), k = lo.z() + (l >> 4);
      if (i < clo.x() || i >= chi.x() || j < clo.y() || j >= chi.y() || k < clo.z() || k >= chi.z())
        alive &= ~(std::uint64_t{1} << l);
    }
  std::uint8_t rejected[64];  // rejections beyond the block's, used only when some are allowed
  const bool counting = allowed_rejections_ > rejections;
  if (counting) std::fill(rejected, rejected + 64, static_cast<std::uint8_t>(rejections));
  std::uint64_t voxel_tests = 0, footprint_sums = 0;
  for (int a = 0; a < n_still && alive; ++a) {
    const int c = still[a];
    const CameraFrame& cam = frame.cams[c];
    // Voxel l, seen at pixel (x, y) = index p, is outside the centre pixel: rejected
    // unless (footprint rule) some pixel of its footprint is inside.
    auto rejects = [&](int l, std::int32_t p, int x, int y) {
      if ((cam.bits[p >> 3] >> (p & 7)) & 1) return false;
      if (!footprint) return true;
      ++footprint_sums;
      const std::array<std::uint8_t, 4>& e = footprint_[c][base + l];
      return cam.Sum(e[0] == kToBorder ? 0 : x - e[0], e[1] == kToBorder ? 0 : y - e[1],
                     e[2] == kToBorder ? cam.width - 1 : x + e[2], e[3] == kToBorder ? cam.height - 1 : y + e[3]) == 0;
    };
    auto reject = [&](int l) {
      if (!counting || ++rejected[l] > allowed_rejections_) alive &= ~(std::uint64_t{1} << l);
    };
    const std::int32_t wide = wide_[static_cast<std::size_t>(block) * n_cams + c];
    if (wide < 0) {
      const Node& node = nodes_[0][static_cast<std::size_t>(block) * n_cams + c];
      const std::uint16_t* codes = lut_[c].data() + base;
      const std::int32_t origin = node.y0 * cam.width + node.x0;
      for (std::uint64_t todo = alive; todo; todo &= todo - 1) {
        const int l = std::countr_zero(todo);
        const std::uint16_t code = codes[l];
        ++voxel_tests;
        if (code == kNotSeen) continue;
        const int dx = code & 0xFF, dy = code >> 8;
        if (rejects(l, origin + dy * cam.width + dx, node.x0 + dx, node.y0 + dy)) reject(l);
      }
    } else {
      const std::int32_t* pixels = wide_lut_.data() + wide;
      for (std::uint64_t todo = alive; todo; todo &= todo - 1) {
        const int l = std::countr_zero(todo);
        const std::int32_t p = pixels[l];
        ++voxel_tests;
        if (p >= 0 && rejects(l, p, p % cam.width, p / cam.width)) reject(l);
      }
    }
  }
  for (std::uint64_t todo = alive; todo; todo &= todo - 1) {
    const int l = std::countr_zero(todo);
    out[grid_.Index(lo.x() + (l & 3), lo.y() + ((l >> 2) & 3), lo.z() + (l >> 4))] = 1;
  }
  if (alive) stats.kept = stats.kept.Union(VoxelRange{clo, chi});
  stats.voxel_tests += voxel_tests;
  stats.footprint_sums += footprint_sums;
}

Occupancy Carver::Carve(const std::vector<cv::Mat>& silhouettes, const VoxelRange& roi, CarveStats* stats) const {
  Occupancy out;
  CarveInto(silhouettes, roi, out, stats);
  return out;
}

void Carver::CarveInto(const std::vector<cv::Mat>& silhouettes, const VoxelRange& roi, Occupancy& out,
                       CarveStats* stats) const {
  const int n_cams = static_cast<int>(cameras_.size());
  if (static_cast<int>(silhouettes.size()) != n_cams)
    throw InputError("", "silhouettes", fmt::format("{} silhouettes for {} cameras", silhouettes.size(), n_cams));
  for (int c = 0; c < n_cams; ++c) {
    const cv::Mat& m = silhouettes[c];
    const Intrinsics& in = cameras_[c].intrinsics;
    if (m.empty()) throw InputError("", cameras_[c].name, "silhouette missing");
    if (m.type() != CV_8UC1)
      throw InputError("", cameras_[c].name, "silhouette must be 8-bit single channel");
    if (m.cols != in.width || m.rows != in.height)
      throw InputError("", cameras_[c].name,
                       fmt::format("silhouette is {}x{}, the camera{} is {}x{}", m.cols, m.rows,
                                   options_.field == Field::kFrame ? "" : "'s field", in.width, in.height));
  }
  std::lock_guard<std::mutex> lock(scratch_mutex_);
  binary_.resize(n_cams);
  integral_.resize(n_cams);
  continuous_.resize(n_cams);
  column_or_.resize(n_cams);
  bits_.resize(n_cams);
  Frame frame;
  frame.roi = roi;
  frame.cams.resize(n_cams);
  out.resize(grid_.size());

  // Per camera: the inside pixels' bounding box (rows OR-ed: any byte >= 128 sets bit 7),
  // the mask packed to one bit per pixel (8x less memory for the per-voxel reads to
  // miss in), and a 0/1 integral image over the box only.
  auto prepare = [&](int c) {
    const cv::Mat& sil = silhouettes[c].isContinuous() ? silhouettes[c] : (continuous_[c] = silhouettes[c].clone());
    CameraFrame& cam = frame.cams[c];
    const std::size_t n_pixels = sil.total();
    std::vector<std::uint8_t>& bits = bits_[c];
    bits.assign((n_pixels + 7) / 8, 0);
    cam.bits = bits.data();
    cam.width = sil.cols;
    cam.height = sil.rows;
    std::vector<std::uint8_t>& column = column_or_[c];
    column.assign(sil.cols, 0);
    int y0 = -1, y1 = -1;
    for (int y = 0; y < sil.rows; ++y) {
      const std::uint8_t* row = sil.ptr<std::uint8_t>(y);
      if (!AnyHighBit(row, sil.cols)) continue;
      if (y0 < 0) y0 = y;
      y1 = y;
      OrInto(column.data(), row, sil.cols);
    }
    cam.box = PixelRect{};
    if (y0 < 0) return;
    int x0 = 0, x1 = sil.cols - 1;
    while (!(column[x0] & 0x80)) ++x0;
    while (!(column[x1] & 0x80)) --x1;
    cam.box = PixelRect{x0, y0, x1, y1};
    const std::uint8_t* mask = sil.ptr<std::uint8_t>();
    const std::size_t end = static_cast<std::size_t>(y1 + 1) * sil.cols;
    std::size_t byte = static_cast<std::size_t>(y0) * sil.cols / 8;
    for (; byte * 8 + 8 <= end; ++byte) {  // bit 7 of each of 8 pixels gathered into one byte
      std::uint64_t w;
      std::memcpy(&w, mask + byte * 8, 8);
      bits[byte] = static_cast<std::uint8_t>(((w & 0x8080808080808080ull) * 0x0002040810204081ull) >> 56);
    }
    for (std::size_t p = byte * 8; p < end; ++p) bits[p / 8] |= static_cast<std::uint8_t>((mask[p] >> 7) << (p % 8));
    cv::threshold(sil(cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1)), binary_[c], 127, 1, cv::THRESH_BINARY);
    cv::integral(binary_[c], integral_[c], CV_32S);
    cam.sum = integral_[c].ptr<std::int32_t>();
    cam.stride = integral_[c].step1();
  };

  const int* d = level_dims_[kLevels - 1];
  const int n_top = roi.Empty() ? 0 : d[0] * d[1] * d[2];
  int all[256];
  for (int c = 0; c < n_cams; ++c) all[c] = c;
  // Job 1: prepare the cameras and clear the output (in slices); job 2: the top blocks.
  const int n_slices = 8;
  const WorkerPool::Task prepare_or_clear = [&](int task, int) {
    if (task < n_cams) return prepare(task);
    const std::size_t n = out.size(), s = static_cast<std::size_t>(task - n_cams);
    std::memset(out.data() + n * s / n_slices, 0, n * (s + 1) / n_slices - n * s / n_slices);
  };
  pool_->Run(n_cams + n_slices, prepare_or_clear);
  std::vector<CarveStats> slot_stats(pool_->slots());
  const WorkerPool::Task carve_block = [&](int b, int slot) {
    CarveNode(frame, kLevels - 1, b % d[0], (b / d[0]) % d[1], b / (d[0] * d[1]), 0, all, n_cams, out.data(),
              slot_stats[slot]);
  };
  pool_->Run(n_top, carve_block);
  CarveStats total;
  for (const CarveStats& local : slot_stats) {
    total.blocks_visited += local.blocks_visited;
    total.rect_tests += local.rect_tests;
    total.voxel_tests += local.voxel_tests;
    total.footprint_sums += local.footprint_sums;
    total.kept = total.kept.Union(local.kept);
  }
  if (stats) *stats = total;
}

Occupancy NaiveCarve(const std::vector<CameraModel>& cameras, const VoxelGrid& grid,
                     const std::vector<cv::Mat>& silhouettes, int allowed_rejections, int min_views,
                     const VoxelRange& roi, OccupancyRule rule) {
  Occupancy out(grid.size(), 0);
  const int n_cams = static_cast<int>(cameras.size());
  for (int k = roi.lo.z(); k < roi.hi.z(); ++k)
    for (int j = roi.lo.y(); j < roi.hi.y(); ++j)
      for (int i = roi.lo.x(); i < roi.hi.x(); ++i) {
        const Eigen::Vector3d centre = grid.Centre(i, j, k);
        int seen = 0, rejections = 0;
        for (int c = 0; c < n_cams; ++c) {
          const std::int32_t p = PixelIndexOf(cameras[c], centre);
          if (p < 0) continue;
          ++seen;
          const int w = cameras[c].intrinsics.width;
          if (silhouettes[c].ptr<std::uint8_t>(p / w)[p % w] >= 128) continue;
          if (rule == OccupancyRule::kFootprint) {
            const PixelRect r = *FootprintOf(cameras[c], grid, i, j, k);
            bool inside = false;
            for (int y = r.y0; y <= r.y1 && !inside; ++y)
              for (int x = r.x0; x <= r.x1 && !inside; ++x) inside = silhouettes[c].ptr<std::uint8_t>(y)[x] >= 128;
            if (inside) continue;
          }
          if (++rejections > allowed_rejections) break;
        }
        if (rejections <= allowed_rejections && seen >= min_views) out[grid.Index(i, j, k)] = 1;
      }
  return out;
}

}  // namespace swimcap::processing::hull
