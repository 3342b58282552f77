// One log category per backend (STYLE.md habit 14): "capture.aravis", "capture.v4l2", ...
// on the shared sinks and levels of common/log.h ("capture=debug" applies to all of them).
#pragma once

#include <memory>
#include <string>

#include "common/log.h"

namespace swimcap::capture::backends {

/// Callers keep the result in a function-local static.
inline std::shared_ptr<spdlog::logger> MakeBackendLogger(const std::string& category) {
  return ::swimcap::log::Get(category);
}

}  // namespace swimcap::capture::backends
