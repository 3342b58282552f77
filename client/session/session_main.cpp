// swimcap-client-session: the networked node as its own binary (the same command is
// `swimcap-client session ...`); see client/session/session_command.h.
#include "client/session/session_command.h"

int main(int argc, char** argv) { return swimcap::session::RunSessionCommand(argc, argv); }
