#include "capture/sim/renderer.h"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "capture/sim/raycast.h"
#include "capture/sim/rigs.h"

namespace swimcap::sim {
namespace {

Intrinsics SmallLens(double k1) {
  Intrinsics in;
  in.width = 200;
  in.height = 160;
  in.fx = 170;
  in.fy = 180;
  in.cx = 101.3;
  in.cy = 78.6;
  in.k1 = k1;
  in.k2 = 0.02;
  in.p1 = 0.001;
  return in;
}

body::PosedPrimitives CapsuleBody() {
  body::PosedPrimitives p;
  body::Capsule c;
  c.a_in_world = Eigen::Vector3d(-0.35, 0.05, -0.5);
  c.b_in_world = Eigen::Vector3d(0.3, -0.1, -0.35);
  c.radius = 0.09;
  c.segment = 3;
  p.capsules.push_back(c);
  return p;
}

// Coverage by brute force: every one of samples^2 sub-rays per pixel goes through the
// camera's own BackProject (no ray table, no culling) and is tested exactly.
cv::Mat ReferenceCoverage(const CameraModel& camera, const body::PosedPrimitives& p, int samples,
                          int first_row, int row_step) {
  cv::Mat out(camera.intrinsics.height, camera.intrinsics.width, CV_8UC1, cv::Scalar(0));
  const Eigen::Vector3d origin = camera.CentreInWorld();
  for (int y = first_row; y < out.rows; y += row_step) {
    for (int x = 0; x < out.cols; ++x) {
      int hits = 0;
      for (int sy = 0; sy < samples; ++sy) {
        for (int sx = 0; sx < samples; ++sx) {
          const Eigen::Vector2d px(x + (sx + 0.5) / samples - 0.5, y + (sy + 0.5) / samples - 0.5);
          const Eigen::Vector3d d = camera.BackProject(px);
          if (d.allFinite() && AnyHit(p, origin, d, 1e9)) ++hits;
        }
      }
      out.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(std::lround(255.0 * hits / (samples * samples)));
    }
  }
  return out;
}

double IoU(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat inter, uni;
  cv::bitwise_and(a, b, inter);
  cv::bitwise_or(a, b, uni);
  return static_cast<double>(cv::countNonZero(inter)) / std::max(1, cv::countNonZero(uni));
}

TEST(Raycast, KnownDistancesAndNormals) {
  const Eigen::Vector3d o(0, 0, 0), d(0, 0, 1);
  auto s = IntersectSphere(o, d, {0, 0, 5}, 1);
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->distance, 4, 1e-12);
  EXPECT_NEAR(s->normal.z(), -1, 1e-12);

  body::Capsule c{{-1, 0, 3}, {1, 0, 3}, 0.5, 0};
  auto hc = IntersectCapsule(o, d, c);
  ASSERT_TRUE(hc);
  EXPECT_NEAR(hc->distance, 2.5, 1e-12);
  // Along the axis: enters through the end sphere.
  auto along = IntersectCapsule({-5, 0, 3}, {1, 0, 0}, c);
  ASSERT_TRUE(along);
  EXPECT_NEAR(along->distance, 3.5, 1e-12);
  EXPECT_FALSE(IntersectCapsule({0, 0.6, 0}, d, c));

  body::Ellipsoid e;
  e.centre_in_world = {0, 0, 10};
  e.radii = {1, 2, 3};
  e.world_from_ellipsoid = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
  auto he = IntersectEllipsoid(o, d, e);
  ASSERT_TRUE(he);
  const Eigen::Vector3d p = d * he->distance;
  const Eigen::Vector3d local = e.world_from_ellipsoid.transpose() * (p - e.centre_in_world);
  EXPECT_NEAR(local.cwiseQuotient(e.radii).norm(), 1.0, 1e-9);

  body::Box b;
  b.centre_in_world = {0, 0, 4};
  b.half_extents = {1, 1, 0.5};
  b.world_from_box = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  auto hb = IntersectBox(o, d, b);
  ASSERT_TRUE(hb);
  EXPECT_NEAR(hb->distance, 3.5, 1e-12);
  EXPECT_NEAR(hb->normal.z(), -1, 1e-12);
  EXPECT_FALSE(IntersectBox({3, 3, 0}, d, b));
}

TEST(Raycast, BoundsContainThePrimitive) {
  body::Ellipsoid e;
  e.centre_in_world = {1, 2, 3};
  e.radii = {0.1, 0.4, 0.2};
  e.world_from_ellipsoid = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::AlignedBox3d box = Bounds(e);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d u = Eigen::Vector3d::Random().normalized();
    const Eigen::Vector3d p = e.centre_in_world + e.world_from_ellipsoid * u.cwiseProduct(e.radii);
    EXPECT_TRUE(box.exteriorDistance(p) < 1e-12);
  }
}

