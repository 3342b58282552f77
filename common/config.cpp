#include "common/config.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <toml.hpp>

#include "common/atomic_file.h"

namespace swimcap::config {

using TomlValue = toml::basic_value<toml::discard_comments, std::map, std::vector>;

namespace detail {

struct State {
  struct Message {
    std::uint32_t line = 0;  // 0: no line (e.g. a key missing from the top level)
    std::string text;
  };
  std::string source;
  TomlValue root;
  std::vector<Message> errors;
  std::set<std::string> touched;                       // full paths the program asked for
  std::map<std::string, std::set<std::string>> asked;  // table path -> keys asked there
  bool finished = false;

  void Record(std::uint32_t line, const std::string& path, const std::string& message) {
    std::string where = line > 0 ? fmt::format("{}:{}", source, line) : source;
    errors.push_back({line, fmt::format("{}: key '{}': {}", where, path, message)});
  }
};

}  // namespace detail

namespace {

constexpr int kMaxNesting = 64;

const TomlValue& Value(const void* node) { return *static_cast<const TomlValue*>(node); }

std::string Join(const std::string& table_path, std::string_view key) {
  if (table_path.empty()) return std::string(key);
  return table_path + "." + std::string(key);
}

std::uint32_t LineOf(const TomlValue& value) {
  return static_cast<std::uint32_t>(value.location().line());
}

std::uint32_t TableLine(const void* node, const std::string& path) {
  // The root table's location is just the first line of the file: say nothing instead.
  if (node == nullptr || path.empty()) return 0;
  return LineOf(Value(node));
}

std::string Describe(const TomlValue& v) {
  switch (v.type()) {
    case toml::value_t::boolean: return fmt::format("a boolean ({})", v.as_boolean());
    case toml::value_t::integer: return fmt::format("an integer ({})", v.as_integer());
    case toml::value_t::floating: return fmt::format("a float ({})", v.as_floating());
    case toml::value_t::string: {
      std::string s = v.as_string().str;
      if (s.size() > 40) s = s.substr(0, 37) + "...";
      return fmt::format("a string (\"{}\")", s);
    }
    case toml::value_t::offset_datetime:
    case toml::value_t::local_datetime:
    case toml::value_t::local_date:
    case toml::value_t::local_time: return "a date/time";
    case toml::value_t::array: return "an array";
    case toml::value_t::table: return "a table";
    case toml::value_t::empty: break;
  }
  return "nothing";
}

std::size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  std::iota(row.begin(), row.end(), 0);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

/// The closest candidate within 2 edits (and closer than the word's own length), or "".
std::string Suggest(std::string_view word, const std::vector<std::string_view>& candidates) {
  std::string best;
  std::size_t best_distance = 3;
  for (std::string_view candidate : candidates) {
    const std::size_t d = EditDistance(word, candidate);
    if (d < best_distance && d < word.size() && d < candidate.size()) {
      best_distance = d;
      best = std::string(candidate);
    }
  }
  return best;
}

std::vector<std::string> SplitKey(std::string_view key) {
  std::vector<std::string> parts;
  std::size_t begin = 0;
  for (;;) {
    const std::size_t dot = key.find('.', begin);
    parts.emplace_back(key.substr(begin, dot == std::string_view::npos ? std::string_view::npos : dot - begin));
    if (dot == std::string_view::npos) break;
    begin = dot + 1;
  }
  return parts;
}

// toml11 3.7 parses inline arrays and tables recursively; bound the depth before it does so
// a hostile file cannot overflow the stack. Strings and comments are skipped.
std::optional<Error> CheckNesting(std::string_view text, const std::string& source) {
  enum class S { kNormal, kComment, kBasic, kLiteral, kMultiBasic, kMultiLiteral } s = S::kNormal;
  int depth = 0;
  std::uint32_t line = 1;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') ++line;
    const bool triple_quote = text.compare(i, 3, "\"\"\"") == 0;
    const bool triple_apostrophe = text.compare(i, 3, "'''") == 0;
    switch (s) {
      case S::kNormal:
        if (c == '#') s = S::kComment;
        else if (triple_quote) { s = S::kMultiBasic; i += 2; }
        else if (triple_apostrophe) { s = S::kMultiLiteral; i += 2; }
        else if (c == '"') s = S::kBasic;
        else if (c == '\'') s = S::kLiteral;
        else if (c == '[' || c == '{') {
          if (++depth > kMaxNesting)
            return Error{ErrorCode::kInvalidArgument,
                         fmt::format("{}:{}: arrays and tables nested deeper than {} levels", source,
                                     line, kMaxNesting)};
        } else if ((c == ']' || c == '}') && depth > 0) {
          --depth;
        }
        break;
      case S::kComment:
        if (c == '\n') s = S::kNormal;
        break;
      case S::kBasic:
        if (c == '\\') ++i;
        else if (c == '"' || c == '\n') s = S::kNormal;
        break;
      case S::kLiteral:
        if (c == '\'' || c == '\n') s = S::kNormal;
        break;
      case S::kMultiBasic:
        if (c == '\\') ++i;
        else if (triple_quote) { s = S::kNormal; i += 2; }
        break;
      case S::kMultiLiteral:
        if (triple_apostrophe) { s = S::kNormal; i += 2; }
        break;
    }
  }
  return std::nullopt;
}

// TOML files must be UTF-8, and toml11 3.7 reads past its buffer on invalid UTF-8 inside a
// literal string ('...' or '''...'''; found by fuzz_config), so check before it parses.
// Strict: no overlong forms, no surrogates, nothing above U+10FFFF.
std::optional<Error> CheckUtf8(std::string_view text, const std::string& source) {
  std::uint32_t line = 1;
  for (std::size_t i = 0; i < text.size();) {
    const auto byte = static_cast<unsigned char>(text[i]);
    if (byte == '\n') ++line;
    if (byte < 0x80) {
      ++i;
      continue;
    }
    std::size_t length = 0;
    std::uint32_t code = 0, min = 0;
    if ((byte & 0xE0) == 0xC0) { length = 2; code = byte & 0x1F; min = 0x80; }
    else if ((byte & 0xF0) == 0xE0) { length = 3; code = byte & 0x0F; min = 0x800; }
    else if ((byte & 0xF8) == 0xF0) { length = 4; code = byte & 0x07; min = 0x10000; }
    bool valid = length != 0 && i + length <= text.size();
    for (std::size_t k = 1; valid && k < length; ++k) {
      const auto next = static_cast<unsigned char>(text[i + k]);
      valid = (next & 0xC0) == 0x80;
      code = (code << 6) | (next & 0x3F);
    }
    valid = valid && code >= min && code <= 0x10FFFF && !(code >= 0xD800 && code <= 0xDFFF);
    if (!valid)
      return Error{ErrorCode::kInvalidArgument,
                   fmt::format("{}:{}: not valid UTF-8 (byte 0x{:02X}); TOML files must be UTF-8",
                               source, line, byte)};
    i += length;
  }
  return std::nullopt;
}

// toml11's what() is a multi-line report:
//   [error] toml::parse_key_value_pair: missing value after key-value separator '='
//    --> node.toml
//      |
//    2 | b =
//      |     ^--- expected value, but got nothing
// Keep the first line without the function name, the first annotation and the line number.
Error SyntaxError(const toml::exception& e, const std::string& source) {
  const std::string what = e.what();
  std::string headline = what.substr(0, what.find('\n'));
  if (headline.rfind("[error] ", 0) == 0) headline = headline.substr(8);
  if (headline.rfind("toml::", 0) == 0) {
    const std::size_t colon = headline.find(": ");
    if (colon != std::string::npos) headline = headline.substr(colon + 2);
  }
  std::string detail;
  const std::size_t mark = what.find("^--- ");
  if (mark != std::string::npos) detail = what.substr(mark + 5, what.find('\n', mark) - mark - 5);
  const std::uint32_t line = static_cast<std::uint32_t>(e.location().line());
  std::string message = line > 0 ? fmt::format("{}:{}: TOML syntax error: {}", source, line, headline)
                                  : fmt::format("{}: TOML syntax error: {}", source, headline);
  if (!detail.empty()) message += " (" + detail + ")";
  return Error{ErrorCode::kInvalidArgument, message};
}

constexpr std::pair<std::string_view, std::int64_t> kDurationUnits[] = {
    {"ns", 1},
    {"us", 1000},
    {"\xC2\xB5s", 1000},  // µs
    {"ms", 1000000},
    {"s", 1000000000},
    {"min", 60LL * 1000000000},
    {"h", 3600LL * 1000000000},
};

}  // namespace

