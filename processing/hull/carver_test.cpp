// Carver: fast path == naive projection (bit-identical) under both occupancy rules,
// analytic shapes are contained (centre rule: every voxel centre deeper than half a pixel
// footprint; footprint rule: every voxel the shape enters deeper than a pixel footprint),
// bad input is refused with the camera named. Grids are kept coarse and the swimmer's
// masks are splatted (cheap approximate silhouettes: the fast and naive carvers only need
// the same masks) so that the test also runs under ASan and TSan in seconds.
#include "processing/hull/carver.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "capture/sim/raycast.h"
#include "capture/sim/rigs.h"
#include "processing/hull/hull_test_scenes.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::hull {
namespace {

using testing::RenderSilhouettes;

std::size_t Count(const Occupancy& occ) {
  std::size_t n = 0;
  for (auto v : occ) n += v;
  return n;
}

struct SwimmerScene {
  Rig rig = sim::Pool6Rig();
  body::PosedPrimitives solid = testing::SwimmerAt(Milliseconds(300));
  std::vector<cv::Mat> silhouettes = testing::SplatSilhouettes(rig.cameras, solid);  // rig order, full frames
};

// Around the swimmer (and well beyond it): the smaller grid most tests carve.
Eigen::AlignedBox3d SwimmerBox() {
  return Eigen::AlignedBox3d(Eigen::Vector3d(-1.035, -0.40, -1.05), Eigen::Vector3d(0.90, 0.40, -0.05));
}

const SwimmerScene& Swimmer() {
  static const SwimmerScene scene;
  return scene;
}

bool Within(const VoxelRange& range, int i, int j, int k) {
  return i >= range.lo.x() && i < range.hi.x() && j >= range.lo.y() && j < range.hi.y() && k >= range.lo.z() &&
         k < range.hi.z();
}

void ExpectIdentical(const HullOptions& options, bool use_roi = false) {
  const SwimmerScene& scene = Swimmer();
  const Carver carver(scene.rig, options);
  std::vector<cv::Mat> sils;
  for (int idx : carver.rig_indices()) sils.push_back(FieldRows(scene.silhouettes[idx], options.field));
  VoxelRange roi = VoxelRange::All(carver.grid());
  if (use_roi) roi = VoxelRange::FromBox(carver.grid(), Eigen::AlignedBox3d(Eigen::Vector3d(-0.5, -0.3, -0.6),
                                                                           Eigen::Vector3d(0.31, 0.2, -0.05)));
  CarveStats stats;
  const Occupancy fast = carver.Carve(sils, roi, &stats);
  const Occupancy naive = NaiveCarve(carver.cameras(), carver.grid(), sils, carver.allowed_rejections(),
                                     options.min_views, roi, options.rule);
  ASSERT_EQ(fast.size(), naive.size());
  std::size_t differ = 0, outside_kept = 0;
  const VoxelGrid& g = carver.grid();
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const std::size_t v = g.Index(i, j, k);
        differ += fast[v] != naive[v];
        outside_kept += fast[v] && !Within(stats.kept, i, j, k);
      }
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(outside_kept, 0u) << "CarveStats::kept must hold every kept voxel";
  EXPECT_GT(Count(fast), 200u) << "the swimmer's hull must not be empty";
  std::printf("fast == naive (%s rule): %zu voxels kept of %zu, %llu blocks, %llu rectangle sums, %llu voxel "
              "look-ups, %llu footprint sums\n",
              OccupancyRuleName(options.rule), Count(fast), fast.size(),
              static_cast<unsigned long long>(stats.blocks_visited), static_cast<unsigned long long>(stats.rect_tests),
              static_cast<unsigned long long>(stats.voxel_tests), static_cast<unsigned long long>(stats.footprint_sums));
}

TEST(HullCarver, FastPathEqualsNaiveOnSwimmer) {
  HullOptions options;  // the whole pool volume
  options.voxel_size = 0.04;
  ExpectIdentical(options);
}

TEST(HullCarver, FastPathEqualsNaiveWithOneRejectionAllowedAndRoi) {
  HullOptions options;
  options.voxel_size = 0.04;
  options.volume = SwimmerBox();
  options.min_agree = 5;
  options.min_views = 3;
  options.threads = 3;
  ExpectIdentical(options, /*use_roi=*/true);
}

