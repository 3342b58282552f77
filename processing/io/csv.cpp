#include "processing/io/csv.h"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "processing/io/input_error.h"

namespace swimcap::processing {
namespace {

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  }
  return true;
}

std::string Printable(std::string_view s) {
  std::string out;
  for (const char c : s.substr(0, 40)) {
    out += (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) ? '?' : c;
  }
  if (s.size() > 40) out += "...";
  return out;
}

}  // namespace

double CsvTable::Number(const CsvRecord& record, std::size_t column) const {
  const std::string& text = record.fields.at(column);
  const std::string field = fmt::format("line {}: column '{}'", record.line, columns.at(column));
  if (text.empty()) throw InputError(source, field, "expected a number, got an empty field");
  errno = 0;
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE)
    throw InputError(source, field, fmt::format("expected a number, got '{}'", Printable(text)));
  if (!std::isfinite(value)) throw InputError(source, field, "must be finite, got " + text);
  return value;
}

const std::string& CsvTable::Text(const CsvRecord& record, std::size_t column) const {
  const std::string& text = record.fields.at(column);
  if (text.empty())
    throw InputError(source, fmt::format("line {}: column '{}'", record.line, columns.at(column)),
                     "must not be empty");
  return text;
}

CsvTable ParseCsv(std::string_view text, const std::string& source,
                  const std::vector<std::string>& columns) {
  CsvTable table;
  table.source = source;
  table.columns = columns;
  int line_number = 0;
  bool first_record = true;
  while (!text.empty()) {
    const std::size_t eol = text.find('\n');
    std::string_view line = text.substr(0, eol);
    text = eol == std::string_view::npos ? std::string_view() : text.substr(eol + 1);
    ++line_number;
    line = Trim(line);
    if (line.empty() || line.front() == '#') continue;
    if (line.find('\0') != std::string_view::npos)
      throw InputError(source, fmt::format("line {}", line_number), "contains a NUL byte (binary file?)");

    std::vector<std::string> fields;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = line.find(',', start);
      fields.emplace_back(Trim(line.substr(start, comma == std::string_view::npos ? line.npos : comma - start)));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (first_record) {
      first_record = false;
      bool is_header = fields.size() == columns.size();
      for (std::size_t i = 0; is_header && i < fields.size(); ++i)
        is_header = EqualsIgnoreCase(fields[i], columns[i]);
      if (is_header) continue;
    }
    if (fields.size() != columns.size()) {
      std::string expected;
      for (const auto& c : columns) expected += (expected.empty() ? "" : ",") + c;
      throw InputError(source, fmt::format("line {}", line_number),
                       fmt::format("expected {} fields ({}), got {}: '{}'", columns.size(), expected,
                                   fields.size(), Printable(line)));
    }
    table.records.push_back({line_number, std::move(fields)});
  }
  return table;
}

namespace {
std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot open file for reading");
  std::ostringstream contents;
  contents << in.rdbuf();
  if (in.bad()) throw InputError(path, "", "read error");
  return contents.str();
}
}  // namespace

CsvTable ReadCsvFile(const std::string& path, const std::vector<std::string>& columns) {
  return ParseCsv(ReadWholeFile(path), path, columns);
}

CsvTable ParseCsvWithHeader(std::string_view text, const std::string& source) {
  std::string_view rest = text;
  while (!rest.empty()) {
    const std::size_t eol = rest.find('\n');
    const std::string_view line = Trim(rest.substr(0, eol));
    rest = eol == std::string_view::npos ? std::string_view() : rest.substr(eol + 1);
    if (line.empty() || line.front() == '#') continue;
    std::vector<std::string> columns;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = line.find(',', start);
      columns.emplace_back(Trim(line.substr(start, comma == std::string_view::npos ? line.npos : comma - start)));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    return ParseCsv(text, source, columns);
  }
  throw InputError(source, "", "no header line (empty file?)");
}

CsvTable ReadCsvFileWithHeader(const std::string& path) { return ParseCsvWithHeader(ReadWholeFile(path), path); }

int CsvColumnIndex(const CsvTable& table, const std::vector<std::string>& names) {
  for (const std::string& name : names) {
    for (std::size_t i = 0; i < table.columns.size(); ++i) {
      if (EqualsIgnoreCase(table.columns[i], name)) return static_cast<int>(i);
    }
  }
  return -1;
}

}  // namespace swimcap::processing
