// Reading human-edited TOML files (node, server and pipeline configs) onto Options
// structs. Conventions and the error format: docs/configuration.md.
//
//   SWIMCAP_ASSIGN_OR_RETURN(config::ConfigReader reader, config::ConfigReader::FromFile(path));
//   options.fps = reader.Get<int>("camera.fps", options.fps, {1, 240});
//   options.lead = reader.Get<Duration>("trigger.lead", Milliseconds(250), {Milliseconds(0), Seconds(5)});
//   options.root = reader.Require<std::string>("output.root");
//   options.mode = reader.GetEnum("trigger.mode", Mode::kScheduled,
//                                 {{"scheduled", Mode::kScheduled}, {"immediate", Mode::kImmediate}});
//   for (config::ConfigTable camera : reader.Tables("cameras")) {
//     CameraOptions& c = options.cameras.emplace_back();
//     c.backend = camera.Require<std::string>("backend");
//     c.device_options = camera.GetStringMap("options");
//   }
//   SWIMCAP_RETURN_IF_ERROR(reader.Finish());  // every problem at once, unknown keys included
//
// Getters never throw and never stop at the first problem: a missing, mistyped or
// out-of-range value records an error naming the file, the line and the full key path
// (`node.toml:12: key 'cameras[1].fps': must be in [1, 240], got 500`) and the getter
// returns the fallback (Get) or a value-initialized T (Require). Finish() returns all
// recorded errors plus one per key the program never asked for
// (`node.toml:14: unknown key 'cameras[1].fsp' (did you mean 'fps'?)`). Use the values only
// after Finish() succeeded.
//
// Supported T: bool, integer types (TOML integers; range-checked against T as well),
// float/double (TOML integers or floats), std::string, Duration (strings with a unit:
// "250ms", "1.5s", "2min"; see ParseDuration). GetList<T> reads arrays of those.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::config {

/// Inclusive bounds; either may be left open: Range<int>{1, 240}, Range<double>{0.0, {}}.
template <typename T>
struct Range {
  std::optional<T> min;
  std::optional<T> max;
};

/// "250ms" -> 250'000'000 ns. A decimal number (optional sign, optional fraction), optional
/// spaces, then a unit: ns, us, ms, s, min, h. "0" alone is zero. Exact to the nanosecond
/// (no floating point); fractions finer than 1 ns and values beyond +-292 years are errors.
/// Also meant for CLI flags (--lead 250ms).
Result<Duration> ParseDuration(std::string_view text);
/// Inverse of ParseDuration for messages and written configs: the largest unit that
/// represents d exactly ("250ms", "1500us", "2min", "0s").
std::string FormatDurationForConfig(Duration d);
/// Reads a TOML file's text and checks it is valid UTF-8 (toml11 3.7 reads past its buffer
/// on invalid UTF-8 in a literal string), for readers that hand it to toml11 themselves:
/// `toml::parse(std::istringstream(*text), path)`. Errors name the file (and line).
Result<std::string> ReadTomlText(const std::string& path);

namespace detail {
struct State;
struct Slot;
}  // namespace detail

/// A view of one TOML table (the root, a sub-table, or one element of an array of tables).
/// Cheap to copy; views share the reader's error list and the record of keys asked for.
class ConfigTable {
 public:
  /// Optional key: the fallback when absent (no error). Dotted keys walk sub-tables.
  template <typename T>
  T Get(std::string_view key, T fallback, const Range<T>& range = {}) {
    std::optional<T> value = Fetch<T>(key, range, false);
    return value ? std::move(*value) : std::move(fallback);
  }
  /// Required key: records "missing required key" when absent.
  template <typename T>
  T Require(std::string_view key, const Range<T>& range = {}) {
    std::optional<T> value = Fetch<T>(key, range, true);
    return value ? std::move(*value) : T{};
  }
  /// nullopt when absent or invalid (invalid records an error).
  template <typename T>
  std::optional<T> GetOptional(std::string_view key, const Range<T>& range = {}) {
    return Fetch<T>(key, range, false);
  }