TEST(HullCarver, FastPathEqualsNaiveFieldNativeAndExcluded) {
  HullOptions options;
  options.voxel_size = 0.04;
  options.volume = SwimmerBox();
  options.field = Field::kBottom;
  options.exclude_cameras = {"lat-3"};
  ExpectIdentical(options);
}

TEST(HullCarver, FastPathEqualsNaiveUnderTheFootprintRule) {
  HullOptions options;
  options.voxel_size = 0.05;
  options.volume = SwimmerBox();
  options.rule = OccupancyRule::kFootprint;
  ExpectIdentical(options);
  options.min_agree = 5;
  options.threads = 3;
  ExpectIdentical(options, /*use_roi=*/true);
}

// Big voxels right in front of a camera: leaves spanning more than 255 pixels keep full
// pixel indices; the result is still the naive one under both rules.
TEST(HullCarver, WideLeavesNearACameraEqualNaive) {
  const Rig rig = sim::Pool6Rig();
  const CameraModel& near = rig.cameras[0];
  const Eigen::Vector3d forward = near.cam_from_world.rotation.transpose().col(2);
  const Eigen::Vector3d centre = near.CentreInWorld() + 1.2 * forward;
  body::PosedPrimitives ball;
  ball.capsules.push_back({centre, centre + Eigen::Vector3d(0.2, 0.1, 0.0), 0.3, -1});
  const std::vector<cv::Mat> sils = testing::SplatSilhouettes(rig.cameras, ball);
  for (OccupancyRule rule : {OccupancyRule::kCentre, OccupancyRule::kFootprint}) {
    HullOptions options;
    options.voxel_size = 0.15;
    options.volume = Eigen::AlignedBox3d(centre.array() - 0.9, centre.array() + 0.9);
    options.rule = rule;
    options.min_agree = 5;
    const Carver carver(rig, options);
    EXPECT_GT(carver.wide_leaf_tables(), 0u);
    const Occupancy fast = carver.Carve(sils);
    const Occupancy naive = NaiveCarve(carver.cameras(), carver.grid(), sils, carver.allowed_rejections(),
                                       options.min_views, VoxelRange::All(carver.grid()), rule);
    EXPECT_TRUE(fast == naive) << OccupancyRuleName(rule);
    EXPECT_GT(Count(fast), 5u) << OccupancyRuleName(rule);
    std::printf("near camera %s (%s rule): %zu of %zu leaf tables wide, %zu voxels kept\n", near.name.c_str(),
                OccupancyRuleName(rule), carver.wide_leaf_tables(),
                carver.cameras().size() * carver.grid().size() / 64, Count(fast));
  }
}

// One Carver's worker threads reused over many frames (and frames with nothing inside):
// every carve equals the naive result of its masks.
TEST(HullCarver, RepeatedCarvesOnOneCarverEqualNaive) {
  const SwimmerScene& scene = Swimmer();
  HullOptions options;
  options.voxel_size = 0.06;
  options.volume = SwimmerBox();
  options.threads = 4;
  const Carver carver(scene.rig, options);
  std::vector<std::vector<cv::Mat>> sets(3);
  for (const cv::Mat& s : scene.silhouettes) {
    sets[0].push_back(s);
    sets[1].push_back(cv::Mat::zeros(s.size(), CV_8UC1));
    cv::Mat shifted = cv::Mat::zeros(s.size(), CV_8UC1);
    s(cv::Rect(0, 0, s.cols - 12, s.rows)).copyTo(shifted(cv::Rect(12, 0, s.cols - 12, s.rows)));
    sets[2].push_back(shifted);
  }
  std::vector<Occupancy> naive;
  for (const auto& set : sets)
    naive.push_back(NaiveCarve(carver.cameras(), carver.grid(), set, carver.allowed_rejections(), options.min_views,
                               VoxelRange::All(carver.grid())));
  EXPECT_GT(Count(naive[0]), 50u);
  EXPECT_EQ(Count(naive[1]), 0u);
  Occupancy out;
  for (int frame = 0; frame < 24; ++frame) {
    carver.CarveInto(sets[frame % 3], VoxelRange::All(carver.grid()), out);
    ASSERT_TRUE(out == naive[frame % 3]) << "frame " << frame;
  }
}

