// Console settings from the server's TOML file ([console] table, docs/console-api.md) and
// the login token: console.token, else the token saved in <state_dir>/console.token, else a
// new random one saved there (mode 0600) and printed once on stderr at first start.
#pragma once

#include <string>

#include "common/result.h"
#include "server/console/console_api.h"

namespace swimcap::console {

/// Whether the file has a [console] table with a `listen` key (the console is off otherwise).
Result<bool> ConsoleConfigured(const std::string& path);

/// Reads [console] of a TOML file into `options`: only the keys present override. Unknown
/// keys are errors naming the file and key.
Status LoadConsoleConfig(const std::string& path, ConsoleOptions& options);

/// Fills options.token when empty (see above). `printed` tells whether a new one was made.
Status ResolveConsoleToken(ConsoleOptions& options, const std::string& state_dir, bool& created);

}  // namespace swimcap::console
