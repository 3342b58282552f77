// swimcap-preflight: the machine check run by the units before each start (ExecStartPre)
// and by hand on a laptop that misbehaves. See check_command.h.
#include <iostream>

#include "common/preflight/check_command.h"

int main(int argc, char** argv) { return swimcap::preflight::RunCheckCommand(argc, argv, std::cout, std::cerr); }
