#include "common/body/joints_file.h"

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/body/rotation.h"

namespace swimcap::body {

namespace {

using nlohmann::json;

constexpr const char* kDofNames[3] = {"flexion", "adduction", "internal_rotation"};
constexpr const char* kDofAxes[3] = {"z", "x", "y"};

json Vec(const Eigen::Vector3d& v) {
  return json::array({v.x(), v.y(), v.z()});
}

// Validation helpers: each returns an Error naming `file: path`.
class Checker {
 public:
  explicit Checker(const std::string& file) : file_(file) {}

  Error Fail(const std::string& path, const std::string& what) const {
    return MakeError(ErrorCode::kInvalidArgument, "{}: {}: {}", file_, path, what);
  }

  Result<const json*> Field(const json& object, const std::string& path, const char* key,
                            bool required = true) const {
    if (!object.is_object()) return Fail(path, "expected an object");
    auto it = object.find(key);
    if (it == object.end()) {
      if (!required) return static_cast<const json*>(nullptr);
      return Fail(path.empty() ? key : path + "." + key, "missing");
    }
    return &*it;
  }

  Result<double> Number(const json& value, const std::string& path) const {
    if (!value.is_number())
      return Fail(path, fmt::format("expected a number, got {}", value.type_name()));
    const double v = value.get<double>();
    if (!std::isfinite(v)) return Fail(path, "not finite");
    return v;
  }

  Result<std::string> String(const json& value, const std::string& path) const {
    if (!value.is_string())
      return Fail(path, fmt::format("expected a string, got {}", value.type_name()));
    return value.get<std::string>();
  }

  Result<Eigen::Vector3d> Vector(const json& value, const std::string& path) const {
    if (!value.is_array() || value.size() != 3) return Fail(path, "expected an array of 3 numbers");
    Eigen::Vector3d v;
    for (int k = 0; k < 3; ++k) {
      SWIMCAP_ASSIGN_OR_RETURN(v[k], Number(value[k], fmt::format("{}[{}]", path, k)));
    }
    return v;
  }

  Result<const json*> Array(const json& object, const std::string& path, const char* key) const {
    SWIMCAP_ASSIGN_OR_RETURN(const json* value, Field(object, path, key));
    if (!value->is_array()) return Fail(path.empty() ? key : path + "." + key, "expected an array");
    return value;
  }