class SilhouetteTest : public ::testing::TestWithParam<Field> {};

TEST_P(SilhouetteTest, CapsuleMatchesExactProjectionWithDistortion) {
  const CameraModel camera = LookAtCamera("t", SmallLens(-0.2), {0.1, -1.6, -0.3}, {0, 0, -0.45});
  const Field field = GetParam();
  const int first_row = field == Field::kBottom ? 1 : 0;
  const int step = field == Field::kFrame ? 1 : 2;
  Scene scene(SceneOptions{});
  WorldState state;
  state.body = CapsuleBody();
  Renderer renderer(camera);
  RenderTarget target;
  renderer.Render(scene, state, field, &target);

  const cv::Mat reference = SilhouetteFromCoverage(ReferenceCoverage(camera, state.body, 8, first_row, step));
  const cv::Mat rendered = SilhouetteFromCoverage(target.coverage);
  const int area = cv::countNonZero(reference);
  ASSERT_GT(area, 1000 / step);  // the capsule is well inside the view
  EXPECT_GE(IoU(rendered, reference), 0.99);

  // Culling really culls: far fewer ray tests than pixels of the field.
  EXPECT_LT(target.stats.ray_tests, target.stats.pixels / 2);
  EXPECT_GT(target.stats.edge_pixels, 0u);

  // Every projected surface point lands inside the rendered silhouette (within 1 px).
  cv::Mat grown;
  cv::dilate(target.coverage, grown, cv::Mat::ones(3, 3, CV_8U));
  const body::Capsule& c = state.body.capsules[0];
  int checked = 0;
  for (int i = 0; i < 400; ++i) {
    const double f = (i % 20) / 19.0;
    const Eigen::Vector3d dir = Eigen::Vector3d::Random().normalized();
    const Eigen::Vector3d p = c.a_in_world + f * (c.b_in_world - c.a_in_world) + c.radius * dir;
    const auto px = camera.Project(p);
    ASSERT_TRUE(px);
    const int x = static_cast<int>(std::lround(px->x())), y = static_cast<int>(std::lround(px->y()));
    if (x < 0 || y < 0 || x >= camera.intrinsics.width || y >= camera.intrinsics.height) continue;
    if ((y - first_row) % step != 0) continue;
    ++checked;
    EXPECT_GT(grown.at<std::uint8_t>(y, x), 0) << "surface point projects to " << x << "," << y;
  }
  EXPECT_GT(checked, 20);
}

INSTANTIATE_TEST_SUITE_P(Fields, SilhouetteTest, ::testing::Values(Field::kFrame, Field::kBottom));

TEST(Renderer, FieldWritesOnlyItsRows) {
  const CameraModel camera = LookAtCamera("t", SmallLens(-0.1), {0.0, -1.6, -0.3}, {0, 0, -0.45});
  Scene scene(SceneOptions{});
  WorldState state;
  state.body = CapsuleBody();
  Renderer renderer(camera);
  RenderTarget target;
  target.Allocate(camera.intrinsics.width, camera.intrinsics.height);
  target.colour.setTo(cv::Scalar(7, 7, 7));
  renderer.Render(scene, state, Field::kBottom, &target);
  for (int y = 0; y < target.colour.rows; ++y) {
    const cv::Vec3f v = target.colour.at<cv::Vec3f>(y, 50);
    if (y % 2 == 0) {
      EXPECT_EQ(v[0], 7.0f) << "top-field row " << y << " was written";
    } else {
      EXPECT_LT(v[0], 2.0f);
    }
  }
}

TEST(Renderer, BottomCameraSeesSwimmerDarkerThanWater) {
  const CameraModel camera = LookAtCamera("b", SmallLens(-0.1), {0.0, 0.0, -2.2}, {0.0, 0.0, -0.4});
  Scene scene(SceneOptions{});
  WorldState state;
  state.body = CapsuleBody();
  Renderer renderer(camera);
  RenderTarget target;
  renderer.Render(scene, state, Field::kFrame, &target);
  cv::Mat grey;
  cv::cvtColor(target.colour, grey, cv::COLOR_RGB2GRAY);
  const cv::Mat body = target.coverage == 255;
  const cv::Mat water = target.coverage == 0;
  ASSERT_GT(cv::countNonZero(body), 500);
  const double body_mean = cv::mean(grey, body)[0];
  const double water_mean = cv::mean(grey, water)[0];
  EXPECT_LT(body_mean, 0.6 * water_mean) << "body " << body_mean << " water " << water_mean;
}

