# swimcap-process: one binary, a subcommand per stage (DESIGN.md, Processor).
# processing/io: helpers shared by the stages (InputError, CSV tables, progress bar).
add_subdirectory(io)

# Stages: add one line per stage. Its folder defines the library swimcap::process_<stage>
# (with Register<Stage>Commands, listed in tool/commands.h).
set(SWIMCAP_PROCESS_STAGES
  calib
)

foreach(stage IN LISTS SWIMCAP_PROCESS_STAGES)
  add_subdirectory(${stage})
  list(APPEND swimcap_process_stage_libs swimcap::process_${stage})
endforeach()

