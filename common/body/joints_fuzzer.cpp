// libFuzzer target `joints`: ParseJointsFile must never crash, and every model it accepts
// must be a tree that forward kinematics can pose and that encodes and parses again.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/body/joints_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace body = swimcap::body;
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  auto model = body::ParseJointsFile(input, "fuzz.json");
  if (!model.ok()) return 0;
  const body::BodyPose pose = body::ForwardKinematics(*model, body::Posture::Rest(*model));
  const body::PosedPrimitives solid = body::Pose(*model, pose);
  if (solid.capsules.size() != model->capsules.size()) __builtin_trap();
  auto again = body::ParseJointsFile(body::EncodeJointsFile(*model), "fuzz-again.json");
  if (!again.ok() || again->segments.size() != model->segments.size()) __builtin_trap();
  return 0;
}
