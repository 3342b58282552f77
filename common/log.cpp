#include "common/log.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>

#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/dist_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>

namespace swimcap::log {
namespace {

// "2026-12-14 20:27:37.123 capture warn: message" in UTC, the time base of log files.
constexpr const char* kPattern = "%Y-%m-%d %H:%M:%S.%e %n %^%l%$: %v";

struct Registry {
  std::mutex mutex;
  std::map<std::string, std::shared_ptr<spdlog::logger>, std::less<>> loggers;
  LevelSpec spec;
  std::shared_ptr<spdlog::sinks::dist_sink_mt> sinks;

  Registry() : sinks(std::make_shared<spdlog::sinks::dist_sink_mt>()) {
    // The colour sink colours only when stderr is a terminal (color_mode::automatic).
    auto console = std::make_shared<spdlog::sinks::stderr_color_sink_mt>(spdlog::color_mode::automatic);
    sinks->add_sink(console);
    sinks->set_formatter(std::make_unique<spdlog::pattern_formatter>(kPattern, spdlog::pattern_time_type::utc));
  }

  // Most specific entry wins: "capture.aravis", then "capture", then the default.
  spdlog::level::level_enum LevelFor(std::string_view name) const {
    std::string key(name);
    for (;;) {
      if (const auto it = spec.categories.find(key); it != spec.categories.end()) return it->second;
      const std::size_t dot = key.rfind('.');
      if (dot == std::string::npos) break;
      key.resize(dot);
    }
    return spec.default_level.value_or(spdlog::level::info);
  }
};

Registry& TheRegistry() {
  static Registry* registry = new Registry();  // never destroyed: loggers outlive statics
  return *registry;
}

void ReportLogError(const std::string& message) {
  // Called by spdlog inside a catch; must not throw itself. Rate-limited so a broken sink
  // cannot flood stderr.
  static std::atomic<std::int64_t> last_report_ns{0};
  const std::int64_t now = std::chrono::steady_clock::now().time_since_epoch().count();
  std::int64_t last = last_report_ns.load();
  if (now - last < 1000000000 || !last_report_ns.compare_exchange_strong(last, now)) return;
  std::fprintf(stderr, "swimcap log error: %s\n", message.c_str());
}

std::optional<spdlog::level::level_enum> ParseLevel(std::string_view name) {
  static const std::pair<std::string_view, spdlog::level::level_enum> kLevels[] = {
      {"trace", spdlog::level::trace}, {"debug", spdlog::level::debug},
      {"info", spdlog::level::info},   {"warn", spdlog::level::warn},
      {"warning", spdlog::level::warn}, {"error", spdlog::level::err},
      {"critical", spdlog::level::critical}, {"off", spdlog::level::off}};
  for (const auto& [level_name, level] : kLevels) {
    if (name == level_name) return level;
  }
  return std::nullopt;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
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

}  // namespace

const std::vector<std::string>& Categories() {
  static const std::vector<std::string> kCategories = {"common", "proto",      "capture", "client",
                                                       "server", "processing", "sim"};
  return kCategories;
}

std::shared_ptr<spdlog::logger> Get(std::string_view category) {
  Registry& r = TheRegistry();
  std::lock_guard lock(r.mutex);
  if (const auto it = r.loggers.find(category); it != r.loggers.end()) return it->second;
  auto logger = std::make_shared<spdlog::logger>(std::string(category), r.sinks);
  logger->set_level(r.LevelFor(category));
  logger->flush_on(spdlog::level::warn);
  logger->set_error_handler(ReportLogError);
  r.loggers.emplace(std::string(category), logger);
  return logger;
}

Result<LevelSpec> ParseLevelSpec(std::string_view spec) {
  LevelSpec out;
  const auto fail = [&](const std::string& why) {
    return MakeError(ErrorCode::kInvalidArgument, "log level spec '{}': {}", spec, why);
  };
  std::size_t begin = 0;
  while (begin <= spec.size()) {
    std::size_t end = spec.find(',', begin);
    if (end == std::string_view::npos) end = spec.size();
    const std::string_view entry = Trim(spec.substr(begin, end - begin));
    begin = end + 1;
    if (entry.empty()) {
      if (Trim(spec).empty()) break;  // "" is an empty spec: defaults only
      return fail("empty entry");
    }
    const std::size_t equals = entry.find('=');
    const std::string_view level_name = Trim(equals == std::string_view::npos ? entry : entry.substr(equals + 1));
    const auto level = ParseLevel(level_name);
    if (!level)
      return fail(fmt::format("unknown level '{}' (use trace, debug, info, warn, error, critical, off)", level_name));
    if (equals == std::string_view::npos) {
      out.default_level = *level;
      continue;
    }
    const std::string_view category = Trim(entry.substr(0, equals));
    if (category.empty()) return fail(fmt::format("entry '{}' has no category before '='", entry));
    const std::string_view top = category.substr(0, category.find('.'));
    const auto& known = Categories();
    if (std::find(known.begin(), known.end(), top) == known.end()) {
      std::string message = fmt::format("unknown category '{}'", category);
      std::string best;
      std::size_t best_distance = 3;
      for (const std::string& k : known) {
        const std::size_t d = EditDistance(top, k);
        if (d < best_distance) {
          best_distance = d;
          best = k;
        }
      }
      if (!best.empty()) message += fmt::format(" (did you mean '{}'?)", best);
      else message += " (known: common, proto, capture, client, server, processing, sim)";
      return fail(message);
    }
    if (category.back() == '.' || category.find("..") != std::string_view::npos)
      return fail(fmt::format("malformed category '{}'", category));
    out.categories[std::string(category)] = *level;
  }
  return out;
}

void SetLevels(const LevelSpec& spec) {
  Registry& r = TheRegistry();
  std::lock_guard lock(r.mutex);
  r.spec = spec;
  for (const auto& [name, logger] : r.loggers) logger->set_level(r.LevelFor(name));
}

Status SetLevels(std::string_view spec) {
  SWIMCAP_ASSIGN_OR_RETURN(const LevelSpec parsed, ParseLevelSpec(spec));
  SetLevels(parsed);
  return OkStatus();
}

spdlog::level::level_enum LevelOf(std::string_view category) {
  Registry& r = TheRegistry();
  std::lock_guard lock(r.mutex);
  return r.LevelFor(category);
}

Status AddFileSink(const std::string& path) {
  try {
    auto sink = std::make_shared<spdlog::sinks::basic_file_sink_mt>(path, /*truncate=*/false);
    sink->set_formatter(std::make_unique<spdlog::pattern_formatter>(kPattern, spdlog::pattern_time_type::utc));
    TheRegistry().sinks->add_sink(std::move(sink));
    return OkStatus();
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kIo, "{}: cannot open log file: {}", path, e.what());
  }
}

void AddSink(spdlog::sink_ptr sink) {
  sink->set_formatter(std::make_unique<spdlog::pattern_formatter>(kPattern, spdlog::pattern_time_type::utc));
  TheRegistry().sinks->add_sink(std::move(sink));
}

void RemoveSink(const spdlog::sink_ptr& sink) { TheRegistry().sinks->remove_sink(sink); }

void Flush() {
  try {
    TheRegistry().sinks->flush();
  } catch (const std::exception& e) {
    ReportLogError(std::string("flush: ") + e.what());
  }
}

}  // namespace swimcap::log
