#include "processing/hull/carver.h"

#include <algorithm>
#include <atomic>
#include <cmath>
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

enum Visibility : std::uint8_t { kNone = 0, kAll = 1, kPartial = 2 };

int RoundUp(int n, int m) { return (n + m - 1) / m * m; }

template <typename F>
void ParallelFor(int threads, int count, F&& body) {
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int i = next.fetch_add(1); i < count; i = next.fetch_add(1)) body(i);
  };
  const int n = std::max(1, std::min(threads, count));
  std::vector<std::thread> pool;
  pool.reserve(n - 1);
  for (int t = 1; t < n; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
}

}  // namespace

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

cv::Mat FieldRows(const cv::Mat& frame, Field field) {
  if (field == Field::kFrame) return frame;
  const int offset = field == Field::kTop ? 0 : 1;
  const int rows = (frame.rows - offset + 1) / 2;
  cv::Mat out(rows, frame.cols, frame.type());
  for (int r = 0; r < rows; ++r) frame.row(2 * r + offset).copyTo(out.row(r));
  return out;
}

struct Carver::Frame {
  std::vector<const std::uint8_t*> masks;   // 0/1, continuous
  std::vector<const std::int32_t*> sums;    // integral images (w + 1) x (h + 1)
  std::vector<int> sum_stride;
  VoxelRange roi;
};

