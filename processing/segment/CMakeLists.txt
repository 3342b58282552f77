# processing/segment: silhouettes from a frozen background model (MOG2 + foam + bottom
# brightness rule, plain difference for IR), the take-level stage (segment_stage.h: PNG
# masks and per-picture areas) and the `swimcap-process segment` CLI.
swimcap_add_library(process_segment
  SOURCES gaussian_mixture.cpp segmenter.cpp segment_stage.cpp segment_commands.cpp
  PUBLIC_LIBS swimcap::common swimcap::process_io opencv_core opencv_video CLI11::CLI11
  PRIVATE_LIBS swimcap::process_deinterlace opencv_imgproc opencv_imgcodecs fmt::fmt)

swimcap_add_test(processing/segment_unit SOURCES segmenter_test.cpp LIBS swimcap::process_segment)
swimcap_add_test(processing/segment_stage SOURCES segment_stage_test.cpp
  LIBS swimcap::process_segment swimcap::capture_sidecar opencv_imgcodecs opencv_imgproc fmt::fmt LABELS parser)
swimcap_add_test(processing/segment_mixture SOURCES gaussian_mixture_test.cpp LIBS swimcap::process_segment opencv_video
  opencv_imgproc)
if(TARGET swimcap_sim)
  swimcap_add_test(processing/segment_sim SOURCES sim_segment_test.cpp
    LIBS swimcap::process_segment swimcap::sim opencv_imgproc opencv_imgcodecs fmt::fmt TIMEOUT 200)
endif()

# CLI end to end: ffmpeg-made empty and moving-box videos, areas checked against the box.
swimcap_add_script_test(processing/segment_cli
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/processing/segment_cli_test.sh $<TARGET_FILE:swimcap-process>
  TIMEOUT 120)
