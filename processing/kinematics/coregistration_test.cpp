#include "processing/kinematics/coregistration.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "common/body/motion.h"
#include "common/body/rotation.h"
#include "processing/io/input_error.h"

namespace swimcap::kinematics {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

// The sim with known anatomical frames: each leg segment's anatomical frame is turned by
// a known rotation (7-12 deg) and shifted (2-3 cm) from its technical (model) frame, and
// three virtual markers sit on it (origin, 10 cm superior, 8 cm to the right).
struct Lab {
  body::GaitMotion gait;
  std::vector<std::string> segments = {"pelvis", "right_thigh", "right_shank", "right_foot"};
  std::vector<Rigid3> technical_from_anatomical;

  Lab() {
    const std::vector<Eigen::Vector3d> turns = {{0.10, -0.12, 0.05}, {0.15, 0.05, -0.10}, {-0.08, 0.14, 0.09},
                                                {0.05, 0.10, 0.18}};
    for (std::size_t i = 0; i < segments.size(); ++i) {
      technical_from_anatomical.push_back(
          Rigid3::FromRotationVector(turns[i], Eigen::Vector3d(0.02, -0.01 * static_cast<double>(i), 0.03)));
    }
  }
  std::vector<AnatomicalFrameDefinition> Definitions() const {
    std::vector<AnatomicalFrameDefinition> out;
    for (const auto& s : segments) out.push_back({s, {s + "_O"}, {s + "_O"}, {s + "_S"}, {s + "_O"}, {s + "_R"}});
    return out;
  }
  MarkerFrame Markers(const body::BodyPose& pose) const {
    MarkerFrame m;
    for (std::size_t i = 0; i < segments.size(); ++i) {
      const Rigid3 world_from_anatomical =
          pose.world_from_segment[static_cast<std::size_t>(gait.model().FindSegment(segments[i]))] *
          technical_from_anatomical[i];
      m[segments[i] + "_O"] = world_from_anatomical * Eigen::Vector3d(0, 0, 0);
      m[segments[i] + "_S"] = world_from_anatomical * Eigen::Vector3d(0, 0.10, 0);
      m[segments[i] + "_R"] = world_from_anatomical * Eigen::Vector3d(0, 0, 0.08);
    }
    return m;
  }
};

TEST(Coregistration, StaticTrialRecoversTheFixedTransformsAndDynamicAnglesMatchTheMarkers) {
  Lab lab;
  const auto& model = lab.gait.model();
  const body::BodyPose standing = body::ForwardKinematics(model, body::Posture::Rest(model));
  const auto definitions = lab.Definitions();
  const Coregistration c = Coregister(model, standing, definitions, lab.Markers(standing));
  for (std::size_t i = 0; i < definitions.size(); ++i) {
    const Rigid3 error = c.technical_from_anatomical[i].Inverse() * lab.technical_from_anatomical[i];
    EXPECT_LT(body::RotationAngle(error.rotation), 1e-9) << definitions[i].segment;
    EXPECT_LT(error.translation.norm(), 1e-9) << definitions[i].segment;
  }
  // Dynamic trial: the tracked (technical) poses are the truth; angles from the
  // co-registered frames equal the marker-based ones; straight from the technical frames
  // they are off by degrees (what co-registration removes).
  double worst_coregistered = 0, worst_technical = 0;
  for (int k = 0; k < 22; ++k) {
    const body::BodyPose pose = lab.gait.PoseAt(Milliseconds(50) * k);
    const MarkerFrame markers = lab.Markers(pose);
    std::vector<Rigid3> from_markers;
    for (const auto& d : definitions) from_markers.push_back(AnatomicalFrame(d, markers));
    const auto reference = AnatomicalJointAngles(model, definitions, from_markers);
    const auto ours = AnatomicalJointAngles(model, definitions, ApplyCoregistration(model, c, pose));
    std::vector<Rigid3> technical;
    for (const auto& d : definitions) technical.push_back(pose.world_from_segment[model.FindSegment(d.segment)]);
    const auto raw = AnatomicalJointAngles(model, definitions, technical);
    ASSERT_EQ(reference.size(), 3u);  // hip, knee, ankle
    for (const auto& [joint, a] : reference) {
      const body::ClinicalAngles& b = ours.at(joint);
      const body::ClinicalAngles& r = raw.at(joint);
      worst_coregistered = std::max({worst_coregistered, std::abs(a.flexion - b.flexion),
                                     std::abs(a.adduction - b.adduction),
                                     std::abs(a.internal_rotation - b.internal_rotation)});
      worst_technical = std::max(worst_technical, std::abs(a.flexion - r.flexion));
    }
  }
  std::printf("co-registration: worst angle difference %.2g deg (technical frames alone: %.1f deg)\n",
              kDeg * worst_coregistered, kDeg * worst_technical);
  EXPECT_LT(kDeg * worst_coregistered, 1e-6);
  EXPECT_GT(kDeg * worst_technical, 3.0);
}

TEST(Coregistration, DefinitionsFileAndMissingMarkers) {
  Lab lab;
  const auto path = std::filesystem::temp_directory_path() / fmt::format("swimcap_coreg_{}.csv", ::getpid());
  std::ofstream(path) << "segment,origin,y_from,y_to,z_from,z_to\nright_thigh,RHJC,RKNL;RKNM,RHJC,RKNM,RKNL\n";
  const auto defs = ReadFrameDefinitions(path.string(), lab.gait.model());
  ASSERT_EQ(defs.size(), 1u);
  EXPECT_EQ(defs[0].y_from, (std::vector<std::string>{"RKNL", "RKNM"}));
  MarkerFrame markers = {{"RHJC", {0, 0, 1}}, {"RKNL", {0, 0.05, 0.55}}, {"RKNM", {0, -0.05, 0.55}}};
  const Rigid3 frame = AnatomicalFrame(defs[0], markers);
  EXPECT_NEAR(frame.rotation.col(1).z(), 1.0, 1e-12);  // superior = world up
  EXPECT_NEAR(frame.rotation.col(2).y(), 1.0, 1e-12);  // right: medial -> lateral
  EXPECT_NEAR(frame.rotation.determinant(), 1.0, 1e-12);
  markers.erase("RKNM");
  EXPECT_THROW(AnatomicalFrame(defs[0], markers), std::invalid_argument);
  std::ofstream(path) << "segment,origin,y_from,y_to,z_from,z_to\nright_fin,A,B,C,D,E\n";
  try {
    ReadFrameDefinitions(path.string(), lab.gait.model());
    ADD_FAILURE() << "unknown segment accepted";
  } catch (const processing::InputError& e) {
    EXPECT_EQ(e.field(), "line 2");
  }
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace swimcap::kinematics
