// swimcap-client: the capture node. Subcommands:
//   record   standalone take from the node config (no server)            client/record_command.h
#include <iostream>

#include <CLI/CLI.hpp>

#include "client/record_command.h"

int main(int argc, char** argv) {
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
