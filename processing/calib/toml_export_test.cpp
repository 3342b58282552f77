#include "processing/calib/toml_export.h"

#include <sstream>

#include <gtest/gtest.h>
#include <toml.hpp>

#include "processing/calib/synthetic_rig_for_test.h"

namespace swimcap::processing::calib {
namespace {

// The export is read back by an independent TOML parser (toml11) and checked field by
// field against Pose2Sim's Calib.toml layout.
TEST(CalibTomlExport, Pose2SimLayoutReadsBackWithToml11) {
  Rig rig = testing::PoolRig();
  rig.cameras[1].intrinsics.k3 = 0.0123;  // the one camera with k3 gets 5 coefficients
  rig.cameras[2].name = "side \"east\"";
  std::istringstream text(RigToPose2SimToml(rig, 0.42));
  const toml::value root = toml::parse(text, "export.toml");

  for (std::size_t i = 0; i < rig.cameras.size(); ++i) {
    const CameraModel& camera = rig.cameras[i];
    const toml::value& cam = toml::find(root, fmt::format("cam_{:02d}", i + 1));
    EXPECT_EQ(toml::find<std::string>(cam, "name"), camera.name);
    const auto size = toml::find<std::vector<double>>(cam, "size");
    ASSERT_EQ(size.size(), 2u);
    EXPECT_EQ(size[0], camera.intrinsics.width);
    EXPECT_EQ(size[1], camera.intrinsics.height);
    const auto matrix = toml::find<std::vector<std::vector<double>>>(cam, "matrix");
    ASSERT_EQ(matrix.size(), 3u);
    EXPECT_EQ(matrix[0][0], camera.intrinsics.fx);
    EXPECT_EQ(matrix[0][2], camera.intrinsics.cx);
    EXPECT_EQ(matrix[1][1], camera.intrinsics.fy);
    EXPECT_EQ(matrix[1][2], camera.intrinsics.cy);
    EXPECT_EQ(matrix[2][2], 1.0);
    const auto distortions = toml::find<std::vector<double>>(cam, "distortions");
    ASSERT_EQ(distortions.size(), i == 1 ? 5u : 4u);
    EXPECT_EQ(distortions[0], camera.intrinsics.k1);
    EXPECT_EQ(distortions[1], camera.intrinsics.k2);
    EXPECT_EQ(distortions[2], camera.intrinsics.p1);
    EXPECT_EQ(distortions[3], camera.intrinsics.p2);
    const auto rotation = toml::find<std::vector<double>>(cam, "rotation");
    const auto translation = toml::find<std::vector<double>>(cam, "translation");
    const Rigid3 back = Rigid3::FromRotationVector({rotation[0], rotation[1], rotation[2]},
                                                   {translation[0], translation[1], translation[2]});
    EXPECT_LT((back.rotation - camera.cam_from_world.rotation).norm(), 1e-12);
    EXPECT_LT((back.translation - camera.cam_from_world.translation).norm(), 1e-12);
    EXPECT_FALSE(toml::find<bool>(cam, "fisheye"));
  }
  EXPECT_EQ(toml::find<std::vector<double>>(root, "cam_02", "distortions")[4], 0.0123);
  EXPECT_FALSE(toml::find<bool>(root, "metadata", "adjusted"));
  EXPECT_DOUBLE_EQ(toml::find<double>(root, "metadata", "error"), 0.42);
}

}  // namespace
}  // namespace swimcap::processing::calib
