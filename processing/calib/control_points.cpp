#include "processing/calib/control_points.h"

#include <set>
#include <utility>

#include <fmt/format.h>

#include "processing/io/csv.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::calib {
namespace {

const std::vector<std::string> kPointColumns = {"name", "x", "y", "z"};
const std::vector<std::string> kObservationColumns = {"camera", "point", "u", "v"};

ControlPoints PointsFromTable(const CsvTable& table) {
  ControlPoints points;
  points.source = table.source;
  std::map<std::string, int> first_line;
  for (const CsvRecord& record : table.records) {
    const std::string& name = table.Text(record, 0);
    const Eigen::Vector3d p(table.Number(record, 1), table.Number(record, 2), table.Number(record, 3));
    if (auto [it, inserted] = first_line.emplace(name, record.line); !inserted)
      throw InputError(table.source, fmt::format("line {}: column 'name'", record.line),
                       fmt::format("duplicate control point '{}' (also on line {})", name, it->second));
    points.point_in_world[name] = p;
  }
  if (points.point_in_world.empty()) throw InputError(table.source, "", "no control points");
  return points;
}

Observations ObservationsFromTable(const CsvTable& table) {
  Observations observations;
  observations.source = table.source;
  std::map<std::pair<std::string, std::string>, int> first_line;
  for (const CsvRecord& record : table.records) {
    Observation o;
    o.camera = table.Text(record, 0);
    o.point = table.Text(record, 1);
    o.pixel = {table.Number(record, 2), table.Number(record, 3)};
    o.line = record.line;
    if (auto [it, inserted] = first_line.emplace(std::make_pair(o.camera, o.point), o.line); !inserted)
      throw InputError(table.source, fmt::format("line {}", o.line),
                       fmt::format("camera '{}' observes point '{}' twice (also on line {})", o.camera, o.point,
                                   it->second));
    observations.rows.push_back(std::move(o));
  }
  if (observations.rows.empty()) throw InputError(table.source, "", "no observations");
  return observations;
}

std::string JoinNames(const std::set<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

}  // namespace

ControlPoints ParseControlPoints(const std::string& text, const std::string& source) {
  return PointsFromTable(ParseCsv(text, source, kPointColumns));
}
ControlPoints ReadControlPoints(const std::string& path) { return PointsFromTable(ReadCsvFile(path, kPointColumns)); }
Observations ParseObservations(const std::string& text, const std::string& source) {
  return ObservationsFromTable(ParseCsv(text, source, kObservationColumns));
}
Observations ReadObservations(const std::string& path) {
  return ObservationsFromTable(ReadCsvFile(path, kObservationColumns));
}

void CheckConsistent(const Observations& observations, const ControlPoints& points, const Rig& rig) {
  std::set<std::string> cameras, point_names;
  for (const auto& c : rig.cameras) cameras.insert(c.name);
  for (const auto& [name, p] : points.point_in_world) point_names.insert(name);
  for (const Observation& o : observations.rows) {
    if (cameras.count(o.camera) == 0)
      throw InputError(observations.source, fmt::format("line {}: column 'camera'", o.line),
                       fmt::format("camera '{}' is not in the intrinsics (cameras there: {})", o.camera,
                                   JoinNames(cameras)));
    if (point_names.count(o.point) == 0)
      throw InputError(observations.source, fmt::format("line {}: column 'point'", o.line),
                       fmt::format("point '{}' is not in {}", o.point, points.source));
  }
}

std::string FormatControlPoints(const ControlPoints& points) {
  std::string out = "name,x,y,z\n";
  for (const auto& [name, p] : points.point_in_world)
    out += fmt::format("{},{:.9g},{:.9g},{:.9g}\n", name, p.x(), p.y(), p.z());
  return out;
}

std::string FormatObservations(const Observations& observations) {
  std::string out = "camera,point,u,v\n";
  for (const Observation& o : observations.rows)
    out += fmt::format("{},{},{:.6f},{:.6f}\n", o.camera, o.point, o.pixel.x(), o.pixel.y());
  return out;
}

}  // namespace swimcap::processing::calib
