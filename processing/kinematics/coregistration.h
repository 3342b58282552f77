// Co-registration with a marker-based system (the reference study's gait procedure):
// in a static trial seen by both systems, each segment's fixed transform from the
// markerless technical frame (the tracked segment frame) to the marker-based anatomical
// frame is computed; in dynamic trials it turns tracked poses into anatomical frames, so
// joint angles are compared in the same anatomical convention.
//
// Anatomical frames from markers (frame definitions file, CSV, one row per segment):
//   segment,origin,y_from,y_to,z_from,z_to
//   right_thigh,RHJC,RKNL;RKNM,RHJC,RKNM,RKNL
// each field a ';'-separated list of marker names whose mean is taken. y (superior) =
// mean(y_to) - mean(y_from); z' = mean(z_to) - mean(z_from) (to the subject's right);
// x = y x z' (anterior), z = x x y: the ISB axes of common/body. Segment names are the
// model's; joint angles between two defined segments use the child's joint conventions.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/body/body_model.h"
#include "common/camera.h"
#include "common/time.h"
#include "processing/kinematics/kinematics.h"

namespace swimcap::kinematics {

struct AnatomicalFrameDefinition {
  std::string segment;
  std::vector<std::string> origin, y_from, y_to, z_from, z_to;
};

/// Reads a definitions file; throws processing::InputError naming the file and line
/// (unknown segment for `model`, empty marker list).
std::vector<AnatomicalFrameDefinition> ReadFrameDefinitions(const std::string& path, const body::BodyModel& model);

using MarkerFrame = std::map<std::string, Eigen::Vector3d>;  ///< marker name -> world point, m

/// world_from_anatomical of one definition. Throws std::invalid_argument naming the
/// segment and marker when a marker is missing or the axes are degenerate (< 1 mm).
Rigid3 AnatomicalFrame(const AnatomicalFrameDefinition& definition, const MarkerFrame& markers);

/// Markers of instant `index` of a trajectory set (e.g. a .trc).
MarkerFrame MarkersAt(const TrajectorySet& markers, std::size_t index);

struct Coregistration {
  std::vector<AnatomicalFrameDefinition> definitions;
  /// Per definition: technical_from_anatomical, fixed in the segment.
  std::vector<Rigid3> technical_from_anatomical;
};

/// From one static instant: technical_from_anatomical = world_from_technical^-1 *
/// world_from_anatomical for every defined segment.
Coregistration Coregister(const body::BodyModel& model, const body::BodyPose& static_technical,
                          const std::vector<AnatomicalFrameDefinition>& definitions, const MarkerFrame& static_markers);

/// world_from_anatomical per definition for a tracked (technical) pose.
std::vector<Rigid3> ApplyCoregistration(const body::BodyModel& model, const Coregistration& coregistration,
                                        const body::BodyPose& technical);

/// Grood & Suntay angles (radians, clinical signs of `model`) of every defined segment
/// whose anatomical parent is defined too; key = the child's joint name.
std::map<std::string, body::ClinicalAngles> AnatomicalJointAngles(
    const body::BodyModel& model, const std::vector<AnatomicalFrameDefinition>& definitions,
    const std::vector<Rigid3>& world_from_anatomical);

}  // namespace swimcap::kinematics
