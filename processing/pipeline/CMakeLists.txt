# processing/pipeline: `swimcap-process run` (every stage over a take folder, with stage
# records and skipping of unchanged stages), `merge` (parts of a split run) and `report`
# (self-contained HTML + PNG plots via gnuplot + CSV tables).
#
# The config mapping and the pieces without stage dependencies (records, progress, HTML)
# are small libraries of their own: quick to test, and the config is fuzzable.
swimcap_add_library(process_pipeline_config
  SOURCES pipeline_options.cpp
  PUBLIC_LIBS swimcap::common swimcap::process_io)

swimcap_add_library(process_pipeline_core
  SOURCES stage_record.cpp progress_reporter.cpp captured_log.cpp report_html.cpp
  PUBLIC_LIBS swimcap::common swimcap::process_io nlohmann_json::nlohmann_json
  PRIVATE_LIBS OpenSSL::Crypto fmt::fmt Threads::Threads)
target_compile_definitions(swimcap_process_pipeline_core PRIVATE SWIMCAP_VERSION="${PROJECT_VERSION}")

swimcap_add_fuzzer(pipeline_config SOURCES pipeline_config_fuzzer.cpp
  LIBS swimcap::process_pipeline_config swimcap::process_pipeline_core)
if(SWIMCAP_FUZZ_ONLY)
  return()  # the fuzz preset builds only the small libraries above
endif()

swimcap_add_library(process_pipeline
  SOURCES pipeline.cpp take_layout.cpp timing_step.cpp truth_step.cpp fields_step.cpp
    segment_step.cpp hull_step.cpp track_step.cpp evaluate_step.cpp report_step.cpp merge.cpp pipeline_commands.cpp
  PUBLIC_LIBS swimcap::process_pipeline_config swimcap::process_pipeline_core swimcap::process_timing CLI11::CLI11
  PRIVATE_LIBS swimcap::process_deinterlace swimcap::process_segment swimcap::process_hull
    swimcap::process_track swimcap::process_kinematics swimcap::capture_recording swimcap::sim swimcap::body
    opencv_imgcodecs opencv_imgproc opencv_videoio fmt::fmt Threads::Threads)

swimcap_add_test(processing/pipeline_unit SOURCES pipeline_test.cpp
  LIBS swimcap::process_pipeline_core swimcap::process_pipeline_config LABELS parser threads TIMEOUT 60)

# The stage steps' option mapping (pipeline.toml -> the stage APIs) and output rewrites.
swimcap_add_test(processing/pipeline_stage_options SOURCES stage_options_test.cpp
  LIBS swimcap::process_pipeline swimcap::process_hull swimcap::process_segment swimcap::process_deinterlace
    LABELS parser TIMEOUT 60)
