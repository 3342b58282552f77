#include "capture/recording/sidecar/manifest.h"

#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/time.h"

namespace swimcap::capture::recording {

namespace {

using nlohmann::json;

json TimeJson(std::int64_t ns) { return ns == kInvalidTimeNs ? json(nullptr) : json(ns); }

// Reads fields of one JSON object, naming the path of the first problem.
class ObjectReader {
 public:
  ObjectReader(const json& object, std::string path) : object_(object), path_(std::move(path)) {}

  const std::string& path() const { return path_; }

  Status CheckObject() const {
    if (!object_.is_object()) return Fail(path_, "expected an object");
    return OkStatus();
  }

  /// Rejects keys this version does not define (a typo must not be silently ignored).
  Status CheckKeys(std::initializer_list<const char*> known) const {
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      bool found = false;
      for (const char* k : known) found = found || it.key() == k;
      if (!found) return Fail(path_ + "." + it.key(), "unknown key");
    }
    return OkStatus();
  }

  Status String(const char* key, std::string& out) const {
    SWIMCAP_ASSIGN_OR_RETURN(const json* v, Get(key));
    if (!v->is_string()) return Fail(Path(key), "expected a string");
    out = v->get<std::string>();
    return OkStatus();
  }
  template <typename T>
  Status Integer(const char* key, T& out) const {
    SWIMCAP_ASSIGN_OR_RETURN(const json* v, Get(key));
    if (!v->is_number_integer()) return Fail(Path(key), "expected an integer");
    if constexpr (std::is_unsigned_v<T>) {
      if (v->is_number_unsigned()) {
        out = static_cast<T>(v->get<std::uint64_t>());
        if (static_cast<std::uint64_t>(out) != v->get<std::uint64_t>()) return Fail(Path(key), "out of range");
        return OkStatus();
      }
      if (v->get<std::int64_t>() < 0) return Fail(Path(key), "must not be negative");
      out = static_cast<T>(v->get<std::int64_t>());
      if (static_cast<std::int64_t>(out) != v->get<std::int64_t>()) return Fail(Path(key), "out of range");
    } else {
      if (v->is_number_unsigned() && v->get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) {
        return Fail(Path(key), "out of range");
      }
      const std::int64_t wide = v->get<std::int64_t>();
      out = static_cast<T>(wide);
      if (static_cast<std::int64_t>(out) != wide) return Fail(Path(key), "out of range");
    }
    return OkStatus();
  }
  /// An int64 nanosecond time that may be null (unknown).
  Status Time(const char* key, std::int64_t& out) const {
    SWIMCAP_ASSIGN_OR_RETURN(const json* v, Get(key));
    if (v->is_null()) {
      out = kInvalidTimeNs;
      return OkStatus();
    }
    SWIMCAP_RETURN_IF_ERROR(Integer(key, out));
    if (out == kInvalidTimeNs) return Fail(Path(key), "reserved value");
    return OkStatus();
  }
  Result<const json*> Get(const char* key) const {
    auto it = object_.find(key);
    if (it == object_.end()) return Fail(Path(key), "missing");
    return &*it;
  }
  std::string Path(const char* key) const { return path_ + "." + key; }

  static Error Fail(const std::string& path, const char* what) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: {}", path, what);
  }

 private:
  const json& object_;
  std::string path_;
};

Status ReadFormat(const json& j, const std::string& path, ManifestFormat& f) {
  ObjectReader r(j, path);
  SWIMCAP_RETURN_IF_ERROR(r.CheckObject());
  SWIMCAP_RETURN_IF_ERROR(
      r.CheckKeys({"pixel_format", "width", "height", "rate_num", "rate_den", "field_order"}));
  SWIMCAP_RETURN_IF_ERROR(r.String("pixel_format", f.pixel_format));
  SWIMCAP_RETURN_IF_ERROR(r.Integer("width", f.width));
  SWIMCAP_RETURN_IF_ERROR(r.Integer("height", f.height));
  SWIMCAP_RETURN_IF_ERROR(r.Integer("rate_num", f.rate_num));
  SWIMCAP_RETURN_IF_ERROR(r.Integer("rate_den", f.rate_den));
  SWIMCAP_RETURN_IF_ERROR(r.String("field_order", f.field_order));
  if (f.width <= 0 || f.height <= 0) return ObjectReader::Fail(path, "width and height must be positive");
  if (f.rate_num <= 0 || f.rate_den <= 0) return ObjectReader::Fail(path, "rate must be positive");
  return OkStatus();
}

