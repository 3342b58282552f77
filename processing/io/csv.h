// Small CSV tables of the processing inputs (control points, image observations).
//
// Format accepted: one record per line, fields separated by ',', surrounding spaces and
// tabs trimmed, CRLF tolerated, blank lines and lines starting with '#' skipped. No
// quoting (names must not contain commas). A first record equal to the expected column
// names (case-insensitive) is a header and skipped. Every other record must have exactly
// the expected number of fields; errors name the file and the 1-based line.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace swimcap::processing {

struct CsvRecord {
  int line = 0;                     ///< 1-based line number in the file
  std::vector<std::string> fields;  ///< trimmed, one per expected column
};

struct CsvTable {
  std::string source;                ///< file name used in error messages
  std::vector<std::string> columns;  ///< the expected column names
  std::vector<CsvRecord> records;

  /// Field `column` of record `record` parsed as a finite double; throws InputError
  /// "<file>: line N: column 'x': expected a number, got 'abc'".
  double Number(const CsvRecord& record, std::size_t column) const;
  /// Field as a non-empty string; throws InputError when empty.
  const std::string& Text(const CsvRecord& record, std::size_t column) const;
};

/// Parses CSV text; `source` names it in errors. Throws InputError.
CsvTable ParseCsv(std::string_view text, const std::string& source,
                  const std::vector<std::string>& columns);
/// Reads and parses a file. Throws InputError when it cannot be read.
CsvTable ReadCsvFile(const std::string& path, const std::vector<std::string>& columns);

/// Tables whose header names the columns (layouts that vary, e.g. a leading frame or time
/// column): the first record that is not blank or a comment is the header (fields
/// trimmed) and becomes `columns`. Throws InputError when there is no header line.
CsvTable ParseCsvWithHeader(std::string_view text, const std::string& source);
CsvTable ReadCsvFileWithHeader(const std::string& path);
/// Index of the first of `names` in table.columns, or -1.
int CsvColumnIndex(const CsvTable& table, const std::vector<std::string>& names);

}  // namespace swimcap::processing