// ---- durations ------------------------------------------------------------------------

Result<Duration> ParseDuration(std::string_view text) {
  const auto fail = [&](std::string_view why) {
    return MakeError(ErrorCode::kInvalidArgument, "invalid duration \"{}\": {}", text, why);
  };
  std::size_t i = 0;
  while (i < text.size() && text[i] == ' ') ++i;
  bool negative = false;
  if (i < text.size() && (text[i] == '-' || text[i] == '+')) negative = text[i++] == '-';
  std::int64_t whole = 0;
  std::size_t whole_digits = 0;
  for (; i < text.size() && text[i] >= '0' && text[i] <= '9'; ++i, ++whole_digits) {
    if (__builtin_mul_overflow(whole, 10, &whole) || __builtin_add_overflow(whole, text[i] - '0', &whole))
      return fail("too large");
  }
  std::int64_t fraction = 0, fraction_scale = 1;
  std::size_t fraction_digits = 0;
  if (i < text.size() && text[i] == '.') {
    for (++i; i < text.size() && text[i] >= '0' && text[i] <= '9'; ++i, ++fraction_digits) {
      if (fraction_digits >= 18) return fail("too many decimal places");
      fraction = fraction * 10 + (text[i] - '0');
      fraction_scale *= 10;
    }
  }
  if (whole_digits + fraction_digits == 0) return fail("expected a number followed by a unit, e.g. \"250ms\"");
  while (i < text.size() && text[i] == ' ') ++i;
  std::string_view unit = text.substr(i);
  while (!unit.empty() && unit.back() == ' ') unit.remove_suffix(1);
  if (unit.empty()) {
    if (whole == 0 && fraction == 0) return Duration(0);
    return fail("missing unit (ns, us, ms, s, min, h), e.g. \"250ms\"");
  }
  std::int64_t ns_per_unit = 0;
  for (const auto& [name, ns] : kDurationUnits) {
    if (unit == name) ns_per_unit = ns;
  }
  if (ns_per_unit == 0) return fail(fmt::format("unknown unit '{}' (use ns, us, ms, s, min, h)", unit));
  std::int64_t total = 0;
  if (__builtin_mul_overflow(whole, ns_per_unit, &total)) return fail("too large (beyond +-292 years)");
  if (fraction != 0) {
    // fraction / fraction_scale units, exactly: reduce ns_per_unit / fraction_scale first.
    const std::int64_t g = std::gcd(ns_per_unit, fraction_scale);
    const std::int64_t scale = fraction_scale / g;
    if (fraction % scale != 0) return fail("finer than 1 ns");
    std::int64_t part = 0;
    if (__builtin_mul_overflow(fraction / scale, ns_per_unit / g, &part) ||
        __builtin_add_overflow(total, part, &total))
      return fail("too large (beyond +-292 years)");
  }
  return Duration(negative ? -total : total);
}

