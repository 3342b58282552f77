// swimcap-client: the capture node. Subcommands:
//   record   standalone take from the node config (no server)            client/record_command.h
//   session  join a swimcap-server session (h5-net)                      client/session/session_command.h
#include <iostream>
#include <string_view>

#include <CLI/CLI.hpp>

#include "client/record_command.h"
#include "client/session/session_command.h"  // h5-net: `swimcap-client session`
#include "common/preflight/check_command.h"  // h11-deploy: `swimcap-client --check`

int main(int argc, char** argv) {
  // h5-net: the networked node has its own flag set; hand it the rest of the command line.
  if (argc > 1 && std::string_view(argv[1]) == "session") {
    return swimcap::session::RunSessionCommand(argc - 1, argv + 1);
  }
  // h11-deploy: machine preflight (cameras, rmem_max, disk, clock, server); flags: --check --help.
  if (argc > 1 && std::string_view(argv[1]) == "--check") {
    return swimcap::preflight::RunCheckCommand(argc - 1, argv + 1, std::cout, std::cerr);
  }
  CLI::App app{"swimcap-client: capture node (cameras -> timestamped recordings)"};
  app.require_subcommand(1);

  swimcap::client::RecordOptions record;
  CLI::App* rec = app.add_subcommand("record", "Record a standalone take from every configured camera");
  rec->add_option("--config", record.config_path, "Node config (TOML), see deploy/config/node.example.toml")
      ->required();
  rec->add_option("--take", record.take, "Take name (folder under output_root)");
  rec->add_option("--seconds", record.seconds, "Take length in seconds");
  rec->add_flag("--list", record.list, "List the devices every backend sees, and exit");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (rec->parsed()) return swimcap::client::RunRecord(record, std::cout, std::cerr);
  return 2;
}
