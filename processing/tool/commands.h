// The table itself: add a line per stage library (and link it in processing/CMakeLists.txt).
#pragma once

#include <array>

#include "processing/tool/subcommand.h"

namespace swimcap::processing {

// Each Register*Commands is defined in its stage library.
void RegisterCalibCommands(CLI::App& app);
void RegisterDeinterlaceCommands(CLI::App& app);
void RegisterCompareCommands(CLI::App& app);
void RegisterHullCommands(CLI::App& app);
void RegisterKinematicsCommands(CLI::App& app);
void RegisterSegmentCommands(CLI::App& app);
void RegisterTimingCommands(CLI::App& app);
void RegisterRunCommands(CLI::App& app);     // processing/pipeline
void RegisterMergeCommands(CLI::App& app);   // processing/pipeline
void RegisterReportCommands(CLI::App& app);  // processing/pipeline
void RegisterTrackCommands(CLI::App& app);
void RegisterModelCommands(CLI::App& app);       // processing/model
void RegisterCoregisterCommands(CLI::App& app);  // processing/kinematics

inline constexpr std::array kSubcommands = {
    SubcommandEntry{"calib", &RegisterCalibCommands},
    SubcommandEntry{"deinterlace", &RegisterDeinterlaceCommands},
    SubcommandEntry{"compare", &RegisterCompareCommands},
    SubcommandEntry{"hull", &RegisterHullCommands},
    SubcommandEntry{"kinematics", &RegisterKinematicsCommands},
    SubcommandEntry{"segment", &RegisterSegmentCommands},
    SubcommandEntry{"timing", &RegisterTimingCommands},
    SubcommandEntry{"run", &RegisterRunCommands},
    SubcommandEntry{"merge", &RegisterMergeCommands},
    SubcommandEntry{"report", &RegisterReportCommands},
    SubcommandEntry{"track", &RegisterTrackCommands},
    SubcommandEntry{"model", &RegisterModelCommands},
    SubcommandEntry{"coregister", &RegisterCoregisterCommands},
};

}  // namespace swimcap::processing
