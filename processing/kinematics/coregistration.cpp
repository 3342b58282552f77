#include "processing/kinematics/coregistration.h"

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <sstream>
#include <stdexcept>

#include "processing/io/csv.h"
#include "processing/io/input_error.h"

namespace swimcap::kinematics {

std::vector<AnatomicalFrameDefinition> ReadFrameDefinitions(const std::string& path, const body::BodyModel& model) {
  const processing::CsvTable table =
      processing::ReadCsvFile(path, {"segment", "origin", "y_from", "y_to", "z_from", "z_to"});
  std::vector<AnatomicalFrameDefinition> out;
  for (const auto& rec : table.records) {
    AnatomicalFrameDefinition d;
    d.segment = table.Text(rec, 0);
    if (model.FindSegment(d.segment) < 0)
      throw processing::InputError(path, fmt::format("line {}", rec.line), "unknown segment '" + d.segment + "'");
    std::vector<std::string>* lists[5] = {&d.origin, &d.y_from, &d.y_to, &d.z_from, &d.z_to};
    for (int c = 0; c < 5; ++c) {
      std::stringstream ss(table.Text(rec, static_cast<std::size_t>(c + 1)));
      for (std::string name; std::getline(ss, name, ';');) {
        if (!name.empty()) lists[c]->push_back(name);
      }
      if (lists[c]->empty())
        throw processing::InputError(path, fmt::format("line {}", rec.line),
                                     "column '" + table.columns[static_cast<std::size_t>(c + 1)] + "': no marker");
    }
    out.push_back(std::move(d));
  }
  if (out.empty()) throw processing::InputError(path, "", "no segment definitions");
  return out;
}

namespace {

Eigen::Vector3d Mean(const std::vector<std::string>& names, const MarkerFrame& markers, const std::string& segment) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& name : names) {
    const auto it = markers.find(name);
    if (it == markers.end()) throw std::invalid_argument("anatomical frame of " + segment + ": marker " + name + " missing");
    sum += it->second;
  }
  return sum / static_cast<double>(names.size());
}

}  // namespace

Rigid3 AnatomicalFrame(const AnatomicalFrameDefinition& d, const MarkerFrame& markers) {
  const Eigen::Vector3d y = Mean(d.y_to, markers, d.segment) - Mean(d.y_from, markers, d.segment);
  const Eigen::Vector3d zr = Mean(d.z_to, markers, d.segment) - Mean(d.z_from, markers, d.segment);
  const Eigen::Vector3d x = y.cross(zr);
  if (y.norm() < 1e-3 || zr.norm() < 1e-3 || x.norm() < 1e-6)
    throw std::invalid_argument("anatomical frame of " + d.segment + ": degenerate axes (markers coincide or align)");
  Rigid3 frame;
  frame.rotation.col(0) = x.normalized();
  frame.rotation.col(1) = y.normalized();
  frame.rotation.col(2) = frame.rotation.col(0).cross(frame.rotation.col(1));
  frame.translation = Mean(d.origin, markers, d.segment);
  return frame;
}

MarkerFrame MarkersAt(const TrajectorySet& markers, std::size_t index) {
  MarkerFrame out;
  for (const auto& t : markers.trajectories) out[t.name] = t.points.at(index);
  return out;
}

Coregistration Coregister(const body::BodyModel& model, const body::BodyPose& static_technical,
                          const std::vector<AnatomicalFrameDefinition>& definitions, const MarkerFrame& static_markers) {
  Coregistration c;
  c.definitions = definitions;
  for (const auto& d : definitions) {
    const int s = model.FindSegment(d.segment);
    if (s < 0) throw std::invalid_argument("Coregister: unknown segment " + d.segment);
    c.technical_from_anatomical.push_back(static_technical.world_from_segment.at(static_cast<std::size_t>(s)).Inverse() *
                                          AnatomicalFrame(d, static_markers));
  }
  return c;
}

std::vector<Rigid3> ApplyCoregistration(const body::BodyModel& model, const Coregistration& c,
                                        const body::BodyPose& technical) {
  std::vector<Rigid3> out;
  for (std::size_t i = 0; i < c.definitions.size(); ++i) {
    const int s = model.FindSegment(c.definitions[i].segment);
    out.push_back(technical.world_from_segment.at(static_cast<std::size_t>(s)) * c.technical_from_anatomical[i]);
  }
  return out;
}

std::map<std::string, body::ClinicalAngles> AnatomicalJointAngles(
    const body::BodyModel& model, const std::vector<AnatomicalFrameDefinition>& definitions,
    const std::vector<Rigid3>& world_from_anatomical) {
  if (world_from_anatomical.size() != definitions.size())
    throw std::invalid_argument("AnatomicalJointAngles: one frame per definition expected");
  std::map<int, std::size_t> of_segment;
  for (std::size_t i = 0; i < definitions.size(); ++i) of_segment[model.FindSegment(definitions[i].segment)] = i;
  std::map<std::string, body::ClinicalAngles> out;
  for (const auto& [s, i] : of_segment) {
    const int p = model.segments.at(static_cast<std::size_t>(s)).parent;
    const auto parent = of_segment.find(p);
    if (p < 0 || parent == of_segment.end()) continue;
    const Eigen::Matrix3d joint =
        world_from_anatomical[parent->second].rotation.transpose() * world_from_anatomical[i].rotation;
    out[model.segments[static_cast<std::size_t>(s)].joint] =
        body::ClinicalFromJointRotation(model.segments[static_cast<std::size_t>(s)], joint);
  }
  return out;
}

}  // namespace swimcap::kinematics