 private:
  const std::string& file_;
};

Result<int> SegmentIndex(const Checker& check, const std::map<std::string, int>& index,
                         const json& value, const std::string& path) {
  SWIMCAP_ASSIGN_OR_RETURN(std::string name, check.String(value, path));
  auto it = index.find(name);
  if (it == index.end()) return check.Fail(path, fmt::format("unknown segment '{}'", name));
  return it->second;
}

}  // namespace

std::string EncodeJointsFile(const BodyModel& model) {
  json root;
  root["format"] = kJointsFileFormat;
  root["version"] = kJointsFileVersion;
  root["units"] = {{"length", "m"}, {"angle", "rad"}};
  root["frames"] =
      "segment frames: x anterior, y superior, z right in the rest posture; origin at the "
      "joint to the parent; parent_from_segment rotation = Rz(flexion axis) Rx Ry(long axis), "
      "clinical angle = sign * Cardan angle";
  root["height"] = model.height;
  root["standing_root_height"] = model.standing_root_height;
  json segments = json::array();
  for (std::size_t i = 0; i < model.segments.size(); ++i) {
    const Segment& s = model.segments[i];
    json j;
    j["index"] = i;
    j["name"] = s.name;
    if (s.parent < 0) {
      j["parent"] = nullptr;
    } else {
      j["parent"] = model.segments[s.parent].name;
      j["joint"] = s.joint;
      j["joint_centre_in_parent"] = Vec(s.joint_centre_in_parent);
      json dofs = json::array();
      for (int k = 0; k < 3; ++k) {
        dofs.push_back({{"name", kDofNames[k]},
                        {"axis", kDofAxes[k]},
                        {"sign", s.clinical_sign[k]},
                        {"min", s.limits[k].min},
                        {"max", s.limits[k].max}});
      }
      j["dofs"] = dofs;
    }
    segments.push_back(j);
  }
  root["segments"] = segments;
  json landmarks = json::array();
  for (const Landmark& l : model.landmarks) {
    landmarks.push_back({{"name", l.name},
                         {"segment", model.segments.at(l.segment).name},
                         {"point_in_segment", Vec(l.point_in_segment)}});
  }
  root["landmarks"] = landmarks;
  json capsules = json::array();
  for (const SegmentCapsule& c : model.capsules) {
    capsules.push_back({{"segment", model.segments.at(c.segment).name},
                        {"a_in_segment", Vec(c.a_in_segment)},
                        {"b_in_segment", Vec(c.b_in_segment)},
                        {"radius", c.radius}});
  }
  json ellipsoids = json::array();
  for (const SegmentEllipsoid& e : model.ellipsoids) {
    ellipsoids.push_back(
        {{"segment", model.segments.at(e.segment).name},
         {"centre_in_segment", Vec(e.centre_in_segment)},
         {"segment_from_ellipsoid_rotation_vector", Vec(LogSO3(e.segment_from_ellipsoid))},
         {"radii", Vec(e.radii)}});
  }
  root["capsules"] = capsules;
  root["ellipsoids"] = ellipsoids;
  return root.dump(2) + "\n";
}

Result<BodyModel> ParseJointsFile(std::string_view text, const std::string& name) {
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: not valid JSON (byte {}): {}", name, e.byte,
                     e.what());
  } catch (const json::exception& e) {
    // e.g. out_of_range 406 for a number too large for a double (found by fuzzing).
    return MakeError(ErrorCode::kInvalidArgument, "{}: not valid JSON: {}", name, e.what());
  }
  const Checker check(name);
  if (!root.is_object()) return check.Fail("(top level)", "expected an object");
  SWIMCAP_ASSIGN_OR_RETURN(const json* format, check.Field(root, "", "format"));
  SWIMCAP_ASSIGN_OR_RETURN(std::string format_name, check.String(*format, "format"));
  if (format_name != kJointsFileFormat) {
    return check.Fail("format",
                      fmt::format("is '{}', expected '{}'", format_name, kJointsFileFormat));
  }
  SWIMCAP_ASSIGN_OR_RETURN(const json* version, check.Field(root, "", "version"));
  if (!version->is_number_integer() || version->get<long long>() != kJointsFileVersion) {
    return check.Fail("version", fmt::format("is {}, this build reads version {}", version->dump(),
                                             kJointsFileVersion));
  }
  BodyModel model;
  if (auto h = check.Field(root, "", "height", false); h.ok() && *h) {
    SWIMCAP_ASSIGN_OR_RETURN(model.height, check.Number(**h, "height"));
  }
  if (auto h = check.Field(root, "", "standing_root_height", false); h.ok() && *h) {
    SWIMCAP_ASSIGN_OR_RETURN(model.standing_root_height, check.Number(**h, "standing_root_height"));
  }

  SWIMCAP_ASSIGN_OR_RETURN(const json* segments, check.Array(root, "", "segments"));
  if (segments->empty()) return check.Fail("segments", "is empty");
  std::map<std::string, int> index;
  for (std::size_t i = 0; i < segments->size(); ++i) {
    const json& j = (*segments)[i];
    const std::string path = fmt::format("segments[{}]", i);
    Segment s;
    SWIMCAP_ASSIGN_OR_RETURN(const json* seg_name, check.Field(j, path, "name"));
    SWIMCAP_ASSIGN_OR_RETURN(s.name, check.String(*seg_name, path + ".name"));
    if (s.name.empty()) return check.Fail(path + ".name", "is empty");
    if (index.count(s.name))
      return check.Fail(path + ".name", fmt::format("'{}' used twice", s.name));
    if (auto idx = check.Field(j, path, "index", false); idx.ok() && *idx) {
      if (!(*idx)->is_number_integer() || (*idx)->get<long long>() != static_cast<long long>(i)) {
        return check.Fail(path + ".index",
                          fmt::format("is {}, expected {} (segments are listed in index order)",
                                      (*idx)->dump(), i));
      }
    }
    SWIMCAP_ASSIGN_OR_RETURN(const json* parent, check.Field(j, path, "parent"));
    if (parent->is_null()) {
      if (model.root() >= 0) {
        return check.Fail(path + ".parent", fmt::format("second root (already '{}')",
                                                        model.segments[model.root()].name));
      }
      s.parent = -1;
    } else {
      SWIMCAP_ASSIGN_OR_RETURN(std::string parent_name, check.String(*parent, path + ".parent"));
      auto it = index.find(parent_name);
      if (it == index.end()) {
        return check.Fail(
            path + ".parent",
            fmt::format("'{}' is not an earlier segment (parents come first)", parent_name));
      }
      s.parent = it->second;
      SWIMCAP_ASSIGN_OR_RETURN(const json* joint, check.Field(j, path, "joint"));
      SWIMCAP_ASSIGN_OR_RETURN(s.joint, check.String(*joint, path + ".joint"));
      SWIMCAP_ASSIGN_OR_RETURN(const json* centre, check.Field(j, path, "joint_centre_in_parent"));
      SWIMCAP_ASSIGN_OR_RETURN(s.joint_centre_in_parent,
                               check.Vector(*centre, path + ".joint_centre_in_parent"));
      SWIMCAP_ASSIGN_OR_RETURN(const json* dofs, check.Array(j, path, "dofs"));
      if (dofs->size() != 3)
        return check.Fail(path + ".dofs",
                          "expected 3 entries (flexion, adduction, internal_rotation)");
      for (int k = 0; k < 3; ++k) {
        const json& d = (*dofs)[k];
        const std::string dof_path = fmt::format("{}.dofs[{}]", path, k);
        SWIMCAP_ASSIGN_OR_RETURN(const json* dof_name, check.Field(d, dof_path, "name"));
        SWIMCAP_ASSIGN_OR_RETURN(std::string dof_string,
                                 check.String(*dof_name, dof_path + ".name"));
        if (dof_string != kDofNames[k]) {
          return check.Fail(dof_path + ".name",
                            fmt::format("is '{}', expected '{}'", dof_string, kDofNames[k]));
        }
        if (auto axis = check.Field(d, dof_path, "axis", false); axis.ok() && *axis) {
          SWIMCAP_ASSIGN_OR_RETURN(std::string axis_name, check.String(**axis, dof_path + ".axis"));
          if (axis_name != kDofAxes[k]) {
            return check.Fail(dof_path + ".axis",
                              fmt::format("is '{}', expected '{}'", axis_name, kDofAxes[k]));
          }
        }
        SWIMCAP_ASSIGN_OR_RETURN(const json* sign, check.Field(d, dof_path, "sign"));
        SWIMCAP_ASSIGN_OR_RETURN(double sign_value, check.Number(*sign, dof_path + ".sign"));
        if (sign_value != 1 && sign_value != -1)
          return check.Fail(dof_path + ".sign", "must be 1 or -1");
        s.clinical_sign[k] = sign_value;
        SWIMCAP_ASSIGN_OR_RETURN(const json* min, check.Field(d, dof_path, "min"));
        SWIMCAP_ASSIGN_OR_RETURN(const json* max, check.Field(d, dof_path, "max"));
        SWIMCAP_ASSIGN_OR_RETURN(s.limits[k].min, check.Number(*min, dof_path + ".min"));
        SWIMCAP_ASSIGN_OR_RETURN(s.limits[k].max, check.Number(*max, dof_path + ".max"));
        if (s.limits[k].min > s.limits[k].max) {
          return check.Fail(dof_path,
                            fmt::format("min {} > max {}", s.limits[k].min, s.limits[k].max));
        }
      }
    }
    index[s.name] = static_cast<int>(i);
    model.segments.push_back(std::move(s));
  }
  if (model.root() < 0) return check.Fail("segments", "no root (a segment with \"parent\": null)");

  if (auto landmarks = check.Field(root, "", "landmarks", false); landmarks.ok() && *landmarks) {
    if (!(*landmarks)->is_array()) return check.Fail("landmarks", "expected an array");
    for (std::size_t i = 0; i < (*landmarks)->size(); ++i) {
      const json& j = (**landmarks)[i];
      const std::string path = fmt::format("landmarks[{}]", i);
      Landmark l;
      SWIMCAP_ASSIGN_OR_RETURN(const json* n, check.Field(j, path, "name"));
      SWIMCAP_ASSIGN_OR_RETURN(l.name, check.String(*n, path + ".name"));
      SWIMCAP_ASSIGN_OR_RETURN(const json* seg, check.Field(j, path, "segment"));
      SWIMCAP_ASSIGN_OR_RETURN(l.segment, SegmentIndex(check, index, *seg, path + ".segment"));
      SWIMCAP_ASSIGN_OR_RETURN(const json* p, check.Field(j, path, "point_in_segment"));
      SWIMCAP_ASSIGN_OR_RETURN(l.point_in_segment, check.Vector(*p, path + ".point_in_segment"));
      model.landmarks.push_back(std::move(l));
    }
  }
  SWIMCAP_ASSIGN_OR_RETURN(const json* capsules, check.Array(root, "", "capsules"));
  for (std::size_t i = 0; i < capsules->size(); ++i) {
    const json& j = (*capsules)[i];
    const std::string path = fmt::format("capsules[{}]", i);
    SegmentCapsule c;
    SWIMCAP_ASSIGN_OR_RETURN(const json* seg, check.Field(j, path, "segment"));
    SWIMCAP_ASSIGN_OR_RETURN(c.segment, SegmentIndex(check, index, *seg, path + ".segment"));
    SWIMCAP_ASSIGN_OR_RETURN(const json* a, check.Field(j, path, "a_in_segment"));
    SWIMCAP_ASSIGN_OR_RETURN(c.a_in_segment, check.Vector(*a, path + ".a_in_segment"));
    SWIMCAP_ASSIGN_OR_RETURN(const json* b, check.Field(j, path, "b_in_segment"));
    SWIMCAP_ASSIGN_OR_RETURN(c.b_in_segment, check.Vector(*b, path + ".b_in_segment"));
    SWIMCAP_ASSIGN_OR_RETURN(const json* r, check.Field(j, path, "radius"));
    SWIMCAP_ASSIGN_OR_RETURN(c.radius, check.Number(*r, path + ".radius"));
    if (!(c.radius > 0)) return check.Fail(path + ".radius", "must be > 0");
    model.capsules.push_back(c);
  }
  SWIMCAP_ASSIGN_OR_RETURN(const json* ellipsoids, check.Array(root, "", "ellipsoids"));
  for (std::size_t i = 0; i < ellipsoids->size(); ++i) {
    const json& j = (*ellipsoids)[i];
    const std::string path = fmt::format("ellipsoids[{}]", i);
    SegmentEllipsoid e;
    SWIMCAP_ASSIGN_OR_RETURN(const json* seg, check.Field(j, path, "segment"));
    SWIMCAP_ASSIGN_OR_RETURN(e.segment, SegmentIndex(check, index, *seg, path + ".segment"));
    SWIMCAP_ASSIGN_OR_RETURN(const json* c, check.Field(j, path, "centre_in_segment"));
    SWIMCAP_ASSIGN_OR_RETURN(e.centre_in_segment, check.Vector(*c, path + ".centre_in_segment"));
    SWIMCAP_ASSIGN_OR_RETURN(const json* rv,
                             check.Field(j, path, "segment_from_ellipsoid_rotation_vector"));
    SWIMCAP_ASSIGN_OR_RETURN(Eigen::Vector3d rotation_vector,
                             check.Vector(*rv, path + ".segment_from_ellipsoid_rotation_vector"));
    e.segment_from_ellipsoid = ExpSO3(rotation_vector);
    SWIMCAP_ASSIGN_OR_RETURN(const json* radii, check.Field(j, path, "radii"));
    SWIMCAP_ASSIGN_OR_RETURN(e.radii, check.Vector(*radii, path + ".radii"));
    if (!(e.radii.minCoeff() > 0)) return check.Fail(path + ".radii", "must all be > 0");
    model.ellipsoids.push_back(e);
  }
  return model;
}

Status WriteJointsFile(const BodyModel& model, const std::string& path) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) return MakeError(ErrorCode::kIo, "{}: cannot open for writing", path);
  out << EncodeJointsFile(model);
  out.close();
  if (!out) return MakeError(ErrorCode::kIo, "{}: write failed", path);
  return OkStatus();
}

Result<BodyModel> ReadJointsFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "{}: cannot open", path);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return ParseJointsFile(buffer.str(), path);
}

}  // namespace swimcap::body