TEST(HullCarver, FootprintOfContainsTheCentrePixelAndTheCorners) {
  const Rig rig = sim::Pool6Rig();
  const VoxelGrid grid = VoxelGrid::Covering(ReferenceVolume(), 0.05);
  for (const CameraModel& cam : rig.cameras)
    for (int k = 0; k < grid.nz; k += 3)
      for (int j = 0; j < grid.ny; j += 3)
        for (int i = 0; i < grid.nx; i += 3) {
          const std::int32_t p = PixelIndexOf(cam, grid.Centre(i, j, k));
          const std::optional<PixelRect> r = FootprintOf(cam, grid, i, j, k);
          ASSERT_EQ(p >= 0, r.has_value());
          if (!r) continue;
          const int w = cam.intrinsics.width, x = p % w, y = p / w;
          EXPECT_TRUE(x >= r->x0 && x <= r->x1 && y >= r->y0 && y <= r->y1);
          EXPECT_GE(r->x0, 0);
          EXPECT_LE(r->x1, w - 1);
          // Every corner landing in the image lies in the rectangle (nearest pixel).
          for (int n = 0; n < 8; ++n) {
            const auto q = cam.Project(grid.Corner(i + (n & 1), j + ((n >> 1) & 1), k + (n >> 2)));
            if (!q || !cam.InImage(*q)) continue;
            const int cx = static_cast<int>(std::floor(q->x() + 0.5)), cy = static_cast<int>(std::floor(q->y() + 0.5));
            EXPECT_TRUE(cx >= r->x0 && cx <= r->x1 && cy >= r->y0 && cy <= r->y1) << cam.name;
          }
        }
}

TEST(HullCarver, NonContinuousSilhouettesAreAccepted) {
  const SwimmerScene& scene = Swimmer();
  HullOptions options;
  options.voxel_size = 0.05;
  const Carver carver(scene.rig, options);
  std::vector<cv::Mat> views;
  for (const cv::Mat& s : scene.silhouettes) {
    cv::Mat big(s.rows, s.cols + 16, CV_8UC1, cv::Scalar(0));
    s.copyTo(big(cv::Rect(8, 0, s.cols, s.rows)));
    views.push_back(big(cv::Rect(8, 0, s.cols, s.rows)));  // a view: rows 16 bytes apart
    ASSERT_FALSE(views.back().isContinuous());
  }
  EXPECT_TRUE(carver.Carve(views) == carver.Carve(scene.silhouettes));
}

