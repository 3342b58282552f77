// The co-registration stage's files (format in coregistration_stage.h): the marker map
// (TOML, or CSV through coregistration.h ReadFrameDefinitions) and COREG.json. Kept apart
// from the stage, with text entry points, so the readers can be fuzzed on their own
// (tests/fuzz/coregistration_fuzzer.cpp).
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "processing/kinematics/coregistration.h"

namespace swimcap::processing::kinematics {

/// The five marker lists of a definition, in file order, and their key names.
inline constexpr std::array<const char*, 5> kMarkerListNames = {"origin", "y_from", "y_to", "z_from", "z_to"};
inline std::array<std::vector<std::string>*, 5> MarkerLists(::swimcap::kinematics::AnatomicalFrameDefinition& d) {
  return {&d.origin, &d.y_from, &d.y_to, &d.z_from, &d.z_to};
}

/// Reads a marker map (TOML, or CSV when the name ends in .csv) for `model`. Throws
/// InputError naming the file, the key or line and the segment.
std::vector<::swimcap::kinematics::AnatomicalFrameDefinition> ReadMarkerMap(const std::string& path,
                                                                            const body::BodyModel& model);
/// The TOML marker map from text; `source` names it in errors.
std::vector<::swimcap::kinematics::AnatomicalFrameDefinition> ParseMarkerMapToml(std::string_view text,
                                                                                 const std::string& source,
                                                                                 const body::BodyModel& model);

/// COREG.json as text (what WriteCoregistrationFile writes).
std::string EncodeCoregistration(const ::swimcap::kinematics::Coregistration& coregistration);
void WriteCoregistrationFile(const ::swimcap::kinematics::Coregistration& coregistration, const std::string& path);
/// Throws InputError naming the file and field; segments must exist in `model`.
::swimcap::kinematics::Coregistration ReadCoregistrationFile(const std::string& path, const body::BodyModel& model);
::swimcap::kinematics::Coregistration ParseCoregistration(std::string_view text, const std::string& source,
                                                          const body::BodyModel& model);

}  // namespace swimcap::processing::kinematics
