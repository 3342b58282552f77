#include "capture/sim/rigs.h"

#include <cstdlib>

#include <gtest/gtest.h>

#include "capture/sim/world.h"

namespace swimcap::sim {
namespace {

std::string SourceDir() {
  const char* dir = std::getenv("SWIMCAP_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

void ExpectSameRig(const Rig& a, const Rig& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (std::size_t i = 0; i < a.cameras.size(); ++i) {
    const CameraModel& ca = a.cameras[i];
    const CameraModel& cb = b.cameras[i];
    EXPECT_EQ(ca.name, cb.name);
    EXPECT_EQ(ca.intrinsics.width, cb.intrinsics.width);
    EXPECT_NEAR(ca.intrinsics.fx, cb.intrinsics.fx, 1e-9);
    EXPECT_NEAR(ca.intrinsics.cy, cb.intrinsics.cy, 1e-9);
    EXPECT_NEAR(ca.intrinsics.k1, cb.intrinsics.k1, 1e-12);
    EXPECT_LT((ca.cam_from_world.rotation - cb.cam_from_world.rotation).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((ca.cam_from_world.translation - cb.cam_from_world.translation).norm(), 1e-9);
  }
  ASSERT_TRUE(a.volume && b.volume);
  EXPECT_LT((a.volume->min() - b.volume->min()).norm(), 1e-12);
}

TEST(Rigs, CommittedRigFilesAreTheBuiltinLayouts) {
  auto pool = ReadRigFile(SourceDir() + "/deploy/rigs/pool6.yaml");
  ASSERT_TRUE(pool) << pool.error().message;
  ExpectSameRig(*pool, Pool6Rig());
  auto gait = ReadRigFile(SourceDir() + "/deploy/rigs/gaitlab8.yaml");
  ASSERT_TRUE(gait) << gait.error().message;
  ExpectSameRig(*gait, GaitLab8Rig());
}

TEST(Rigs, ReferenceLayouts) {
  const Rig pool = Pool6Rig();
  ASSERT_EQ(pool.cameras.size(), 6u);
  EXPECT_NEAR(pool.volume->sizes().x(), 2.07, 1e-12);
  EXPECT_NEAR(pool.volume->sizes().y(), 1.07, 1e-12);
  EXPECT_NEAR(pool.volume->sizes().z(), 1.40, 1e-12);
  int bottom = 0;
  for (const auto& c : pool.cameras) {
    EXPECT_EQ(c.intrinsics.width, 720);
    EXPECT_EQ(c.intrinsics.height, 576);
    EXPECT_TRUE(c.intrinsics.HasDistortion());
    EXPECT_LT(c.CentreInWorld().z(), 0) << c.name << " is not underwater";
    // Looking up from below: optical axis (world) has a positive z component.
    const Eigen::Vector3d axis = c.cam_from_world.rotation.row(2).transpose();
    if (axis.z() > 0.8) ++bottom;
  }
  EXPECT_EQ(bottom, 2);
  const Rig gait = GaitLab8Rig();
  ASSERT_EQ(gait.cameras.size(), 8u);
  for (const auto& c : gait.cameras) EXPECT_EQ(c.intrinsics.width, 640);
}

// Every camera sees the body of its rig's motion for most of a 2 s take: the joint
// centres project inside the image.
void ExpectMotionInView(const Rig& rig, const std::string& motion_name) {
  auto motion = MakeMotion(motion_name, *rig.volume).ValueOrThrow();
  for (const auto& c : rig.cameras) {
    int inside = 0, total = 0;
    for (int ms = 0; ms <= 2000; ms += 250) {
      for (const auto& j : motion->Joints(Milliseconds(ms))) {
        ++total;
        const auto px = c.Project(j.point_in_world);
        if (px && c.InImage(*px)) ++inside;
      }
    }
    ASSERT_GT(total, 0);
    EXPECT_GT(inside, 0.7 * total) << c.name << " sees " << inside << " of " << total << " joint centres";
  }
}

TEST(Rigs, CamerasSeeTheirMotion) {
  ExpectMotionInView(Pool6Rig(), "crawl");
  ExpectMotionInView(GaitLab8Rig(), "gait");
}

TEST(Motions, UnknownMotionIsNamed) {
  auto m = MakeMotion("backstroke", *Pool6Rig().volume);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("backstroke"), std::string::npos);
  auto crawl = MakeMotion("crawl", *Pool6Rig().volume).ValueOrThrow();
  EXPECT_FALSE(crawl->Pose(Milliseconds(100)).capsules.empty());
  EXPECT_EQ(crawl->Segments(Duration(0)).size(), 15u);
}

}  // namespace
}  // namespace swimcap::sim