// Shapes at the volume centre seen by all six pool cameras. Centre rule: every voxel
// whose centre lies inside the shape deeper than half a pixel footprint is kept.
// Footprint rule: a superset of the centre rule's hull, and every voxel holding a point
// of the shape deeper than one pixel footprint (sampled on a half-voxel lattice) is kept.
// The excess over the true shape is printed for both.
void CheckContains(const char* name, const body::PosedPrimitives& solid, const Rig& rig,
                   std::vector<testing::RayCache>& rays) {
  HullOptions options;
  options.voxel_size = 0.025;
  // The shape's box grown by 5 cm: room for the hull's excess (a few cm with 6 cameras).
  Eigen::AlignedBox3d volume = sim::Bounds(solid);
  volume.min().array() -= 0.05;
  volume.max().array() += 0.05;
  options.volume = volume;
  const Carver carver(rig, options);
  std::vector<cv::Mat> sils;
  for (std::size_t c = 0; c < rig.cameras.size(); ++c)
    sils.push_back(testing::RenderSilhouette(rig.cameras[c], solid, rays[c]));
  const Occupancy occ = carver.Carve(sils);
  HullOptions fp_options = options;
  fp_options.rule = OccupancyRule::kFootprint;
  const Occupancy fp = Carver(rig, fp_options).Carve(sils);
  // A pixel at the farthest camera, in metres at the shape.
  double pixel = 0;
  for (const CameraModel& cam : carver.cameras())
    pixel = std::max(pixel, ((cam.CentreInWorld() - Eigen::Vector3d(0, 0, -0.7)).norm() + 0.3) /
                                std::min(cam.intrinsics.fx, cam.intrinsics.fy));
  const double half_pixel = 0.5 * pixel;
  const VoxelGrid& g = carver.grid();
  std::size_t truth = 0, lost_deep = 0, lost_band = 0, kept = 0, fp_kept = 0, fp_not_superset = 0;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const std::size_t v = g.Index(i, j, k);
        const Eigen::Vector3d c = g.Centre(i, j, k);
        const bool in = solid.Contains(c);
        const bool occupied = occ[v] != 0;
        kept += occupied;
        fp_kept += fp[v] != 0;
        fp_not_superset += occupied && !fp[v];
        if (!in) continue;
        ++truth;
        if (occupied) continue;
        // Depth test: all 6 axis neighbours at half a pixel inside too.
        bool deep = true;
        for (int a = 0; a < 3 && deep; ++a)
          for (double s : {-1.0, 1.0}) deep = deep && solid.Contains(c + s * half_pixel * Eigen::Vector3d::Unit(a));
        (deep ? lost_deep : lost_band)++;
      }
  // Footprint rule: lattice points at half-voxel spacing; a point is deep when the cube of
  // half side one pixel around it (which holds the ball of that radius) is inside (the
  // shapes are convex).
  const int lx = 2 * g.nx + 1, ly = 2 * g.ny + 1, lz = 2 * g.nz + 1;
  std::vector<std::uint8_t> deep_point(static_cast<std::size_t>(lx) * ly * lz, 0);
  for (int k = 0; k < lz; ++k)
    for (int j = 0; j < ly; ++j)
      for (int i = 0; i < lx; ++i) {
        const Eigen::Vector3d q = g.origin + 0.5 * g.voxel_size * Eigen::Vector3d(i, j, k);
        bool deep = solid.Contains(q);
        for (int n = 0; n < 8 && deep; ++n)
          deep = solid.Contains(q + pixel * Eigen::Vector3d(n & 1 ? 1 : -1, n & 2 ? 1 : -1, n & 4 ? 1 : -1));
        deep_point[(static_cast<std::size_t>(k) * ly + j) * lx + i] = deep;
      }
  std::size_t entered = 0, fp_lost = 0;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        bool any = false;
        for (int n = 0; n < 27 && !any; ++n)
          any = deep_point[(static_cast<std::size_t>(2 * k + n / 9) * ly + 2 * j + (n / 3) % 3) * lx + 2 * i + n % 3];
        if (!any) continue;
        ++entered;
        fp_lost += !fp[g.Index(i, j, k)];
      }
  EXPECT_EQ(lost_deep, 0u) << name;
  EXPECT_LE(lost_band, truth / 100) << name;
  EXPECT_GE(kept, truth);
  EXPECT_EQ(fp_not_superset, 0u) << name;
  EXPECT_EQ(fp_lost, 0u) << name << ": footprint rule lost voxels the shape enters";
  EXPECT_GT(entered, truth) << name;
  std::printf("%s at 2.5 cm: true voxels %zu; centre rule: hull %zu voxels, excess over the true shape %.1f %% (the "
              "visual hull's over-approximation), true voxels carved within %.1f mm of the surface: %zu; footprint "
              "rule: hull %zu voxels (+%.1f %%), voxels the shape enters deeper than %.1f mm: %zu, all kept: %s\n",
              name, truth, kept, 100.0 * (double(kept) - double(truth)) / double(truth), half_pixel * 1e3, lost_band,
              fp_kept, 100.0 * (double(fp_kept) - double(truth)) / double(truth), pixel * 1e3, entered,
              fp_lost == 0 ? "yes" : "NO");
}

TEST(HullCarver, AnalyticShapesAreContained) {
  const Rig rig = sim::Pool6Rig();
  std::vector<testing::RayCache> rays(rig.cameras.begin(), rig.cameras.end());  // the shapes share most pixels
  body::PosedPrimitives sphere;
  sphere.capsules.push_back({Eigen::Vector3d(0.02, -0.01, -0.7), Eigen::Vector3d(0.02, -0.01, -0.7), 0.18, -1});
  CheckContains("sphere r=0.18", sphere, rig, rays);
  body::PosedPrimitives box;
  body::Box b;
  b.centre_in_world = Eigen::Vector3d(0, 0.01, -0.72);
  b.world_from_box = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, 0.2, 1).normalized()).toRotationMatrix();
  b.half_extents = Eigen::Vector3d(0.2, 0.12, 0.08);
  box.boxes.push_back(b);
  CheckContains("box 0.4x0.24x0.16", box, rig, rays);
  body::PosedPrimitives capsule;
  capsule.capsules.push_back({Eigen::Vector3d(-0.2, -0.1, -0.8), Eigen::Vector3d(0.18, 0.12, -0.6), 0.07, -1});
  CheckContains("capsule", capsule, rig, rays);
}