std::string FormatDurationForConfig(Duration d) {
  const std::int64_t ns = d.count();
  if (ns == 0) return "0s";
  constexpr std::pair<std::string_view, std::int64_t> kUnits[] = {
      {"h", 3600LL * 1000000000}, {"min", 60LL * 1000000000}, {"s", 1000000000},
      {"ms", 1000000},            {"us", 1000},               {"ns", 1}};
  for (const auto& [name, unit] : kUnits) {
    if (ns % unit == 0) return fmt::format("{}{}", ns / unit, name);
  }
  return fmt::format("{}ns", ns);
}

// ---- ConfigTable ----------------------------------------------------------------------

detail::Slot ConfigTable::Find(std::string_view key, bool required) {
  const std::vector<std::string> parts = SplitKey(key);
  const void* table = node_;
  std::string table_path = path_;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const std::string full = Join(table_path, parts[i]);
    state_->asked[table_path].insert(parts[i]);
    state_->touched.insert(full);
    const TomlValue* found = nullptr;
    if (table != nullptr) {
      const auto& entries = Value(table).as_table();
      const auto it = entries.find(parts[i]);
      if (it != entries.end()) found = &it->second;
    }
    if (found == nullptr) {
      if (required) {
        // Name the rest of the key too: "camera.fps" when [camera] itself is missing.
        const std::string whole = Join(path_, key);
        state_->Record(TableLine(table, table_path), whole,
                       table_path.empty() ? "missing required key" : "missing required key (in the table starting here)");
      }
      return {nullptr, Join(path_, key)};
    }
    if (i + 1 == parts.size()) return {found, full};
    if (!found->is_table()) {
      state_->Record(LineOf(*found), full, "expected a table, got " + Describe(*found));
      return {nullptr, Join(path_, key)};
    }
    table = found;
    table_path = full;
  }
  return {nullptr, Join(path_, key)};
}

