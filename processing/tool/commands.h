// The table itself: add a line per stage library (and link it in processing/CMakeLists.txt).
#pragma once

#include <array>

#include "processing/tool/subcommand.h"

namespace swimcap::processing {

// Each Register*Commands is defined in its stage library.
void RegisterCalibCommands(CLI::App& app);
void RegisterDeinterlaceCommands(CLI::App& app);
void RegisterHullCommands(CLI::App& app);
void RegisterSegmentCommands(CLI::App& app);
void RegisterTimingCommands(CLI::App& app);

inline constexpr std::array kSubcommands = {
    SubcommandEntry{"calib", &RegisterCalibCommands},
    SubcommandEntry{"deinterlace", &RegisterDeinterlaceCommands},
    SubcommandEntry{"hull", &RegisterHullCommands},
    SubcommandEntry{"segment", &RegisterSegmentCommands},
    SubcommandEntry{"timing", &RegisterTimingCommands},
};

}  // namespace swimcap::processing
