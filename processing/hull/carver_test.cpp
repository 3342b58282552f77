// Carver: fast path == naive projection (bit-identical), analytic shapes are contained,
// bad input is refused with the camera named.
#include "processing/hull/carver.h"

#include <cstdio>

#include <gtest/gtest.h>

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
};

const SwimmerScene& Swimmer() {
  static const SwimmerScene scene;
  return scene;
}

void ExpectIdentical(const HullOptions& options, const body::PosedPrimitives& solid, const Rig& rig,
                     bool use_roi = false) {
  const Carver carver(rig, options);
  std::vector<cv::Mat> sils;
  for (int idx : carver.rig_indices()) {
    cv::Mat full = testing::RenderSilhouette(rig.cameras[idx], solid);
    sils.push_back(FieldRows(full, options.field));
  }
  VoxelRange roi = VoxelRange::All(carver.grid());
  if (use_roi) roi = VoxelRange::FromBox(carver.grid(), Eigen::AlignedBox3d(Eigen::Vector3d(-0.5, -0.3, -0.6),
                                                                           Eigen::Vector3d(0.31, 0.2, -0.05)));
  CarveStats stats;
  const Occupancy fast = carver.Carve(sils, roi, &stats);
  const Occupancy naive = NaiveCarve(carver.cameras(), carver.grid(), sils, carver.allowed_rejections(),
                                     options.min_views, roi);
  ASSERT_EQ(fast.size(), naive.size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < fast.size(); ++i) differ += fast[i] != naive[i];
  EXPECT_EQ(differ, 0u);
  EXPECT_GT(Count(fast), 1000u) << "the swimmer's hull must not be empty";
  std::printf("fast == naive: %zu voxels kept of %zu, %llu blocks, %llu rectangle sums, %llu voxel look-ups\n",
              Count(fast), fast.size(), static_cast<unsigned long long>(stats.blocks_visited),
              static_cast<unsigned long long>(stats.rect_tests), static_cast<unsigned long long>(stats.voxel_tests));
}

TEST(HullCarver, FastPathEqualsNaiveOnSwimmer) {
  HullOptions options;
  options.voxel_size = 0.02;
  ExpectIdentical(options, Swimmer().solid, Swimmer().rig);
}

TEST(HullCarver, FastPathEqualsNaiveWithOneRejectionAllowedAndRoi) {
  HullOptions options;
  options.voxel_size = 0.02;
  options.min_agree = 5;
  options.min_views = 3;
  options.threads = 3;
  ExpectIdentical(options, Swimmer().solid, Swimmer().rig, /*use_roi=*/true);
}

TEST(HullCarver, FastPathEqualsNaiveFieldNativeAndExcluded) {
  HullOptions options;
  options.voxel_size = 0.025;
  options.field = Field::kBottom;
  options.exclude_cameras = {"lat-3"};
  ExpectIdentical(options, Swimmer().solid, Swimmer().rig);
}

// Shapes at the volume centre seen by all six pool cameras: every voxel whose centre lies
// inside the shape deeper than half a pixel footprint is kept; the excess is printed.
void CheckContains(const char* name, const body::PosedPrimitives& solid) {
  const Rig rig = sim::Pool6Rig();
  HullOptions options;
  options.voxel_size = 0.01;
  options.volume = Eigen::AlignedBox3d(Eigen::Vector3d(-0.3, -0.3, -1.0), Eigen::Vector3d(0.3, 0.3, -0.4));
  const Carver carver(rig, options);
  const Occupancy occ = carver.Carve(RenderSilhouettes(carver.cameras(), solid));
  // Half a pixel at the farthest camera, in metres at the shape.
  double footprint = 0;
  for (const CameraModel& cam : carver.cameras())
    footprint = std::max(footprint, 0.5 * ((cam.CentreInWorld() - Eigen::Vector3d(0, 0, -0.7)).norm() + 0.3) /
                                        std::min(cam.intrinsics.fx, cam.intrinsics.fy));
  const VoxelGrid& g = carver.grid();
  std::size_t truth = 0, lost_deep = 0, lost_band = 0, kept = 0;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const Eigen::Vector3d c = g.Centre(i, j, k);
        const bool in = solid.Contains(c);
        const bool occupied = occ[g.Index(i, j, k)] != 0;
        kept += occupied;
        if (!in) continue;
        ++truth;
        if (occupied) continue;
        // Depth test: all 6 axis neighbours at the footprint distance inside too.
        bool deep = true;
        for (int a = 0; a < 3 && deep; ++a)
          for (double s : {-1.0, 1.0}) deep = deep && solid.Contains(c + s * footprint * Eigen::Vector3d::Unit(a));
        (deep ? lost_deep : lost_band)++;
      }
  EXPECT_EQ(lost_deep, 0u) << name;
  EXPECT_LE(lost_band, truth / 100) << name;
  EXPECT_GE(kept, truth);
  std::printf("%s: true voxels %zu, hull voxels %zu, excess over the true shape %.1f %% (the visual hull's "
              "over-approximation), true voxels carved within %.1f mm of the surface: %zu\n",
              name, truth, kept, 100.0 * (double(kept) - double(truth)) / double(truth), footprint * 1e3, lost_band);
}

TEST(HullCarver, AnalyticShapesAreContained) {
  body::PosedPrimitives sphere;
  sphere.capsules.push_back({Eigen::Vector3d(0.02, -0.01, -0.7), Eigen::Vector3d(0.02, -0.01, -0.7), 0.18, -1});
  CheckContains("sphere r=0.18", sphere);
  body::PosedPrimitives box;
  body::Box b;
  b.centre_in_world = Eigen::Vector3d(0, 0.01, -0.72);
  b.world_from_box = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, 0.2, 1).normalized()).toRotationMatrix();
  b.half_extents = Eigen::Vector3d(0.2, 0.12, 0.08);
  box.boxes.push_back(b);
  CheckContains("box 0.4x0.24x0.16", box);
  body::PosedPrimitives capsule;
  capsule.capsules.push_back({Eigen::Vector3d(-0.2, -0.1, -0.8), Eigen::Vector3d(0.18, 0.12, -0.6), 0.07, -1});
  CheckContains("capsule", capsule);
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
  options.voxel_size = 0.03;
  auto sils = RenderSilhouettes(scene.rig.cameras, scene.solid);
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
