// Logging: one spdlog logger per module category, all writing to one shared sink set
// (stderr, coloured when it is a terminal; optionally a file). STYLE.md habit 14.
//
//   auto log = swimcap::log::Get("capture");
//   log->info("camera {} opened: {}", id, format.ToString());
//
// Categories: common, proto, capture, client, server, processing, sim. A category may have
// sub-categories after a dot ("capture.aravis"); a level set for "capture" applies to them
// unless they have their own. Levels come from a spec string, the same in configs and on
// the command line: "info,capture=debug,server=warn" (a bare level sets the default).
//
// A log call never throws: formatting and sink errors are caught and reported on stderr
// (at most once a second). Loggers are thread-safe; Get() may be called from any thread and
// the returned pointer kept for the life of the process.
#pragma once

#include <map>
#include <optional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <spdlog/spdlog.h>

#include "common/result.h"

namespace swimcap::log {

/// The module categories ("common", "proto", ...), in layer order.
const std::vector<std::string>& Categories();

/// The logger of a category (created on first use with the shared sinks and the current
/// levels). Names outside Categories() are allowed but should be sub-categories.
std::shared_ptr<spdlog::logger> Get(std::string_view category);

/// A parsed level spec.
struct LevelSpec {
  std::optional<spdlog::level::level_enum> default_level;      ///< bare level, if given
  std::map<std::string, spdlog::level::level_enum> categories;  ///< category=level entries
};

/// Parses "info,capture=debug". Levels: trace, debug, info, warn (warning), error,
/// critical, off. Category names must start with a known category. Later entries win.
/// Errors name the bad entry: "log level spec 'info,captur=debug': unknown category 'captur'
/// (did you mean 'capture'?)".
Result<LevelSpec> ParseLevelSpec(std::string_view spec);

/// Replaces the current levels with the spec's (categories not named fall back to the
/// default level, which is "info" unless the spec gives one) and applies them to every
/// existing and future logger.
Status SetLevels(std::string_view spec);
void SetLevels(const LevelSpec& spec);
/// The level currently in force for a category.
spdlog::level::level_enum LevelOf(std::string_view category);

/// Also writes every message to `path` (appending; missing parent directories are
/// created). Errors name the file.
Status AddFileSink(const std::string& path);
/// Adds / removes a sink shared by all categories (tests, the server's session log).
void AddSink(spdlog::sink_ptr sink);
void RemoveSink(const spdlog::sink_ptr& sink);
/// Flushes every sink (before exit, after a take).
void Flush();

}  // namespace swimcap::log
