# processing/timing: frame sets (nearest field per camera), clock refit, delay refinement
# and the `swimcap-process timing` CLI.
swimcap_add_library(process_timing
  SOURCES frame_sets.cpp take_timelines.cpp take_parts.cpp timing_stage.cpp timing_commands.cpp
  PUBLIC_LIBS swimcap::common swimcap::clock swimcap::process_io swimcap::capture_sidecar CLI11::CLI11
  PRIVATE_LIBS fmt::fmt)

swimcap_add_test(processing/timing_frame_sets SOURCES frame_sets_test.cpp LIBS swimcap::process_timing
  LABELS parser)

# End to end on a real recorded take: server + two session nodes on loopback with injected
# node clocks, sim pool cameras (FFV1 and PAL DV); timing residuals vs the sim's truth,
# deinterlace vs FFmpeg's separatefields/bwdif (processing/timing/timing_session_test.sh).
if(TARGET swimcap-server AND TARGET swimcap-client)
  swimcap_add_script_test(processing/timing_session
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/timing_session_test.sh ${PROJECT_BINARY_DIR}
    LABELS net TIMEOUT 300)
endif()