std::optional<bool> ConfigTable::AsBool(const detail::Slot& slot) {
  const TomlValue& v = Value(slot.node);
  if (!v.is_boolean()) {
    state_->Record(LineOf(v), slot.path, "expected true or false, got " + Describe(v));
    return std::nullopt;
  }
  return v.as_boolean();
}

std::optional<std::int64_t> ConfigTable::AsInt(const detail::Slot& slot, std::int64_t min, std::int64_t max) {
  const TomlValue& v = Value(slot.node);
  if (!v.is_integer()) {
    state_->Record(LineOf(v), slot.path, "expected an integer, got " + Describe(v));
    return std::nullopt;
  }
  const std::int64_t value = v.as_integer();
  // toml11 3.7 saturates integers that overflow 64 bits to these two values.
  if (value == std::numeric_limits<std::int64_t>::max() || value == std::numeric_limits<std::int64_t>::min()) {
    state_->Record(LineOf(v), slot.path, "integer out of the 64-bit range");
    return std::nullopt;
  }
  if (value < min || value > max) {
    // Bounds are the caller's range intersected with the limits of the target type.
    constexpr std::int64_t kLowest = std::numeric_limits<std::int64_t>::lowest();
    constexpr std::int64_t kHighest = std::numeric_limits<std::int64_t>::max();
    std::string message;
    if (min != kLowest && max != kHighest) message = fmt::format("must be in [{}, {}], got {}", min, max, value);
    else if (min != kLowest) message = fmt::format("must be at least {}, got {}", min, value);
    else message = fmt::format("must be at most {}, got {}", max, value);
    state_->Record(LineOf(v), slot.path, message);
    return std::nullopt;
  }
  return value;
}

std::optional<double> ConfigTable::AsDouble(const detail::Slot& slot, const Range<double>& range) {
  const TomlValue& v = Value(slot.node);
  if (!v.is_floating() && !v.is_integer()) {
    state_->Record(LineOf(v), slot.path, "expected a number, got " + Describe(v));
    return std::nullopt;
  }
  const double value = v.is_floating() ? v.as_floating() : static_cast<double>(v.as_integer());
  // toml11 3.7 turns floats that overflow into +-DBL_MAX.
  if (!std::isfinite(value) || std::abs(value) == std::numeric_limits<double>::max()) {
    state_->Record(LineOf(v), slot.path, fmt::format("must be a finite number, got {}", value));
    return std::nullopt;
  }
  const bool low = range.min && value < *range.min;
  const bool high = range.max && value > *range.max;
  if (low || high) {
    std::string message;
    if (range.min && range.max) message = fmt::format("must be in [{}, {}], got {}", *range.min, *range.max, value);
    else if (low) message = fmt::format("must be at least {}, got {}", *range.min, value);
    else message = fmt::format("must be at most {}, got {}", *range.max, value);
    state_->Record(LineOf(v), slot.path, message);
    return std::nullopt;
  }
  return value;
}

std::optional<std::string> ConfigTable::AsString(const detail::Slot& slot) {
  const TomlValue& v = Value(slot.node);
  if (!v.is_string()) {
    state_->Record(LineOf(v), slot.path, "expected a string, got " + Describe(v));
    return std::nullopt;
  }
  return v.as_string().str;
}

std::optional<Duration> ConfigTable::AsDuration(const detail::Slot& slot, const Range<Duration>& range) {
  const TomlValue& v = Value(slot.node);
  Duration value{0};
  if (v.is_integer() && v.as_integer() == 0) {
    value = Duration(0);
  } else if (!v.is_string()) {
    state_->Record(LineOf(v), slot.path,
                   "expected a duration with a unit as a string, e.g. \"250ms\", got " + Describe(v));
    return std::nullopt;
  } else {
    auto parsed = ParseDuration(v.as_string().str);
    if (!parsed) {
      state_->Record(LineOf(v), slot.path, parsed.error().message);
      return std::nullopt;
    }
    value = *parsed;
  }
  const bool low = range.min && value < *range.min;
  const bool high = range.max && value > *range.max;
  if (low || high) {
    std::string message;
    if (range.min && range.max)
      message = fmt::format("must be in [{}, {}], got {}", FormatDurationForConfig(*range.min),
                            FormatDurationForConfig(*range.max), FormatDurationForConfig(value));
    else if (low) message = fmt::format("must be at least {}, got {}", FormatDurationForConfig(*range.min), FormatDurationForConfig(value));
    else message = fmt::format("must be at most {}, got {}", FormatDurationForConfig(*range.max), FormatDurationForConfig(value));
    state_->Record(LineOf(v), slot.path, message);
    return std::nullopt;
  }
  return value;
}

