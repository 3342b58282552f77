#include "processing/kinematics/coregistration_files.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/config.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::kinematics {

namespace kin = ::swimcap::kinematics;
using Json = nlohmann::json;

namespace {
constexpr const char* kFormat = "swimcap-coregistration";
}  // namespace

std::vector<kin::AnatomicalFrameDefinition> ReadMarkerMap(const std::string& path, const body::BodyModel& model) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".csv") return kin::ReadFrameDefinitions(path, model);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot open the file");
  std::stringstream text;
  text << in.rdbuf();
  return ParseMarkerMapToml(text.str(), path, model);
}

std::vector<kin::AnatomicalFrameDefinition> ParseMarkerMapToml(std::string_view text, const std::string& source,
                                                               const body::BodyModel& model) {
  Result<config::ConfigReader> read = config::ConfigReader::FromString(text, source);
  // The reader's messages name the file and line themselves ("map.toml:3: key ...").
  if (!read) throw InputError(source, "", read.error().message);
  config::ConfigReader& reader = *read;
  std::vector<kin::AnatomicalFrameDefinition> out;
  std::set<std::string> seen;
  for (config::ConfigTable table : reader.Tables("segment")) {
    kin::AnatomicalFrameDefinition d;
    d.segment = table.Require<std::string>("name");
    if (!d.segment.empty() && model.FindSegment(d.segment) < 0) {
      table.Fail("name", fmt::format("unknown segment '{}' (not in the model)", d.segment));
    } else if (!d.segment.empty() && !seen.insert(d.segment).second) {
      table.Fail("name", fmt::format("segment '{}' defined twice", d.segment));
    }
    const auto lists = MarkerLists(d);
    for (std::size_t i = 0; i < lists.size(); ++i) {
      *lists[i] = table.RequireList<std::string>(kMarkerListNames[i]);
      if (table.Has(kMarkerListNames[i]) && lists[i]->empty())
        table.Fail(kMarkerListNames[i], fmt::format("segment '{}': no marker", d.segment));
    }
    out.push_back(std::move(d));
  }
  const Status finished = reader.Finish();
  if (!finished) throw InputError(source, "", finished.error().message);
  if (out.empty()) throw InputError(source, "segment", "no [[segment]] table");
  return out;
}

std::string EncodeCoregistration(const kin::Coregistration& c) {
  Json segments = Json::array();
  for (std::size_t i = 0; i < c.definitions.size(); ++i) {
    kin::AnatomicalFrameDefinition d = c.definitions[i];
    Json s;
    s["segment"] = d.segment;
    const auto lists = MarkerLists(d);
    for (std::size_t k = 0; k < lists.size(); ++k) s[kMarkerListNames[k]] = *lists[k];
    const Rigid3& t = c.technical_from_anatomical[i];
    const Eigen::Vector3d r = t.RotationVector();
    s["technical_from_anatomical"] = {{"rotation_vector", {r.x(), r.y(), r.z()}},
                                      {"translation", {t.translation.x(), t.translation.y(), t.translation.z()}}};
    segments.push_back(std::move(s));
  }
  const Json doc = {{"format", kFormat},
                    {"version", 1},
                    {"units", {{"length", "m"}, {"angle", "rad"}}},
                    {"segments", std::move(segments)}};
  return doc.dump(2) + "\n";
}

void WriteCoregistrationFile(const kin::Coregistration& c, const std::string& path) {
  std::ofstream out(path);
  out << EncodeCoregistration(c);
  out.flush();
  if (!out) throw InputError(path, "", "cannot write the file");
}

kin::Coregistration ReadCoregistrationFile(const std::string& path, const body::BodyModel& model) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot open the file");
  std::stringstream text;
  text << in.rdbuf();
  return ParseCoregistration(text.str(), path, model);
}

kin::Coregistration ParseCoregistration(std::string_view text, const std::string& path, const body::BodyModel& model) {
  const Json doc = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) throw InputError(path, "", "not JSON");
  if (!doc.is_object() || !doc.contains("format") || !doc["format"].is_string() || doc["format"] != kFormat)
    throw InputError(path, "format", std::string("expected \"") + kFormat + "\"");
  if (!doc.contains("version") || doc["version"] != 1) throw InputError(path, "version", "expected 1");
  if (!doc.contains("segments") || !doc["segments"].is_array() || doc["segments"].empty())
    throw InputError(path, "segments", "expected a non-empty array");
  kin::Coregistration c;
  std::set<std::string> seen;
  for (std::size_t i = 0; i < doc["segments"].size(); ++i) {
    const Json& s = doc["segments"][i];
    const std::string field = fmt::format("segments[{}]", i);
    auto vec3 = [&](const Json& j, const std::string& name) {
      if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() || !j[2].is_number())
        throw InputError(path, field + "." + name, "expected 3 numbers");
      const Eigen::Vector3d v(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
      if (!v.allFinite()) throw InputError(path, field + "." + name, "not finite");
      return v;
    };
    if (!s.is_object() || !s.contains("segment") || !s["segment"].is_string())
      throw InputError(path, field + ".segment", "expected a segment name");
    kin::AnatomicalFrameDefinition d;
    d.segment = s["segment"].get<std::string>();
    if (model.FindSegment(d.segment) < 0)
      throw InputError(path, field + ".segment", "unknown segment '" + d.segment + "' (not in the track's model)");
    if (!seen.insert(d.segment).second) throw InputError(path, field + ".segment", "segment '" + d.segment + "' twice");
    const auto lists = MarkerLists(d);
    for (std::size_t k = 0; k < lists.size(); ++k) {
      if (!s.contains(kMarkerListNames[k])) continue;
      const Json& list = s[kMarkerListNames[k]];
      if (!list.is_array()) throw InputError(path, field + "." + kMarkerListNames[k], "expected a list of marker names");
      for (const Json& m : list) {
        if (!m.is_string()) throw InputError(path, field + "." + kMarkerListNames[k], "expected marker names");
        lists[k]->push_back(m.get<std::string>());
      }
    }
    if (!s.contains("technical_from_anatomical") || !s["technical_from_anatomical"].is_object())
      throw InputError(path, field + ".technical_from_anatomical", "missing");
    const Json& t = s["technical_from_anatomical"];
    const Eigen::Vector3d r = vec3(t.contains("rotation_vector") ? t["rotation_vector"] : Json(),
                                   "technical_from_anatomical.rotation_vector");
    const Eigen::Vector3d x = vec3(t.contains("translation") ? t["translation"] : Json(),
                                   "technical_from_anatomical.translation");
    c.technical_from_anatomical.push_back(Rigid3::FromRotationVector(r, x));
    c.definitions.push_back(std::move(d));
  }
  return c;
}

}  // namespace swimcap::processing::kinematics