  /// A TOML array of T; `range` applies to every element.
  template <typename T>
  std::vector<T> GetList(std::string_view key, std::vector<T> fallback, const Range<T>& range = {}) {
    std::optional<std::vector<T>> value = FetchList<T>(key, range, false);
    return value ? std::move(*value) : std::move(fallback);
  }
  template <typename T>
  std::vector<T> RequireList(std::string_view key, const Range<T>& range = {}) {
    std::optional<std::vector<T>> value = FetchList<T>(key, range, true);
    return value ? std::move(*value) : std::vector<T>{};
  }

  /// A string from a fixed set, mapped to an enum (or any type). Errors list the choices.
  template <typename E>
  E GetEnum(std::string_view key, E fallback,
            std::initializer_list<std::pair<std::string_view, E>> choices) {
    std::optional<E> value = FetchEnum(key, choices, false);
    return value ? *value : fallback;
  }
  template <typename E>
  E RequireEnum(std::string_view key, std::initializer_list<std::pair<std::string_view, E>> choices) {
    std::optional<E> value = FetchEnum(key, choices, true);
    return value ? *value : E{};
  }

  /// A sub-table. Absent: an empty view (present() false) whose getters return fallbacks.
  ConfigTable Table(std::string_view key);
  /// A sub-table that must exist.
  ConfigTable RequireTable(std::string_view key);
  /// An array of tables ([[cameras]]); absent: empty. Element paths are "cameras[0]", ...
  std::vector<ConfigTable> Tables(std::string_view key);
  /// A table of free-form scalar values as strings (backend-specific device options,
  /// validated later by their owner): {packet_size = 1400} -> {"packet_size": "1400"}.
  std::map<std::string, std::string> GetStringMap(std::string_view key);

  bool present() const { return node_ != nullptr; }
  bool Has(std::string_view key) const;
  /// Keys of this table, sorted by name (the reader does not keep file order).
  std::vector<std::string> Keys() const;
  /// Full key path of `key` in this table, e.g. "cameras[1].fps".
  std::string PathOf(std::string_view key) const;
  /// Records an error about `key` (for cross-field checks), with the file and the line of
  /// the key (or of this table when the key is absent).
  void Fail(std::string_view key, std::string_view message);

 protected:
  ConfigTable(std::shared_ptr<detail::State> state, const void* node, std::string path)
      : state_(std::move(state)), node_(node), path_(std::move(path)) {}

  std::shared_ptr<detail::State> state_;

 private:
  // Looks `key` up (marking it as asked for); records an error for a missing required key
  // or a non-table on the way. Slot::node is null when absent.
  detail::Slot Find(std::string_view key, bool required);
  std::optional<bool> AsBool(const detail::Slot& slot);
  std::optional<std::int64_t> AsInt(const detail::Slot& slot, std::int64_t min, std::int64_t max);
  std::optional<double> AsDouble(const detail::Slot& slot, const Range<double>& range);
  std::optional<std::string> AsString(const detail::Slot& slot);
  std::optional<Duration> AsDuration(const detail::Slot& slot, const Range<Duration>& range);
  std::optional<std::size_t> AsChoice(const detail::Slot& slot, const std::vector<std::string_view>& names);
  std::optional<std::vector<detail::Slot>> Elements(const detail::Slot& slot);

  template <typename T>
  std::optional<T> Convert(const detail::Slot& slot, const Range<T>& range);
  template <typename T>
  std::optional<T> Fetch(std::string_view key, const Range<T>& range, bool required);
  template <typename T>
  std::optional<std::vector<T>> FetchList(std::string_view key, const Range<T>& range, bool required);
  template <typename E>
  std::optional<E> FetchEnum(std::string_view key,
                             std::initializer_list<std::pair<std::string_view, E>> choices, bool required);

  const void* node_ = nullptr;  // the toml11 table, or null when absent
  std::string path_;            // "" for the root
};

/// Owns the parsed document; is the root table. Move-only.
class ConfigReader : public ConfigTable {
 public:
  /// Parse errors name the file and the line: "node.toml:3: TOML syntax error: ...".
  static Result<ConfigReader> FromFile(const std::string& path);
  static Result<ConfigReader> FromString(std::string_view text, const std::string& source_name);

