#include "processing/pipeline/stage_record.h"

#include <openssl/evp.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <memory>
#include <system_error>
#include <type_traits>

#include <fmt/format.h>

#include "common/atomic_file.h"
#include "processing/io/input_error.h"

#ifndef SWIMCAP_VERSION
#define SWIMCAP_VERSION "unknown"
#endif

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

std::string Hex(const unsigned char* data, unsigned size) {
  std::string out;
  out.reserve(size * 2);
  for (unsigned i = 0; i < size; ++i) out += fmt::format("{:02x}", data[i]);
  return out;
}

struct DigestDeleter {
  void operator()(EVP_MD_CTX* ctx) const { EVP_MD_CTX_free(ctx); }
};

class Sha256 {
 public:
  Sha256() : ctx_(EVP_MD_CTX_new()) {
    if (!ctx_ || EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr) != 1)
      throw std::runtime_error("SHA-256: OpenSSL digest init failed");
  }
  void Update(const void* data, std::size_t size) { EVP_DigestUpdate(ctx_.get(), data, size); }
  std::string Final() {
    std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
    unsigned size = 0;
    EVP_DigestFinal_ex(ctx_.get(), md.data(), &size);
    return Hex(md.data(), size);
  }

 private:
  std::unique_ptr<EVP_MD_CTX, DigestDeleter> ctx_;
};

std::string HashFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "", "cannot read");
  Sha256 sha;
  std::array<char, 65536> buffer{};
  while (in) {
    in.read(buffer.data(), buffer.size());
    if (in.gcount() > 0) sha.Update(buffer.data(), static_cast<std::size_t>(in.gcount()));
  }
  return sha.Final();
}

std::int64_t MtimeNs(const fs::path& path) {
  const auto t = fs::last_write_time(path);
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

fs::path Absolute(const std::string& path, const std::string& root) {
  const fs::path p(path);
  return p.is_absolute() ? p : fs::path(root) / p;
}

nlohmann::json StampJson(const FileStamp& s) {
  nlohmann::json j = {{"path", s.path}, {"size", s.size}, {"mtime_ns", s.mtime_ns}};
  if (!s.sha256.empty()) j["sha256"] = s.sha256;
  return j;
}

template <typename T>
T Field(const nlohmann::json& j, const char* key, const std::string& source, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw InputError(source, where + key, "missing");
  // nlohmann converts a float to an integer with a plain cast (undefined when it does not
  // fit; found by fuzz_pipeline_config): integer fields must be JSON integers.
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    if (!j.at(key).is_number_integer()) throw InputError(source, where + key, "expected an integer");
  }
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw InputError(source, where + key, "wrong type");
  }
}

FileStamp StampFromJson(const nlohmann::json& j, const std::string& source, const std::string& where) {
  FileStamp s;
  s.path = Field<std::string>(j, "path", source, where);
  s.size = Field<std::int64_t>(j, "size", source, where);
  s.mtime_ns = Field<std::int64_t>(j, "mtime_ns", source, where);
  if (j.contains("sha256")) s.sha256 = Field<std::string>(j, "sha256", source, where);
  return s;
}

}  // namespace

const char* SoftwareVersion() { return SWIMCAP_VERSION; }

FileStamp StampFile(const std::string& path, const std::string& root) {
  std::error_code ec;
  const fs::path p = fs::absolute(fs::path(path), ec);
  if (ec || !fs::is_regular_file(p, ec)) throw InputError(path, "", "not a readable file");
  FileStamp s;
  const fs::path rel = p.lexically_relative(fs::absolute(root));
  s.path = (!rel.empty() && *rel.begin() != "..") ? rel.string() : p.string();
  s.size = static_cast<std::int64_t>(fs::file_size(p));
  s.mtime_ns = MtimeNs(p);
  if (s.size <= kHashLimit) s.sha256 = HashFile(p);
  return s;
}

bool StampMatches(const FileStamp& stamp, const std::string& root) {
  std::error_code ec;
  const fs::path p = Absolute(stamp.path, root);
  if (!fs::is_regular_file(p, ec)) return false;
  const auto size = static_cast<std::int64_t>(fs::file_size(p, ec));
  if (ec || size != stamp.size) return false;
  if (MtimeNs(p) == stamp.mtime_ns) return true;
  return !stamp.sha256.empty() && HashFile(p) == stamp.sha256;
}

