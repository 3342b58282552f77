#include "common/json_file.h"

#include <algorithm>

#include "common/atomic_file.h"

namespace swimcap {

Result<nlohmann::json> ParseJson(std::string_view text, const std::string& source_name) {
  try {
    return nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte is 1-based: the byte the parser stopped at (one past the end for truncation).
    const std::size_t offset = std::min(e.byte > 0 ? e.byte - 1 : 0, text.size());
    const std::string_view before = text.substr(0, offset);
    const std::size_t line = 1 + static_cast<std::size_t>(std::count(before.begin(), before.end(), '\n'));
    const std::size_t last_newline = before.rfind('\n');
    const std::size_t column = offset - (last_newline == std::string_view::npos ? 0 : last_newline + 1) + 1;
    // nlohmann's what(): "[json.exception.parse_error.101] parse error at line 1, column 5:
    // syntax error while parsing value - invalid literal; last read: 'tru,'". Keep the part
    // after the position, which says what was expected.
    std::string what = e.what();
    if (const std::size_t colon = what.find(": "); colon != std::string::npos) what = what.substr(colon + 2);
    return MakeError(ErrorCode::kInvalidArgument, "{}: JSON syntax error at byte {} (line {}, column {}): {}",
                     source_name, offset, line, column, what);
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: cannot parse JSON: {}", source_name, e.what());
  }
}

Result<nlohmann::json> ReadJsonFile(const std::string& path) {
  SWIMCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseJson(text, path);
}

Status WriteJsonFileAtomically(const nlohmann::json& value, const std::string& path, int indent) {
  std::string text;
  try {
    text = value.dump(indent);  // throws type_error 316 on invalid UTF-8 (strict handler)
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: cannot serialize JSON: {}", path, e.what());
  }
  if (indent >= 0) text += '\n';
  return WriteFileAtomically(path, text);
}

}  // namespace swimcap
