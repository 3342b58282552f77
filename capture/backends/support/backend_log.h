// One log category per backend (STYLE.md habit 14): "capture.aravis", "capture.v4l2", ...
#pragma once

#include <memory>
#include <string>

#include <spdlog/spdlog.h>

namespace swimcap::capture::backends {

/// A logger named `category` sharing the default logger's sinks. Not registered globally,
/// so creating it from several threads or twice is harmless; callers keep it in a
/// function-local static.
inline std::shared_ptr<spdlog::logger> MakeBackendLogger(const std::string& category) {
  return spdlog::default_logger()->clone(category);
}

}  // namespace swimcap::capture::backends