TEST(HullCarver, BadInputNamesTheCamera) {
  const Rig rig = sim::Pool6Rig();
  HullOptions options;
  options.voxel_size = 0.05;
  const Carver carver(rig, options);
  std::vector<cv::Mat> sils(6, cv::Mat(576, 720, CV_8UC1, cv::Scalar(255)));
  EXPECT_GT(Count(carver.Carve(sils)), 0u);
  auto wrong = sils;
  wrong[2] = cv::Mat(288, 720, CV_8UC1, cv::Scalar(255));
  try {
    (void)carver.Carve(wrong);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), rig.cameras[2].name);
    EXPECT_NE(std::string(e.what()).find("720x288"), std::string::npos) << e.what();
  }
  auto missing = sils;
  missing[4] = cv::Mat();
  EXPECT_THROW((void)carver.Carve(missing), InputError);
  EXPECT_THROW((void)carver.Carve(std::vector<cv::Mat>(sils.begin(), sils.begin() + 5)), InputError);
  auto colour = sils;
  colour[0] = cv::Mat(576, 720, CV_8UC3, cv::Scalar(255, 255, 255));
  EXPECT_THROW((void)carver.Carve(colour), InputError);
}

TEST(HullCarver, EmptySilhouetteEmptiesTheHullUnlessOneRejectionIsAllowed) {
  const SwimmerScene& scene = Swimmer();
  HullOptions options;
  options.voxel_size = 0.05;
  options.volume = SwimmerBox();
  std::vector<cv::Mat> sils;
  for (const cv::Mat& s : scene.silhouettes) sils.push_back(s.clone());
  sils[1].setTo(0);
  EXPECT_EQ(Count(Carver(scene.rig, options).Carve(sils)), 0u);
  options.min_agree = 5;
  EXPECT_GT(Count(Carver(scene.rig, options).Carve(sils)), 100u);
}

TEST(HullCarver, OptionsAreChecked) {
  const Rig rig = sim::Pool6Rig();
  auto bad = [&](auto set) {
    HullOptions o;
    o.voxel_size = 0.05;
    set(o);
    EXPECT_THROW(Carver(rig, o), OptionsError);
  };
  bad([](HullOptions& o) { o.voxel_size = 0; });
  bad([](HullOptions& o) { o.voxel_size = 0.5; });
  bad([](HullOptions& o) { o.min_agree = 7; });
  bad([](HullOptions& o) { o.min_views = 0; });
  bad([](HullOptions& o) { o.threads = 0; });
  bad([](HullOptions& o) { o.exclude_cameras = {"no-such-camera"}; });
  bad([](HullOptions& o) { o.volume = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, -1, 1)); });
  HullOptions defaults;
  EXPECT_NO_THROW(defaults.Check());
  EXPECT_EQ(defaults.voxel_size, 0.01);
}

TEST(HullCarver, GridAndRange) {
  const VoxelGrid g = VoxelGrid::Covering(ReferenceVolume(), 0.01);
  EXPECT_EQ(g.nx, 207);
  EXPECT_EQ(g.ny, 107);
  EXPECT_EQ(g.nz, 140);
  const VoxelRange r = VoxelRange::FromBox(g, Eigen::AlignedBox3d(Eigen::Vector3d(-1.035, -0.535, -1.4),
                                                                  Eigen::Vector3d(-1.022, -0.522, -1.387)));
  EXPECT_EQ(r.lo, Eigen::Vector3i(0, 0, 0));
  EXPECT_EQ(r.hi, Eigen::Vector3i(1, 1, 1));
}

}  // namespace
}  // namespace swimcap::processing::hull
