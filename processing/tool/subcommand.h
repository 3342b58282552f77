// The subcommand table of swimcap-process (COLMAP exe/colmap.cc style): one entry per
// stage. Each stage library exposes `void Register<Stage>Commands(CLI::App& app)` which
// adds its CLI11 subcommand(s), maps the flags onto the stage's Options struct and sets a
// callback that runs it. Stages throw on bad input (file and field named); main() turns
// exceptions into a one-line error and exit code 1.
#pragma once

#include <CLI/CLI.hpp>

namespace swimcap::processing {

struct SubcommandEntry {
  const char* name;                  ///< for docs and `swimcap-process --help`
  void (*register_commands)(CLI::App& app);
};

}  // namespace swimcap::processing