std::optional<std::size_t> ConfigTable::AsChoice(const detail::Slot& slot,
                                                 const std::vector<std::string_view>& names) {
  auto text = AsString(slot);
  if (!text) return std::nullopt;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == *text) return i;
  }
  std::string list;
  for (std::string_view name : names) list += (list.empty() ? "'" : ", '") + std::string(name) + "'";
  std::string message = fmt::format("must be one of {}, got '{}'", list, *text);
  const std::string suggestion = Suggest(*text, names);
  if (!suggestion.empty()) message += " (did you mean '" + suggestion + "'?)";
  state_->Record(LineOf(Value(slot.node)), slot.path, message);
  return std::nullopt;
}

std::optional<std::vector<detail::Slot>> ConfigTable::Elements(const detail::Slot& slot) {
  const TomlValue& v = Value(slot.node);
  if (!v.is_array()) {
    state_->Record(LineOf(v), slot.path, "expected an array, got " + Describe(v));
    return std::nullopt;
  }
  std::vector<detail::Slot> out;
  const auto& array = v.as_array();
  for (std::size_t i = 0; i < array.size(); ++i) out.push_back({&array[i], fmt::format("{}[{}]", slot.path, i)});
  return out;
}

ConfigTable ConfigTable::Table(std::string_view key) {
  const detail::Slot slot = Find(key, false);
  if (slot.node == nullptr) return ConfigTable(state_, nullptr, slot.path);
  const TomlValue& v = Value(slot.node);
  if (!v.is_table()) {
    state_->Record(LineOf(v), slot.path, "expected a table, got " + Describe(v));
    return ConfigTable(state_, nullptr, slot.path);
  }
  return ConfigTable(state_, slot.node, slot.path);
}

ConfigTable ConfigTable::RequireTable(std::string_view key) {
  const detail::Slot slot = Find(key, true);
  if (slot.node == nullptr) return ConfigTable(state_, nullptr, slot.path);
  return Table(key);
}

std::vector<ConfigTable> ConfigTable::Tables(std::string_view key) {
  const detail::Slot slot = Find(key, false);
  if (slot.node == nullptr) return {};
  const TomlValue& v = Value(slot.node);
  const std::string last = SplitKey(key).back();
  if (!v.is_array()) {
    state_->Record(LineOf(v), slot.path,
                   fmt::format("expected an array of tables ([[{}]]), got {}", last, Describe(v)));
    return {};
  }
  std::vector<ConfigTable> out;
  const auto& array = v.as_array();
  for (std::size_t i = 0; i < array.size(); ++i) {
    const std::string path = fmt::format("{}[{}]", slot.path, i);
    if (!array[i].is_table()) {
      state_->Record(LineOf(array[i]), path,
                     fmt::format("expected a table (a [[{}]] entry), got {}", last, Describe(array[i])));
      continue;
    }
    state_->touched.insert(path);
    out.push_back(ConfigTable(state_, &array[i], path));
  }
  return out;
}

std::map<std::string, std::string> ConfigTable::GetStringMap(std::string_view key) {
  ConfigTable table = Table(key);
  std::map<std::string, std::string> out;
  if (!table.present()) return out;
  for (const auto& [name, v] : Value(table.node_).as_table()) {
    const std::string path = Join(table.path_, name);
    state_->touched.insert(path);
    switch (v.type()) {
      case toml::value_t::string: out[name] = v.as_string().str; break;
      case toml::value_t::integer: out[name] = std::to_string(v.as_integer()); break;
      case toml::value_t::floating: out[name] = fmt::format("{}", v.as_floating()); break;
      case toml::value_t::boolean: out[name] = v.as_boolean() ? "true" : "false"; break;
      default:
        state_->Record(LineOf(v), path, "expected a string, number or boolean, got " + Describe(v));
    }
  }
  return out;
}

bool ConfigTable::Has(std::string_view key) const {
  const void* table = node_;
  for (const std::string& part : SplitKey(key)) {
    if (table == nullptr || !Value(table).is_table()) return false;
    const auto& entries = Value(table).as_table();
    const auto it = entries.find(part);
    if (it == entries.end()) return false;
    table = &it->second;
  }
  return true;
}

