// The joints file: a body model as JSON — segment tree (parents), joint centres, joint
// limits and sign conventions, landmarks and the primitives — so the processor can use a
// model (with a PLY mesh labelled by the same segment indices) as its tracking model.
// Format: docs/body-model.md "Joints file". Lengths in metres, angles in radians.
#pragma once

#include <string>
#include <string_view>

#include "common/body/body_model.h"
#include "common/result.h"

namespace swimcap::body {

inline constexpr const char* kJointsFileFormat = "swimcap-body-model";
inline constexpr int kJointsFileVersion = 1;

std::string EncodeJointsFile(const BodyModel& model);
/// Parses and validates; errors name the file and the JSON field, e.g.
/// "model.json: segments[3].limits.flexion: min 1.2 > max 0.5".
Result<BodyModel> ParseJointsFile(std::string_view text, const std::string& name = "<memory>");

Status WriteJointsFile(const BodyModel& model, const std::string& path);
Result<BodyModel> ReadJointsFile(const std::string& path);

}  // namespace swimcap::body
