#include "common/body/joints_file.h"

#include <filesystem>
#include <functional>

#include <gtest/gtest.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "common/body/humanoid.h"
#include "common/body/motion.h"

namespace swimcap::body {
namespace {

std::string Message(const std::string& text) {
  auto model = ParseJointsFile(text, "model.json");
  return model.ok() ? std::string("ok") : model.error().message;
}

// The default model's file with one edit applied.
std::string Edited(const std::function<void(nlohmann::json&)>& edit) {
  auto j = nlohmann::json::parse(EncodeJointsFile(DefaultHumanoid()));
  edit(j);
  return j.dump();
}

TEST(JointsFile, RoundTripGivesTheSameModelAndPoses) {
  const BodyModel model = BuildHumanoid({.height = 1.72, .forearm_length = 0.27}).value();
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("swimcap_joints_" + std::to_string(::getpid()) + ".json"))
                               .string();
  ASSERT_TRUE(WriteJointsFile(model, path).ok());
  auto back = ReadJointsFile(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(back.ok()) << back.error().message;
  ASSERT_EQ(back->segments.size(), model.segments.size());
  EXPECT_EQ(back->height, model.height);
  for (std::size_t i = 0; i < model.segments.size(); ++i) {
    const Segment& a = model.segments[i];
    const Segment& b = back->segments[i];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.parent, b.parent);
    EXPECT_EQ(a.joint, b.joint);
    EXPECT_EQ(a.joint_centre_in_parent, b.joint_centre_in_parent);  // JSON keeps doubles exactly
    EXPECT_EQ(a.clinical_sign, b.clinical_sign);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(a.limits[k].min, b.limits[k].min);
      EXPECT_EQ(a.limits[k].max, b.limits[k].max);
    }
  }
  EXPECT_EQ(back->landmarks.size(), model.landmarks.size());
  // The read model poses exactly like the original in a real motion frame.
  const GaitMotion walk({.body = {.height = 1.72, .forearm_length = 0.27}});
  const Posture posture = walk.PostureAt(Milliseconds(400));
  const PosedPrimitives a = Pose(walk.model(), ForwardKinematics(walk.model(), posture));
  const PosedPrimitives b = Pose(*back, ForwardKinematics(*back, posture));
  ASSERT_EQ(a.capsules.size(), b.capsules.size());
  ASSERT_EQ(a.ellipsoids.size(), b.ellipsoids.size());
  for (std::size_t i = 0; i < a.capsules.size(); ++i) {
    EXPECT_LT((a.capsules[i].b_in_world - b.capsules[i].b_in_world).norm(), 1e-12);
    EXPECT_EQ(a.capsules[i].segment, b.capsules[i].segment);
  }
  for (std::size_t i = 0; i < a.ellipsoids.size(); ++i) {
    EXPECT_LT((a.ellipsoids[i].world_from_ellipsoid - b.ellipsoids[i].world_from_ellipsoid).norm(),
              1e-12);
    EXPECT_EQ(a.ellipsoids[i].radii, b.ellipsoids[i].radii);
  }
}

TEST(JointsFile, ErrorsNameTheField) {
  EXPECT_NE(Message("{").find("model.json: not valid JSON"), std::string::npos);
  // A number too large for a double throws out_of_range, not parse_error, in nlohmann.
  EXPECT_NE(Message("{\"format\": 1e999999}").find("model.json: not valid JSON"),
            std::string::npos);
  EXPECT_NE(Message("[]").find("model.json: (top level): expected an object"), std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) { j["format"] = "obj"; })).find("format: is 'obj'"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) { j["version"] = 7; })).find("version: is 7"),
            std::string::npos);
  EXPECT_NE(
      Message(Edited([](auto& j) { j.erase("segments"); })).find("model.json: segments: missing"),
      std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][3]["parent"] = "left_hand";
            })).find("segments[3].parent: 'left_hand' is not an earlier segment"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][4]["parent"] = nullptr;
            })).find("segments[4].parent: second root"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][2]["name"] = "torso";
            })).find("segments[2].name: 'torso' used twice"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][5]["joint_centre_in_parent"] = {1, 2};
            })).find("segments[5].joint_centre_in_parent: expected an array of 3 numbers"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][5]["joint_centre_in_parent"][1] = "x";
            })).find("segments[5].joint_centre_in_parent[1]: expected a number, got string"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][10]["dofs"][0]["min"] = 3.0;
            })).find("segments[10].dofs[0]: min 3 > max"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][10]["dofs"][1]["sign"] = 0.5;
            })).find("segments[10].dofs[1].sign: must be 1 or -1"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][10]["dofs"][2]["name"] = "twist";
            })).find("segments[10].dofs[2].name: is 'twist', expected 'internal_rotation'"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][1]["index"] = 9;
            })).find("segments[1].index: is 9, expected 1"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["capsules"][0]["segment"] = "tail";
            })).find("capsules[0].segment: unknown segment 'tail'"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["capsules"][0]["radius"] = -1;
            })).find("capsules[0].radius: must be > 0"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["ellipsoids"][1]["radii"][2] = 0;
            })).find("ellipsoids[1].radii: must all be > 0"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["landmarks"][0].erase("point_in_segment");
            })).find("landmarks[0].point_in_segment: missing"),
            std::string::npos);
  EXPECT_NE(Message(Edited([](auto& j) {
              j["segments"][0]["parent"] = "torso";
            })).find("segments[0].parent"),
            std::string::npos);
  auto missing = ReadJointsFile("/nonexistent/model.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("/nonexistent/model.json"), std::string::npos);
  EXPECT_EQ(Message(EncodeJointsFile(DefaultHumanoid())), "ok");
}

}  // namespace
}  // namespace swimcap::body