Carver::Carver(const Rig& rig, const HullOptions& options) : options_(options) {
  options_.Check();
  for (const std::string& name : options_.exclude_cameras)
    if (!rig.Find(name)) throw OptionsError("exclude_cameras", fmt::format("camera '{}' is not in the rig", name));
  for (std::size_t i = 0; i < rig.cameras.size(); ++i) {
    const CameraModel& cam = rig.cameras[i];
    if (std::find(options_.exclude_cameras.begin(), options_.exclude_cameras.end(), cam.name) !=
        options_.exclude_cameras.end())
      continue;
    if (cam.intrinsics.width > 32767 || cam.intrinsics.height > 32767)
      throw OptionsError("rig", fmt::format("camera '{}': image larger than 32767 pixels", cam.name));
    cameras_.push_back(cam.ForField(options_.field));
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
  lut_.assign(n_cams, std::vector<std::int32_t>(n_padded, -1));
  eligible_.assign(n_padded, 0);
  views_.assign(grid_.size(), 0);
  nodes_.resize(kLevels);
  node_eligibility_.resize(kLevels);
  nodes_[0].resize(static_cast<std::size_t>(n_leaves) * n_cams);
  node_eligibility_[0].assign(n_leaves, 0);

  // Tables and leaf rectangles, leaves shared out to the threads.
  ParallelFor(options_.threads, n_leaves, [&](int leaf) {
    const int bx = leaf % d0[0], by = (leaf / d0[0]) % d0[1], bz = leaf / (d0[0] * d0[1]);
    const std::size_t base = static_cast<std::size_t>(leaf) * 64;
    int n_eligible = 0;
    for (int l = 0; l < 64; ++l) {
      const int i = bx * 4 + (l & 3), j = by * 4 + ((l >> 2) & 3), k = bz * 4 + (l >> 4);
      if (i >= grid_.nx || j >= grid_.ny || k >= grid_.nz) continue;
      const Eigen::Vector3d centre = grid_.Centre(i, j, k);
      int seen = 0;
      for (int c = 0; c < n_cams; ++c) {
        const std::int32_t p = PixelIndexOf(cameras_[c], centre);
        lut_[c][base + l] = p;
        seen += p >= 0;
      }
      views_[grid_.Index(i, j, k)] = static_cast<std::uint8_t>(seen);
      if (seen >= options_.min_views) {
        eligible_[base + l] = 1;
        ++n_eligible;
      }
    }
    node_eligibility_[0][leaf] = n_eligible == 0 ? 0 : n_eligible == 64 ? 1 : 2;
    for (int c = 0; c < n_cams; ++c) {
      Node& node = nodes_[0][static_cast<std::size_t>(leaf) * n_cams + c];
      const int w = cameras_[c].intrinsics.width;
      int visible = 0;
      int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
      for (int l = 0; l < 64; ++l) {
        const std::int32_t p = lut_[c][base + l];
        if (!eligible_[base + l] || p < 0) continue;
        ++visible;
        const int x = p % w, y = p / w;
        x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
      }
      if (visible == 0) continue;
      node.vis = visible == n_eligible ? kAll : kPartial;
      node.x0 = static_cast<std::int16_t>(x0), node.y0 = static_cast<std::int16_t>(y0);
      node.x1 = static_cast<std::int16_t>(x1), node.y1 = static_cast<std::int16_t>(y1);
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
            node.x0 = child.x0, node.y0 = child.y0, node.x1 = child.x1, node.y1 = child.y1;
          } else {
            node.x0 = std::min(node.x0, child.x0), node.y0 = std::min(node.y0, child.y0);
            node.x1 = std::max(node.x1, child.x1), node.y1 = std::max(node.y1, child.y1);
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

std::size_t Carver::table_bytes() const {
  std::size_t bytes = eligible_.size() + views_.size();
  for (const auto& t : lut_) bytes += t.size() * sizeof(std::int32_t);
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

  const int n_cams = static_cast<int>(cameras_.size());
  int still[256];
  int n_still = 0;
  for (int a = 0; a < n_active; ++a) {
    const int c = active[a];
    const Node& node = nodes_[level][static_cast<std::size_t>(block) * n_cams + c];
    if (node.vis == kNone) continue;
    const std::int32_t* s = frame.sums[c];
    const int st = frame.sum_stride[c];
    ++stats.rect_tests;
    const std::int64_t sum = static_cast<std::int64_t>(s[(node.y1 + 1) * st + node.x1 + 1]) -
                             s[node.y0 * st + node.x1 + 1] - s[(node.y1 + 1) * st + node.x0] +
                             s[node.y0 * st + node.x0];
    const std::int64_t area = static_cast<std::int64_t>(node.x1 - node.x0 + 1) * (node.y1 - node.y0 + 1);
    if (sum == area) continue;  // every voxel here lands inside: accepted by this camera
    if (sum == 0 && node.vis == kAll) {
      if (++rejections > allowed_rejections_) return;
      continue;
    }
    still[n_still++] = c;
  }

  const int* d0 = level_dims_[0];
  if (n_still == 0) {  // decided: keep every eligible voxel of the block within the ROI
    for (int k = clo.z(); k < chi.z(); ++k)
      for (int j = clo.y(); j < chi.y(); ++j) {
        std::uint8_t* row = out + grid_.Index(0, j, k);
        if (eligibility == 1) {
          std::fill(row + clo.x(), row + chi.x(), std::uint8_t{1});
          continue;
        }
        for (int i = clo.x(); i < chi.x(); ++i) {
          const std::size_t leaf = (static_cast<std::size_t>(k >> 2) * d0[1] + (j >> 2)) * d0[0] + (i >> 2);
          row[i] = eligible_[leaf * 64 + (i & 3) + 4 * (j & 3) + 16 * (k & 3)];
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
  // Leaf: per voxel, early exit at the rejection that makes it fail.
  const std::size_t base = static_cast<std::size_t>(block) * 64;
  for (int l = 0; l < 64; ++l) {
    const int i = lo.x() + (l & 3), j = lo.y() + ((l >> 2) & 3), k = lo.z() + (l >> 4);
    if (i < clo.x() || i >= chi.x() || j < clo.y() || j >= chi.y() || k < clo.z() || k >= chi.z()) continue;
    if (!eligible_[base + l]) continue;
    int r = rejections;
    bool keep = true;
    for (int a = 0; a < n_still; ++a) {
      const int c = still[a];
      const std::int32_t p = lut_[c][base + l];
      ++stats.voxel_tests;
      if (p >= 0 && frame.masks[c][p] == 0 && ++r > allowed_rejections_) {
        keep = false;
        break;
      }
    }
    if (keep) out[grid_.Index(i, j, k)] = 1;
  }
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
  Frame frame;
  frame.roi = roi;
  frame.masks.resize(n_cams);
  frame.sums.resize(n_cams);
  frame.sum_stride.resize(n_cams);
  out.assign(grid_.size(), 0);
  ParallelFor(options_.threads, n_cams, [&](int c) {
    cv::threshold(silhouettes[c], binary_[c], 127, 1, cv::THRESH_BINARY);
    cv::integral(binary_[c], integral_[c], CV_32S);
  });
  for (int c = 0; c < n_cams; ++c) {
    frame.masks[c] = binary_[c].ptr<std::uint8_t>();
    frame.sums[c] = integral_[c].ptr<std::int32_t>();
    frame.sum_stride[c] = integral_[c].cols;
  }
  if (roi.Empty()) return;
  const int* d = level_dims_[kLevels - 1];
  const int n_top = d[0] * d[1] * d[2];
  int all[256];
  for (int c = 0; c < n_cams; ++c) all[c] = c;
  std::mutex stats_mutex;
  CarveStats total;
  std::atomic<int> next{0};
  auto worker = [&] {
    CarveStats local;
    for (int b = next.fetch_add(1); b < n_top; b = next.fetch_add(1))
      CarveNode(frame, kLevels - 1, b % d[0], (b / d[0]) % d[1], b / (d[0] * d[1]), 0, all, n_cams, out.data(),
                local);
    std::lock_guard<std::mutex> l(stats_mutex);
    total.blocks_visited += local.blocks_visited;
    total.rect_tests += local.rect_tests;
    total.voxel_tests += local.voxel_tests;
  };
  const int n_threads = std::min(options_.threads, n_top);
  std::vector<std::thread> pool;
  for (int t = 1; t < n_threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  if (stats) *stats = total;
}

Occupancy NaiveCarve(const std::vector<CameraModel>& cameras, const VoxelGrid& grid,
                     const std::vector<cv::Mat>& silhouettes, int allowed_rejections, int min_views,
                     const VoxelRange& roi) {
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
          if (silhouettes[c].ptr<std::uint8_t>(p / w)[p % w] < 128 && ++rejections > allowed_rejections) break;
        }
        if (rejections <= allowed_rejections && seen >= min_views) out[grid.Index(i, j, k)] = 1;
      }
  return out;
}

}  // namespace swimcap::processing::hull