Status ReadCamera(const json& j, const std::string& path, ManifestCamera& c) {
  ObjectReader r(j, path);
  SWIMCAP_RETURN_IF_ERROR(r.CheckObject());
  SWIMCAP_RETURN_IF_ERROR(r.CheckKeys({"name", "backend", "device_id", "model", "vendor", "serial",
                                       "format", "container", "codec", "files", "frames_csv",
                                       "frames_written", "drops", "first_session_ns",
                                       "last_session_ns", "status", "error"}));
  SWIMCAP_RETURN_IF_ERROR(r.String("name", c.name));
  if (c.name.empty()) return ObjectReader::Fail(r.Path("name"), "must not be empty");
  SWIMCAP_RETURN_IF_ERROR(r.String("backend", c.backend));
  SWIMCAP_RETURN_IF_ERROR(r.String("device_id", c.device_id));
  SWIMCAP_RETURN_IF_ERROR(r.String("model", c.model));
  SWIMCAP_RETURN_IF_ERROR(r.String("vendor", c.vendor));
  SWIMCAP_RETURN_IF_ERROR(r.String("serial", c.serial));
  SWIMCAP_ASSIGN_OR_RETURN(const json* format, r.Get("format"));
  SWIMCAP_RETURN_IF_ERROR(ReadFormat(*format, r.Path("format"), c.format));
  SWIMCAP_RETURN_IF_ERROR(r.String("container", c.container));
  if (c.container != "matroska" && c.container != "dv") {
    return ObjectReader::Fail(r.Path("container"), "expected \"matroska\" or \"dv\"");
  }
  SWIMCAP_RETURN_IF_ERROR(r.String("codec", c.codec));
  SWIMCAP_ASSIGN_OR_RETURN(const json* files, r.Get("files"));
  if (!files->is_array()) return ObjectReader::Fail(r.Path("files"), "expected an array");
  c.files.clear();
  for (std::size_t i = 0; i < files->size(); ++i) {
    const json& f = (*files)[i];
    const std::string fpath = fmt::format("{}[{}]", r.Path("files"), i);
    if (!f.is_string()) return ObjectReader::Fail(fpath, "expected a string");
    std::string name = f.get<std::string>();
    // File names are relative to the take folder: no escaping it.
    if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..") {
      return ObjectReader::Fail(fpath, "expected a plain file name");
    }
    c.files.push_back(std::move(name));
  }
  SWIMCAP_RETURN_IF_ERROR(r.String("frames_csv", c.frames_csv));
  if (c.frames_csv.empty() || c.frames_csv.find('/') != std::string::npos) {
    return ObjectReader::Fail(r.Path("frames_csv"), "expected a plain file name");
  }
  SWIMCAP_RETURN_IF_ERROR(r.Integer("frames_written", c.frames_written));
  SWIMCAP_ASSIGN_OR_RETURN(const json* drops, r.Get("drops"));
  ObjectReader d(*drops, r.Path("drops"));
  SWIMCAP_RETURN_IF_ERROR(d.CheckObject());
  SWIMCAP_RETURN_IF_ERROR(d.CheckKeys({"device", "queue_full", "damaged"}));
  SWIMCAP_RETURN_IF_ERROR(d.Integer("device", c.drops.device));
  SWIMCAP_RETURN_IF_ERROR(d.Integer("queue_full", c.drops.queue_full));
  SWIMCAP_RETURN_IF_ERROR(d.Integer("damaged", c.drops.damaged));
  SWIMCAP_RETURN_IF_ERROR(r.Time("first_session_ns", c.first_session_ns));
  SWIMCAP_RETURN_IF_ERROR(r.Time("last_session_ns", c.last_session_ns));
  SWIMCAP_RETURN_IF_ERROR(r.String("status", c.status));
  if (c.status != "recording" && c.status != "ok" && c.status != "error") {
    return ObjectReader::Fail(r.Path("status"), "expected \"recording\", \"ok\" or \"error\"");
  }
  SWIMCAP_RETURN_IF_ERROR(r.String("error", c.error));
  return OkStatus();
}

