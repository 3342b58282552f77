// The command line of a networked capture node: parses the flags (node id, server, key,
// sim cameras, injected clock for tests), runs a NodeSession until SIGINT/SIGTERM.
// Used by swimcap-client-session and by `swimcap-client session` (client/main.cpp).
#pragma once

namespace swimcap::session {

/// argv[0] is the command name. Returns the process exit code (2 = bad flags).
int RunSessionCommand(int argc, char** argv);

}  // namespace swimcap::session
