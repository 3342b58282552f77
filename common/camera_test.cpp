#include "common/camera.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace swimcap {
namespace {

Eigen::Vector3d RandomUnitVector(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::Vector3d v(normal(rng), normal(rng), normal(rng));
  return v.normalized();
}

Intrinsics RandomIntrinsics(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  Intrinsics in;
  in.width = 720;
  in.height = 576;
  in.fx = 500 + 1000 * u(rng);
  in.fy = in.fx * (0.9 + 0.2 * u(rng));
  in.cx = 360 + 40 * (u(rng) - 0.5);
  in.cy = 288 + 40 * (u(rng) - 0.5);
  // Moderate coefficients: Distort stays invertible for |x|, |y| <= 0.6 (the radial
  // derivative 1 + 3 k1 r^2 + 5 k2 r^4 + 7 k3 r^6 stays above 0.4 for r <= 0.85).
  in.k1 = 0.4 * (u(rng) - 0.5);
  in.k2 = 0.1 * (u(rng) - 0.5);
  in.k3 = 0.02 * (u(rng) - 0.5);
  in.p1 = 0.02 * (u(rng) - 0.5);
  in.p2 = 0.02 * (u(rng) - 0.5);
  return in;
}

// A camera at a random position looking roughly at the origin, with a random roll.
Rigid3 RandomPose(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const Eigen::Vector3d rotation_vector = RandomUnitVector(rng) * (M_PI * u(rng));
  const Eigen::Vector3d translation(u(rng) - 0.5, u(rng) - 0.5, 2 + 3 * u(rng));
  return Rigid3::FromRotationVector(rotation_vector, translation);
}

// A world point that lands in front of the camera with normalized coords in [-0.6, 0.6].
Eigen::Vector3d RandomVisiblePoint(const Rigid3& cam_from_world, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  std::uniform_real_distribution<double> depth(0.5, 10);
  const double z = depth(rng);
  const Eigen::Vector3d point_in_cam(u(rng) * z, u(rng) * z, z);
  return cam_from_world.Inverse() * point_in_cam;
}

TEST(Rigid3, RotationVectorRoundTripMatchesRodrigues) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> angle(0, M_PI - 1e-6);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d rv = RandomUnitVector(rng) * angle(rng);
    const Rigid3 t = Rigid3::FromRotationVector(rv, Eigen::Vector3d(1, 2, 3));
    EXPECT_LT((t.RotationVector() - rv).norm(), 1e-9) << rv.transpose();
    EXPECT_LT((t.rotation.transpose() * t.rotation - Eigen::Matrix3d::Identity()).norm(), 1e-12);

    cv::Mat rvec = (cv::Mat_<double>(3, 1) << rv.x(), rv.y(), rv.z());
    cv::Mat rotation;
    cv::Rodrigues(rvec, rotation);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(rotation.at<double>(r, c), t.rotation(r, c), 1e-12);
  }
  // Zero and tiny angles have no axis; the result must still be a rotation.
  const Rigid3 identity = Rigid3::FromRotationVector(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  EXPECT_TRUE(identity.rotation.isIdentity(0));
  EXPECT_LT(identity.RotationVector().norm(), 1e-15);
  const Rigid3 tiny = Rigid3::FromRotationVector(Eigen::Vector3d(1e-14, 0, 0), Eigen::Vector3d::Zero());
  EXPECT_NEAR(tiny.RotationVector().x(), 1e-14, 1e-20);
}

TEST(Rigid3, CompositionAndInverse) {
  std::mt19937_64 rng(2);
  const Rigid3 b_from_a = RandomPose(rng);
  const Rigid3 c_from_b = RandomPose(rng);
  const Eigen::Vector3d p(0.3, -0.2, 1.5);
  EXPECT_LT(((c_from_b * b_from_a) * p - c_from_b * (b_from_a * p)).norm(), 1e-12);
  EXPECT_LT((b_from_a.Inverse() * (b_from_a * p) - p).norm(), 1e-12);
}

