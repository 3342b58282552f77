// The error model of processing stages (STYLE.md habit 8): bad input throws an InputError
// that names the file, the field (or line) and what is wrong. main() of swimcap-process
// prints what() and exits 1; tests inspect file() and field().
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace swimcap::processing {

class InputError : public std::runtime_error {
 public:
  /// what() = "<file>: <field>: <message>" (parts that are empty are left out).
  InputError(std::string file, std::string field, const std::string& message);

  const std::string& file() const { return file_; }
  /// The field, column or "line N" the problem is in; may be empty (whole file).
  const std::string& field() const { return field_; }

 private:
  std::string file_;
  std::string field_;
};

/// Invalid Options (a CLI flag or config value out of range): what() names the option.
class OptionsError : public std::invalid_argument {
 public:
  OptionsError(const std::string& option, const std::string& message)
      : std::invalid_argument("option " + option + ": " + message) {}
};

/// A comma-separated list of numbers given to `option` (e.g. a `--volume` box); throws
/// OptionsError naming the option and the text when an item is not a number.
std::vector<double> ParseNumberList(const std::string& text, const std::string& option);

}  // namespace swimcap::processing
