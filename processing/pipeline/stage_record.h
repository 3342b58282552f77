// The record each pipeline stage leaves in TAKE/processed/<stage>/stage.json: the options
// it ran with, every input file (size, modification time, and the SHA-256 of files up to
// 4 MiB), the records of the stages it read from, its output files, the software version
// and the frame-set range. `run` skips a stage whose record says it finished with the same
// options, software version and range, whose inputs are unchanged and whose outputs are
// still there; anything else reruns it (and, through the upstream digests, everything
// after it).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace swimcap::processing::pipeline {

/// What the software version of a record is compared against.
const char* SoftwareVersion();

struct FileStamp {
  std::string path;         ///< relative to the record's root (the take folder) when inside it
  std::int64_t size = 0;
  std::int64_t mtime_ns = 0;
  std::string sha256;       ///< hex, files <= kHashLimit only; empty otherwise
};
inline constexpr std::int64_t kHashLimit = 4 << 20;

/// Stamps a file (throws InputError naming it when it cannot be read). `root` makes the
/// recorded path relative when the file lies under it.
FileStamp StampFile(const std::string& path, const std::string& root);
/// True when the file at stamp.path (under `root`) still matches: same size and mtime, or
/// same size and same content hash.
bool StampMatches(const FileStamp& stamp, const std::string& root);

struct StageRecord {
  std::string stage;
  std::string status;            ///< "done" (complete) or "running" (interrupted)
  std::string software_version;
  nlohmann::json options;        ///< the stage's options, as used
  std::int64_t first_set = 0;    ///< frame-set range covered, inclusive
  std::int64_t last_set = -1;
  std::vector<FileStamp> inputs;
  /// Upstream stage name -> digest of its record's outputs, sorted by name.
  std::vector<std::pair<std::string, std::string>> upstream;
  std::vector<FileStamp> outputs;
  double wall_seconds = 0;
  nlohmann::json summary;        ///< stage figures for the report (free-form)

  /// SHA-256 over the outputs' paths (relative to the stage folder), sizes and hashes: what
  /// downstream records hold.
  std::string OutputsDigest() const;
  nlohmann::json ToJson() const;
  /// Throws InputError naming `source` and the field.
  static StageRecord FromJson(const nlohmann::json& json, const std::string& source);
};

/// Reads <dir>/stage.json; nullopt when absent. Throws InputError when it is malformed.
std::optional<StageRecord> ReadStageRecord(const std::string& dir);
/// Writes <dir>/stage.json atomically.
void WriteStageRecord(const StageRecord& record, const std::string& dir);

/// Why `previous` does not stand for a run with `wanted`'s options, range and inputs
/// ("" when it does: the stage can be skipped).
std::string WhyRerun(const StageRecord& previous, const StageRecord& wanted, const std::string& root);

}  // namespace swimcap::processing::pipeline