TEST(CameraModel, ProjectMatchesOpenCvProjectPoints) {
  std::mt19937_64 rng(3);
  double max_difference_px = 0;
  int compared = 0;
  for (int camera_index = 0; camera_index < 20; ++camera_index) {
    CameraModel camera{"cam", RandomIntrinsics(rng), RandomPose(rng)};
    std::vector<cv::Point3d> object_points;
    std::vector<Eigen::Vector2d> ours;
    for (int i = 0; i < 60; ++i) {
      const Eigen::Vector3d p = RandomVisiblePoint(camera.cam_from_world, rng);
      const auto pixel = camera.Project(p);
      ASSERT_TRUE(pixel.has_value());
      object_points.emplace_back(p.x(), p.y(), p.z());
      ours.push_back(*pixel);
    }
    const Eigen::Vector3d rv = camera.cam_from_world.RotationVector();
    const Eigen::Vector3d& t = camera.cam_from_world.translation;
    const Intrinsics& in = camera.intrinsics;
    cv::Mat rvec = (cv::Mat_<double>(3, 1) << rv.x(), rv.y(), rv.z());
    cv::Mat tvec = (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z());
    cv::Mat camera_matrix = (cv::Mat_<double>(3, 3) << in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
    std::vector<cv::Point2d> theirs;
    cv::projectPoints(object_points, rvec, tvec, camera_matrix, in.OpenCvDistortion(), theirs);
    for (std::size_t i = 0; i < theirs.size(); ++i) {
      const double d = (ours[i] - Eigen::Vector2d(theirs[i].x, theirs[i].y)).norm();
      max_difference_px = std::max(max_difference_px, d);
      ++compared;
    }
  }
  EXPECT_GE(compared, 1000);
  EXPECT_LT(max_difference_px, 1e-6);
}

TEST(CameraModel, ProjectRejectsPointsBehindTheCamera) {
  CameraModel camera{"cam", {}, {}};
  camera.intrinsics.fx = camera.intrinsics.fy = 100;
  EXPECT_FALSE(camera.Project(Eigen::Vector3d(0, 0, -1)).has_value());
  EXPECT_FALSE(camera.Project(Eigen::Vector3d(1, 0, 0)).has_value());
  EXPECT_TRUE(camera.Project(Eigen::Vector3d(0, 0, 1)).has_value());
}

TEST(Distortion, UndistortInvertsDistort) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  double worst = 0;
  for (int camera_index = 0; camera_index < 50; ++camera_index) {
    const Intrinsics in = RandomIntrinsics(rng);
    for (int i = 0; i < 100; ++i) {
      const Eigen::Vector2d x(u(rng), u(rng));
      const auto back = UndistortChecked(in, Distort(in, x));
      ASSERT_TRUE(back.has_value()) << x.transpose();
      worst = std::max(worst, (*back - x).norm());
    }
  }
  EXPECT_LT(worst, 1e-10);
}

TEST(Distortion, MatchesOpenCvUndistortPoints) {
  // An independent inverse: cv::undistortPoints with enough iterations converges to the
  // same answer inside the valid field.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  const Intrinsics in = RandomIntrinsics(rng);
  cv::Mat camera_matrix = cv::Mat::eye(3, 3, CV_64F);
  std::vector<cv::Point2d> distorted;
  std::vector<Eigen::Vector2d> ours;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d d = Distort(in, Eigen::Vector2d(u(rng), u(rng)));
    distorted.emplace_back(d.x(), d.y());
    ours.push_back(Undistort(in, d));
  }
  std::vector<cv::Point2d> theirs;
  cv::undistortPoints(distorted, theirs, camera_matrix, in.OpenCvDistortion(), cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-15));
  for (std::size_t i = 0; i < theirs.size(); ++i) {
    EXPECT_NEAR(ours[i].x(), theirs[i].x, 1e-8);
    EXPECT_NEAR(ours[i].y(), theirs[i].y, 1e-8);
  }
}

TEST(Distortion, NoDistortionIsIdentity) {
  const Intrinsics in;
  const Eigen::Vector2d x(0.25, -0.75);
  EXPECT_EQ(Distort(in, x), x);
  EXPECT_EQ(Undistort(in, x), x);
}

TEST(Distortion, ReportsNonConvergenceBeyondTheFold) {
  // r (1 - 0.5 r^2) peaks at r = sqrt(2/3) with value 0.544: a distorted radius of 0.7 has
  // no preimage, so the iteration must say so instead of returning a wrong point.
  Intrinsics in;
  in.k1 = -0.5;
  EXPECT_FALSE(UndistortChecked(in, Eigen::Vector2d(0.7, 0)).has_value());
  EXPECT_TRUE(Undistort(in, Eigen::Vector2d(0.7, 0)).hasNaN());
  EXPECT_FALSE(UndistortChecked(in, Eigen::Vector2d(std::nan(""), 0)).has_value());
  // Inside the fold it converges.
  const auto inside = UndistortChecked(in, Eigen::Vector2d(0.5, 0));
  ASSERT_TRUE(inside.has_value());
  EXPECT_NEAR(Distort(in, *inside).x(), 0.5, 1e-12);
}

