# processing/timing: frame sets (nearest field per camera), clock refit, delay refinement
# and the `swimcap-process timing` CLI.
swimcap_add_library(process_timing
  SOURCES frame_sets.cpp take_timelines.cpp timing_stage.cpp timing_commands.cpp
  PUBLIC_LIBS swimcap::common swimcap::clock swimcap::process_io swimcap::capture_sidecar CLI11::CLI11
  PRIVATE_LIBS fmt::fmt)

swimcap_add_test(processing/timing_frame_sets SOURCES frame_sets_test.cpp LIBS swimcap::process_timing
  LABELS parser)