  ConfigReader(ConfigReader&&) = default;
  ConfigReader& operator=(ConfigReader&&) = default;
  ConfigReader(const ConfigReader&) = delete;
  ConfigReader& operator=(const ConfigReader&) = delete;
  ~ConfigReader();

  /// All errors so far (no unknown-key check); for early exits.
  bool ok() const;
  /// Checks for unknown keys and returns every error, one per line, sorted by line.
  Status Finish();
  const std::string& source_name() const;

 private:
  explicit ConfigReader(std::shared_ptr<detail::State> state, const void* root);
};

// ---- implementation of the templates ----------------------------------------------------

namespace detail {
struct Slot {
  const void* node = nullptr;  // toml11 value, null when absent
  std::string path;            // full key path
};
template <typename T>
struct IsDuration : std::false_type {};
template <>
struct IsDuration<Duration> : std::true_type {};
}  // namespace detail

template <typename T>
std::optional<T> ConfigTable::Convert(const detail::Slot& slot, const Range<T>& range) {
  if constexpr (std::is_same_v<T, bool>) {
    return AsBool(slot);
  } else if constexpr (std::is_integral_v<T>) {
    using Limits = std::numeric_limits<T>;
    constexpr std::int64_t kLow = std::is_signed_v<T> ? static_cast<std::int64_t>(Limits::lowest()) : 0;
    constexpr std::int64_t kHigh = static_cast<std::uint64_t>(Limits::max()) >
                                           static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())
                                       ? std::numeric_limits<std::int64_t>::max()
                                       : static_cast<std::int64_t>(Limits::max());
    const std::int64_t low = range.min ? std::max<std::int64_t>(kLow, static_cast<std::int64_t>(*range.min)) : kLow;
    const std::int64_t high = range.max ? std::min<std::int64_t>(kHigh, static_cast<std::int64_t>(*range.max)) : kHigh;
    auto value = AsInt(slot, low, high);
    if (!value) return std::nullopt;
    return static_cast<T>(*value);
  } else if constexpr (std::is_floating_point_v<T>) {
    Range<double> r;
    if (range.min) r.min = static_cast<double>(*range.min);
    if (range.max) r.max = static_cast<double>(*range.max);
    auto value = AsDouble(slot, r);
    if (!value) return std::nullopt;
    return static_cast<T>(*value);
  } else if constexpr (std::is_same_v<T, std::string>) {
    return AsString(slot);
  } else if constexpr (detail::IsDuration<T>::value) {
    return AsDuration(slot, range);
  } else {
    static_assert(sizeof(T) == 0, "ConfigTable: unsupported value type");
  }
}

template <typename T>
std::optional<T> ConfigTable::Fetch(std::string_view key, const Range<T>& range, bool required) {
  const detail::Slot slot = Find(key, required);
  if (slot.node == nullptr) return std::nullopt;
  return Convert<T>(slot, range);
}

template <typename T>
std::optional<std::vector<T>> ConfigTable::FetchList(std::string_view key, const Range<T>& range,
                                                     bool required) {
  const detail::Slot slot = Find(key, required);
  if (slot.node == nullptr) return std::nullopt;
  auto elements = Elements(slot);
  if (!elements) return std::nullopt;
  std::vector<T> out;
  bool all_ok = true;
  for (const detail::Slot& element : *elements) {
    auto value = Convert<T>(element, range);
    if (value) {
      out.push_back(std::move(*value));
    } else {
      all_ok = false;
    }
  }
  if (!all_ok) return std::nullopt;
  return out;
}

template <typename E>
std::optional<E> ConfigTable::FetchEnum(std::string_view key,
                                        std::initializer_list<std::pair<std::string_view, E>> choices,
                                        bool required) {
  const detail::Slot slot = Find(key, required);
  if (slot.node == nullptr) return std::nullopt;
  std::vector<std::string_view> names;
  for (const auto& choice : choices) names.push_back(choice.first);
  auto index = AsChoice(slot, names);
  if (!index) return std::nullopt;
  return (choices.begin() + *index)->second;
}

}  // namespace swimcap::config