std::string StageRecord::OutputsDigest() const {
  // Paths relative to the stage's own folder, so a part's outputs and the merged ones
  // (processed/parts/A-B/<stage>/x vs processed/<stage>/x) have the same digest.
  const std::string marker = "/" + stage + "/";
  Sha256 sha;
  for (const FileStamp& s : outputs) {
    std::string path = s.path;
    if (path.rfind(stage + "/", 0) == 0) path = path.substr(stage.size() + 1);
    else if (auto at = path.find(marker); at != std::string::npos) path = path.substr(at + marker.size());
    const std::string line = fmt::format("{}\t{}\t{}\n", path, s.size, s.sha256);
    sha.Update(line.data(), line.size());
  }
  return sha.Final();
}

nlohmann::json StageRecord::ToJson() const {
  nlohmann::json j;
  j["stage"] = stage;
  j["status"] = status;
  j["software_version"] = software_version;
  j["options"] = options;
  j["first_set"] = first_set;
  j["last_set"] = last_set;
  j["inputs"] = nlohmann::json::array();
  for (const FileStamp& s : inputs) j["inputs"].push_back(StampJson(s));
  j["upstream"] = nlohmann::json::object();
  for (const auto& [name, digest] : upstream) j["upstream"][name] = digest;
  j["outputs"] = nlohmann::json::array();
  for (const FileStamp& s : outputs) j["outputs"].push_back(StampJson(s));
  j["outputs_digest"] = OutputsDigest();
  j["wall_seconds"] = wall_seconds;
  j["summary"] = summary;
  return j;
}

StageRecord StageRecord::FromJson(const nlohmann::json& j, const std::string& source) {
  StageRecord r;
  r.stage = Field<std::string>(j, "stage", source, "");
  r.status = Field<std::string>(j, "status", source, "");
  r.software_version = Field<std::string>(j, "software_version", source, "");
  r.options = j.contains("options") ? j["options"] : nlohmann::json();
  r.first_set = Field<std::int64_t>(j, "first_set", source, "");
  r.last_set = Field<std::int64_t>(j, "last_set", source, "");
  const auto list = [&](const char* key, std::vector<FileStamp>& out) {
    if (!j.contains(key) || !j[key].is_array()) throw InputError(source, key, "missing or not an array");
    for (std::size_t i = 0; i < j[key].size(); ++i)
      out.push_back(StampFromJson(j[key][i], source, fmt::format("{}[{}].", key, i)));
  };
  list("inputs", r.inputs);
  list("outputs", r.outputs);
  if (!j.contains("upstream") || !j["upstream"].is_object()) throw InputError(source, "upstream", "missing");
  for (const auto& [name, digest] : j["upstream"].items()) {
    if (!digest.is_string()) throw InputError(source, "upstream." + name, "not a string");
    r.upstream.emplace_back(name, digest.get<std::string>());
  }
  if (j.contains("wall_seconds") && j["wall_seconds"].is_number()) r.wall_seconds = j["wall_seconds"].get<double>();
  if (j.contains("summary")) r.summary = j["summary"];
  return r;
}

std::optional<StageRecord> ReadStageRecord(const std::string& dir) {
  const std::string path = (fs::path(dir) / "stage.json").string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  auto text = ReadFileToString(path);
  if (!text) throw InputError(path, "", text.error().message);
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded()) throw InputError(path, "", "not valid JSON");
  return StageRecord::FromJson(j, path);
}

void WriteStageRecord(const StageRecord& record, const std::string& dir) {
  const std::string path = (fs::path(dir) / "stage.json").string();
  if (Status st = WriteFileAtomically(path, record.ToJson().dump(1) + "\n"); !st)
    throw InputError(path, "", st.error().message);
}

std::string WhyRerun(const StageRecord& previous, const StageRecord& wanted, const std::string& root) {
  if (previous.status != "done") return "the last run did not finish";
  if (previous.software_version != wanted.software_version)
    return "software version changed (" + previous.software_version + " -> " + wanted.software_version + ")";
  if (previous.options != wanted.options) return "options changed";
  if (previous.first_set != wanted.first_set || previous.last_set != wanted.last_set) return "frame range changed";
  if (previous.upstream != wanted.upstream) return "an earlier stage's outputs changed";
  if (previous.inputs.size() != wanted.inputs.size()) return "the set of input files changed";
  for (std::size_t i = 0; i < wanted.inputs.size(); ++i) {
    if (previous.inputs[i].path != wanted.inputs[i].path) return "the set of input files changed";
    if (!StampMatches(previous.inputs[i], root)) return "input changed: " + previous.inputs[i].path;
  }
  for (const FileStamp& out : previous.outputs)
    if (!StampMatches(out, root)) return "output missing or changed: " + out.path;
  return "";
}

}  // namespace swimcap::processing::pipeline