TEST(CameraModel, BackProjectedRayPassesThroughThePoint) {
  std::mt19937_64 rng(6);
  for (int camera_index = 0; camera_index < 20; ++camera_index) {
    const CameraModel camera{"cam", RandomIntrinsics(rng), RandomPose(rng)};
    const Eigen::Vector3d centre = camera.CentreInWorld();
    EXPECT_LT((camera.cam_from_world * centre).norm(), 1e-12);
    for (int i = 0; i < 50; ++i) {
      const Eigen::Vector3d p = RandomVisiblePoint(camera.cam_from_world, rng);
      const auto pixel = camera.Project(p);
      ASSERT_TRUE(pixel.has_value());
      const Eigen::Vector3d ray = camera.BackProject(*pixel);
      EXPECT_NEAR(ray.norm(), 1, 1e-12);
      const Eigen::Vector3d to_point = p - centre;
      const double along = to_point.dot(ray);
      EXPECT_GT(along, 0);
      const double off_ray = (to_point - along * ray).norm();
      EXPECT_LT(off_ray, 1e-9 * to_point.norm()) << "camera " << camera_index << " point " << i;
    }
  }
}

TEST(CameraModel, InImageUsesPixelCentreConvention) {
  CameraModel camera;
  camera.intrinsics.width = 4;
  camera.intrinsics.height = 2;
  EXPECT_TRUE(camera.InImage({-0.5, -0.5}));
  EXPECT_TRUE(camera.InImage({3.49, 1.49}));
  EXPECT_FALSE(camera.InImage({3.5, 0}));
  EXPECT_FALSE(camera.InImage({0, 1.5}));
  EXPECT_FALSE(camera.InImage({-0.51, 0}));
}

TEST(CameraModel, FieldCameraProjectsOntoFieldRows) {
  std::mt19937_64 rng(7);
  for (int camera_index = 0; camera_index < 10; ++camera_index) {
    const CameraModel frame{"cam", RandomIntrinsics(rng), RandomPose(rng)};
    const CameraModel top = frame.ForField(Field::kTop);
    const CameraModel bottom = frame.ForField(Field::kBottom);
    EXPECT_EQ(top.intrinsics.height, 288);
    EXPECT_EQ(bottom.intrinsics.height, 288);
    EXPECT_EQ(top.intrinsics.width, 720);
    EXPECT_DOUBLE_EQ(top.intrinsics.fy, frame.intrinsics.fy / 2);
    EXPECT_DOUBLE_EQ(bottom.intrinsics.cy, (frame.intrinsics.cy - 1) / 2);
    for (int i = 0; i < 50; ++i) {
      const Eigen::Vector3d p = RandomVisiblePoint(frame.cam_from_world, rng);
      const Eigen::Vector2d f = *frame.Project(p);
      const Eigen::Vector2d t = *top.Project(p);
      const Eigen::Vector2d b = *bottom.Project(p);
      EXPECT_NEAR(t.x(), f.x(), 1e-9);
      EXPECT_NEAR(b.x(), f.x(), 1e-9);
      EXPECT_NEAR(t.y(), f.y() / 2, 1e-9);
      EXPECT_NEAR(b.y(), (f.y() - 1) / 2, 1e-9);
      // Back-projection through a field camera gives the same ray as the frame camera.
      EXPECT_LT((bottom.BackProject(b) - frame.BackProject(f)).norm(), 1e-9);
    }
  }
  CameraModel odd;
  odd.intrinsics.height = 5;
  EXPECT_EQ(odd.ForField(Field::kTop).intrinsics.height, 3);     // rows 0, 2, 4
  EXPECT_EQ(odd.ForField(Field::kBottom).intrinsics.height, 2);  // rows 1, 3
  EXPECT_EQ(odd.ForField(Field::kFrame).intrinsics.height, 5);
}

TEST(Rig, FindByName) {
  Rig rig;
  rig.cameras.push_back(CameraModel{"left", {}, {}});
  rig.cameras.push_back(CameraModel{"right", {}, {}});
  ASSERT_NE(rig.Find("right"), nullptr);
  EXPECT_EQ(rig.Find("right")->name, "right");
  EXPECT_EQ(rig.Find("centre"), nullptr);
}

}  // namespace
}  // namespace swimcap
