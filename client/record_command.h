// `swimcap-client record`: a standalone take (no server): records every configured camera
// for N seconds into <output_root>/<take>/<node>/, with session time = this host's
// CLOCK_MONOTONIC (identity mapping, recorded in the manifest). `--list` shows devices.
#pragma once

#include <iosfwd>
#include <string>

#include "client/node_config.h"

namespace swimcap::client {

struct RecordOptions {
  std::string config_path;
  std::string take;
  double seconds = 0;  ///< > 0
  bool list = false;
};

/// Exit code: 0 every camera recorded cleanly; 1 a camera failed or reported an error
/// (what was recorded is kept); 2 bad config/arguments or the take could not start.
int RunRecord(const RecordOptions& options, std::ostream& out, std::ostream& err);

}  // namespace swimcap::client
