// JSON files written by programs (manifest.json per node per take, session manifests):
// read into nlohmann::json with errors naming the file and the byte offset, and written
// atomically so a crash never leaves half a manifest (see common/atomic_file.h).
#pragma once

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "common/result.h"

namespace swimcap {

/// Parses JSON text. Syntax errors: "<source>: JSON syntax error at byte 118 (line 7,
/// column 3): <what the parser expected>".
Result<nlohmann::json> ParseJson(std::string_view text, const std::string& source_name);

/// Reads and parses a JSON file (kNotFound when it does not exist).
Result<nlohmann::json> ReadJsonFile(const std::string& path);

/// Serializes `value` (indent < 0: compact, else pretty with that indent, plus a final
/// newline) and replaces `path` atomically: temporary file, fsync, rename, fsync of the
/// directory. After a crash the file is the old or the new version, never a mix; a stale
/// hidden temporary (".<name>.tmp.<pid>.<n>") may remain beside it. Strings must be valid
/// UTF-8; otherwise nothing is written and the error says so.
Status WriteJsonFileAtomically(const nlohmann::json& value, const std::string& path, int indent = 2);

}  // namespace swimcap
