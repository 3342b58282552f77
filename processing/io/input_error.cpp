#include "processing/io/input_error.h"

#include <sstream>

namespace swimcap::processing {
namespace {

std::string Join(const std::string& file, const std::string& field, const std::string& message) {
  std::string out;
  if (!file.empty()) out += file + ": ";
  if (!field.empty()) out += field + ": ";
  return out + message;
}

}  // namespace

InputError::InputError(std::string file, std::string field, const std::string& message)
    : std::runtime_error(Join(file, field, message)), file_(std::move(file)), field_(std::move(field)) {}

std::vector<double> ParseNumberList(const std::string& text, const std::string& option) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      out.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw OptionsError(option, "expected comma-separated numbers, got '" + text + "'");
    }
  }
  return out;
}

}  // namespace swimcap::processing