TEST(Renderer, ScenesAreAnimatedAndDeterministic) {
  const CameraModel camera = LookAtCamera("l", SmallLens(-0.1), {0.0, -2.0, -0.6}, {0.0, 0.0, -0.8});
  Scene scene(SceneOptions{});
  Renderer renderer(camera);
  WorldState a, b;
  a.scene_time = Milliseconds(0);
  b.scene_time = Milliseconds(200);
  RenderTarget ta, tb, ta2;
  renderer.Render(scene, a, Field::kFrame, &ta);
  renderer.Render(scene, b, Field::kFrame, &tb);
  renderer.Render(scene, a, Field::kFrame, &ta2);
  EXPECT_GT(cv::norm(ta.colour, tb.colour, cv::NORM_L1), 1.0);  // caustics/ripples moved
  EXPECT_EQ(cv::norm(ta.colour, ta2.colour, cv::NORM_INF), 0.0);
}

TEST(Renderer, LabFloorShowsTheBodyShadow) {
  SceneOptions options;
  options.kind = SceneKind::kLab;
  Scene scene(options);
  const CameraModel camera = LookAtCamera("g", SmallLens(-0.05), {0.0, -3.0, 2.5}, {0.0, 0.0, 0.3});
  Renderer renderer(camera);
  WorldState empty, with_body;
  body::Capsule leg{{0, 0, 0.4}, {0, 0, 1.2}, 0.12, 1};
  with_body.body.capsules.push_back(leg);
  RenderTarget te, tb;
  renderer.Render(scene, empty, Field::kFrame, &te);
  renderer.Render(scene, with_body, Field::kFrame, &tb);
  // Pixels that changed but are not body: the shadow, and it is darker.
  cv::Mat diff;
  cv::Mat ge, gb;
  cv::cvtColor(te.colour, ge, cv::COLOR_RGB2GRAY);
  cv::cvtColor(tb.colour, gb, cv::COLOR_RGB2GRAY);
  const cv::Mat darker = (ge - gb > 0.05) & (tb.coverage == 0);
  EXPECT_GT(cv::countNonZero(darker), 100);
}

TEST(Renderer, InfraredLabIsGreyWithABrightBody) {
  SceneOptions options;
  options.kind = SceneKind::kLab;
  options.infrared = true;
  Scene scene(options);
  const CameraModel camera = LookAtCamera("g", SmallLens(-0.05), {0.0, -3.0, 1.5}, {0.0, 0.0, 0.8});
  Renderer renderer(camera);
  WorldState state;
  state.body.capsules.push_back({{0, 0, 0.4}, {0, 0, 1.2}, 0.12, 1});
  RenderTarget t;
  renderer.Render(scene, state, Field::kFrame, &t);
  std::vector<cv::Mat> channels;
  cv::split(t.colour, channels);
  EXPECT_EQ(cv::norm(channels[0], channels[1], cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(channels[1], channels[2], cv::NORM_INF), 0.0);
  const double body = cv::mean(channels[0], t.coverage == 255)[0];
  const double room = cv::mean(channels[0], t.coverage == 0)[0];
  EXPECT_GT(body, 2 * room) << "body " << body << " room " << room;
}

TEST(Scene, FoamComesAndGoesNearTheBodyAtTheSurface) {
  Scene scene(SceneOptions{});
  const Eigen::AlignedBox3d near_surface(Eigen::Vector3d(-0.8, -0.3, -0.5), Eigen::Vector3d(0.9, 0.3, -0.05));
  std::size_t min_alive = 100, max_alive = 0;
  for (int ms = 0; ms < 3000; ms += 40) {
    const auto foam = scene.Foam(Milliseconds(ms), near_surface);
    min_alive = std::min(min_alive, foam.size());
    max_alive = std::max(max_alive, foam.size());
    for (const auto& f : foam) {
      EXPECT_LT(near_surface.exteriorDistance(f.centre_in_world), 0.15);
      EXPECT_GT(f.opacity, 0.0);
      EXPECT_LE(f.opacity, 0.8);
    }
  }
  EXPECT_GT(max_alive, min_alive);  // patches appear and fade
  EXPECT_GT(max_alive, 0u);
  // A deep body makes no foam; the lab never has any.
  const Eigen::AlignedBox3d deep(Eigen::Vector3d(-0.8, -0.3, -1.2), Eigen::Vector3d(0.9, 0.3, -0.8));
  EXPECT_TRUE(scene.Foam(Milliseconds(100), deep).empty());
  SceneOptions lab;
  lab.kind = SceneKind::kLab;
  EXPECT_TRUE(Scene(lab).Foam(Milliseconds(100), near_surface).empty());
}

}  // namespace
}  // namespace swimcap::sim
