# swimcap-process: one binary, a subcommand per stage (DESIGN.md, Processor).
# processing/io: helpers shared by the stages (InputError, CSV tables, progress bar).
add_subdirectory(io)

# Stages: add one line per stage. Its folder defines the library swimcap::process_<stage>
# (with Register<Stage>Commands, listed in tool/commands.h).
set(SWIMCAP_PROCESS_STAGES
  calib
  hull
  deinterlace
  segment
  timing
  kinematics
  track
  pipeline
  model
)

foreach(stage IN LISTS SWIMCAP_PROCESS_STAGES)
  add_subdirectory(${stage})
  list(APPEND swimcap_process_stage_libs swimcap::process_${stage})
endforeach()

swimcap_add_executable(swimcap-process
  SOURCES tool/main.cpp
  LIBS ${swimcap_process_stage_libs} CLI11::CLI11)
# GCC 12 reports a false -Wnull-dereference in CLI11's detail::split() once it is inlined
# into main(); the stage sources using CLI11 compile clean.
set_source_files_properties(tool/main.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)

# Cross-process test of the calib CLI (tests/processing/): real photos, an ffmpeg-made
# video, independently projected pool observations, Pose2Sim TOML read back by tomllib.
swimcap_add_script_test(processing/calib_cli
  COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/processing/calib_cli_test.py $<TARGET_FILE:swimcap-process>
  TIMEOUT 300)
