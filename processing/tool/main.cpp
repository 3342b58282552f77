// swimcap-process: the offline processor. One binary, a subcommand per stage.
#include <cstdio>
#include <exception>
#include <span>

#include <CLI/CLI.hpp>

#include "processing/tool/commands.h"
#include "processing/tool/subcommand.h"

int main(int argc, char** argv) {
  CLI::App app{"swimcap-process: turn a synchronized take into calibrated, time-aligned "
               "silhouettes, visual hulls and joint kinematics"};
  app.require_subcommand(1);
  for (const auto& entry : swimcap::processing::kSubcommands) entry.register_commands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swimcap-process: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