Status ReadManifestJson(const json& j, Manifest& m) {
  ObjectReader r(j, "$");
  SWIMCAP_RETURN_IF_ERROR(r.CheckObject());
  SWIMCAP_ASSIGN_OR_RETURN(const json* format, r.Get("format"));
  if (!format->is_string() || format->get<std::string>() != "swimcap-take-manifest") {
    return ObjectReader::Fail("$.format", "expected \"swimcap-take-manifest\"");
  }
  SWIMCAP_RETURN_IF_ERROR(r.Integer("version", m.version));
  if (m.version != kManifestVersion) {
    return MakeError(ErrorCode::kUnsupported, "$.version: manifest version {} (this build reads {})",
                     m.version, kManifestVersion);
  }
  SWIMCAP_RETURN_IF_ERROR(r.CheckKeys({"format", "version", "take", "node", "state", "software_version",
                                       "created_utc", "start_session_ns", "stop_session_ns",
                                       "clock", "cameras"}));
  SWIMCAP_RETURN_IF_ERROR(r.String("take", m.take));
  SWIMCAP_RETURN_IF_ERROR(r.String("node", m.node));
  SWIMCAP_RETURN_IF_ERROR(r.String("state", m.state));
  if (m.state != "recording" && m.state != "stopped" && m.state != "failed") {
    return ObjectReader::Fail("$.state", "expected \"recording\", \"stopped\" or \"failed\"");
  }
  SWIMCAP_RETURN_IF_ERROR(r.String("software_version", m.software_version));
  SWIMCAP_RETURN_IF_ERROR(r.String("created_utc", m.created_utc));
  SWIMCAP_RETURN_IF_ERROR(r.Time("start_session_ns", m.start_session_ns));
  SWIMCAP_RETURN_IF_ERROR(r.Time("stop_session_ns", m.stop_session_ns));
  SWIMCAP_ASSIGN_OR_RETURN(const json* clock, r.Get("clock"));
  ObjectReader c(*clock, "$.clock");
  SWIMCAP_RETURN_IF_ERROR(c.CheckObject());
  SWIMCAP_RETURN_IF_ERROR(c.CheckKeys({"mapping", "session_clock", "offset_ns", "uncertainty_ns", "samples_file"}));
  SWIMCAP_RETURN_IF_ERROR(c.String("mapping", m.clock.mapping));
  SWIMCAP_RETURN_IF_ERROR(c.String("session_clock", m.clock.session_clock));
  SWIMCAP_RETURN_IF_ERROR(c.Integer("offset_ns", m.clock.offset_ns));
  SWIMCAP_RETURN_IF_ERROR(c.Integer("uncertainty_ns", m.clock.uncertainty_ns));
  SWIMCAP_RETURN_IF_ERROR(c.String("samples_file", m.clock.samples_file));
  SWIMCAP_ASSIGN_OR_RETURN(const json* cameras, r.Get("cameras"));
  if (!cameras->is_array()) return ObjectReader::Fail("$.cameras", "expected an array");
  m.cameras.clear();
  for (std::size_t i = 0; i < cameras->size(); ++i) {
    ManifestCamera cam;
    SWIMCAP_RETURN_IF_ERROR(ReadCamera((*cameras)[i], fmt::format("$.cameras[{}]", i), cam));
    for (const auto& other : m.cameras) {
      if (other.name == cam.name) {
        return MakeError(ErrorCode::kInvalidArgument, "$.cameras[{}].name: duplicate camera '{}'", i,
                         cam.name);
      }
    }
    m.cameras.push_back(std::move(cam));
  }
  return OkStatus();
}

}  // namespace

const ManifestCamera* Manifest::Find(const std::string& camera) const {
  for (const auto& c : cameras) {
    if (c.name == camera) return &c;
  }
  return nullptr;
}

std::string ManifestToJson(const Manifest& m) {
  json cams = json::array();
  for (const auto& c : m.cameras) {
    cams.push_back({
        {"name", c.name},
        {"backend", c.backend},
        {"device_id", c.device_id},
        {"model", c.model},
        {"vendor", c.vendor},
        {"serial", c.serial},
        {"format",
         {{"pixel_format", c.format.pixel_format},
          {"width", c.format.width},
          {"height", c.format.height},
          {"rate_num", c.format.rate_num},
          {"rate_den", c.format.rate_den},
          {"field_order", c.format.field_order}}},
        {"container", c.container},
        {"codec", c.codec},
        {"files", c.files},
        {"frames_csv", c.frames_csv},
        {"frames_written", c.frames_written},
        {"drops", {{"device", c.drops.device}, {"queue_full", c.drops.queue_full}, {"damaged", c.drops.damaged}}},
        {"first_session_ns", TimeJson(c.first_session_ns)},
        {"last_session_ns", TimeJson(c.last_session_ns)},
        {"status", c.status},
        {"error", c.error},
    });
  }
  json j = {
      {"format", "swimcap-take-manifest"},
      {"version", m.version},
      {"take", m.take},
      {"node", m.node},
      {"state", m.state},
      {"software_version", m.software_version},
      {"created_utc", m.created_utc},
      {"start_session_ns", TimeJson(m.start_session_ns)},
      {"stop_session_ns", TimeJson(m.stop_session_ns)},
      {"clock",
       {{"mapping", m.clock.mapping},
        {"session_clock", m.clock.session_clock},
        {"offset_ns", m.clock.offset_ns},
        {"uncertainty_ns", m.clock.uncertainty_ns},
        {"samples_file", m.clock.samples_file}}},
      {"cameras", cams},
  };
  return j.dump(2) + "\n";
}

Result<Manifest> ParseManifest(std::string_view text, const std::string& source) {
  json j;
  try {
    j = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    // e.byte is the 1-based offset of the failure; turn it into line:column.
    std::size_t line = 1, column = 1;
    const std::size_t end = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    for (std::size_t i = 0; i < end; ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    return MakeError(ErrorCode::kInvalidArgument, "{}:{}:{}: invalid JSON: {}", source, line,
                     column, e.what());
  } catch (const json::exception& e) {
    // out_of_range 406: a number too large for a double (found by fuzz_take_manifest).
    return MakeError(ErrorCode::kInvalidArgument, "{}: invalid JSON: {}", source, e.what());
  }
  Manifest m;
  if (auto st = ReadManifestJson(j, m); !st) return st.error().Context(source);
  return m;
}

Result<Manifest> ReadManifest(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "{}: cannot open manifest", path);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return MakeError(ErrorCode::kIo, "{}: read error", path);
  return ParseManifest(ss.str(), path);
}

Status WriteManifest(const std::string& path, const Manifest& manifest) {
  return ::swimcap::WriteFileAtomically(path, ManifestToJson(manifest));
}

}  // namespace swimcap::capture::recording