std::vector<std::string> ConfigTable::Keys() const {
  std::vector<std::string> out;
  if (node_ == nullptr) return out;
  for (const auto& entry : Value(node_).as_table()) out.push_back(entry.first);
  return out;
}

std::string ConfigTable::PathOf(std::string_view key) const { return Join(path_, key); }

void ConfigTable::Fail(std::string_view key, std::string_view message) {
  const void* table = node_;
  const void* found = nullptr;
  for (const std::string& part : SplitKey(key)) {
    found = nullptr;
    if (table == nullptr || !Value(table).is_table()) break;
    const auto& entries = Value(table).as_table();
    const auto it = entries.find(part);
    if (it == entries.end()) break;
    found = table = &it->second;
  }
  const std::uint32_t line = found != nullptr ? LineOf(Value(found)) : TableLine(node_, path_);
  state_->Record(line, Join(path_, key), std::string(message));
}

// ---- ConfigReader ---------------------------------------------------------------------

ConfigReader::ConfigReader(std::shared_ptr<detail::State> state, const void* root)
    : ConfigTable(std::move(state), root, "") {}

ConfigReader::~ConfigReader() = default;

Result<ConfigReader> ConfigReader::FromString(std::string_view text, const std::string& source_name) {
  if (auto encoding = CheckUtf8(text, source_name)) return *encoding;
  if (auto nesting = CheckNesting(text, source_name)) return *nesting;
  auto state = std::make_shared<detail::State>();
  state->source = source_name;
  try {
    std::istringstream stream{std::string(text)};
    state->root = toml::parse<toml::discard_comments, std::map, std::vector>(stream, source_name);
  } catch (const toml::exception& e) {
    return SyntaxError(e, source_name);
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: cannot parse TOML: {}", source_name, e.what());
  }
  if (!state->root.is_table())
    return MakeError(ErrorCode::kInvalidArgument, "{}: not a TOML table", source_name);
  const void* root = &state->root;
  return ConfigReader(std::move(state), root);
}

Result<ConfigReader> ConfigReader::FromFile(const std::string& path) {
  SWIMCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return FromString(text, path);
}

bool ConfigReader::ok() const { return state_->errors.empty(); }

const std::string& ConfigReader::source_name() const { return state_->source; }

namespace {

void FindUnknown(detail::State& state, const TomlValue& table, const std::string& path) {
  for (const auto& [key, value] : table.as_table()) {
    const std::string full = Join(path, key);
    if (state.touched.count(full) == 0) {
      std::vector<std::string_view> candidates;
      if (const auto asked = state.asked.find(path); asked != state.asked.end()) {
        for (const std::string& name : asked->second) {
          if (table.as_table().count(name) == 0) candidates.push_back(name);  // asked, absent
        }
      }
      std::string message = fmt::format("{}:{}: unknown key '{}'", state.source, LineOf(value), full);
      const std::string suggestion = Suggest(key, candidates);
      if (!suggestion.empty()) message += " (did you mean '" + suggestion + "'?)";
      state.errors.push_back({LineOf(value), message});
    } else if (value.is_table()) {
      FindUnknown(state, value, full);
    } else if (value.is_array()) {
      const auto& array = value.as_array();
      for (std::size_t i = 0; i < array.size(); ++i) {
        const std::string element = fmt::format("{}[{}]", full, i);
        if (array[i].is_table() && state.touched.count(element) != 0) FindUnknown(state, array[i], element);
      }
    }
  }
}

}  // namespace

Status ConfigReader::Finish() {
  if (!state_->finished) {
    state_->finished = true;
    FindUnknown(*state_, state_->root, "");
    std::stable_sort(state_->errors.begin(), state_->errors.end(),
                     [](const auto& a, const auto& b) { return a.line < b.line; });
  }
  if (state_->errors.empty()) return OkStatus();
  std::string message;
  for (const auto& error : state_->errors) message += (message.empty() ? "" : "\n") + error.text;
  return Error{ErrorCode::kInvalidArgument, message};
}

Result<std::string> ReadTomlText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "{}: cannot open", path);
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return MakeError(ErrorCode::kInvalidArgument, "{}: read error", path);
  if (auto encoding = CheckUtf8(text.str(), path)) return *encoding;
  return text.str();
}

}  // namespace swimcap::config
