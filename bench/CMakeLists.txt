# bench: see docs/ and DESIGN.md. Targets are added by the issues that build this module.
if(TARGET swimcap_sim)
  swimcap_add_executable(bench_sim_render SOURCES bench_sim_render.cpp LIBS swimcap::sim)
endif()
# h5-net: start skew, clock estimation error, control-plane cost (bench_sync.cpp).
if(TARGET swimcap_server_clock)
  swimcap_add_executable(bench_sync SOURCES bench_sync.cpp
    LIBS swimcap::server_clock swimcap::clocksync swimcap::proto)
  set_target_properties(bench_sync PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
# h4a-capture: recording throughput vs dd, CPU per stream, streams without drops.
if(TARGET swimcap_capture_recording)
  swimcap_add_executable(bench_recording SOURCES bench_recording.cpp
    LIBS swimcap::capture_recording swimcap::capture_backends fmt::fmt)
  set_target_properties(bench_recording PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
# h7b-segment: segmentation frames/s vs OpenCV MOG2 defaults.
if(TARGET swimcap_sim AND TARGET swimcap_process_segment)
  swimcap_add_executable(bench_segment SOURCES bench_segment.cpp LIBS swimcap::process_segment swimcap::sim)
  set_target_properties(bench_segment PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
# h7b-segment: Bobber (bwdif send_field) vs the ffmpeg command line, fields/s.
if(TARGET swimcap_process_deinterlace)
  swimcap_add_executable(bench_deinterlace SOURCES bench_deinterlace.cpp
    LIBS swimcap::process_deinterlace opencv_videoio opencv_imgproc)
  set_target_properties(bench_deinterlace PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
# h8-hull: carving speed vs the straightforward carver, meshing time, table memory.
if(TARGET swimcap_process_hull AND TARGET swimcap_sim)
  swimcap_add_executable(bench_hull SOURCES bench_hull.cpp ${PROJECT_SOURCE_DIR}/processing/hull/hull_test_scenes.cpp
    LIBS swimcap::process_hull swimcap::sim opencv_imgcodecs opencv_imgproc)
  set_target_properties(bench_hull PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
# h9-track: articulated ICP frames/s (swim chain, full body; 1 and 2 threads) with accuracy.
if(TARGET swimcap_process_track)
  swimcap_add_executable(bench_track SOURCES bench_track.cpp LIBS swimcap::process_track)
  set_target_properties(bench_track PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
# h-run: swimcap-process run on a 6-camera sim take, per second of take and per stage (goal <= 3x).
if(TARGET swimcap_process_pipeline)
  swimcap_add_executable(bench_pipeline SOURCES bench_pipeline.cpp LIBS swimcap::process_pipeline swimcap::process_deinterlace opencv_core)
  target_compile_definitions(bench_pipeline PRIVATE SWIMCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(bench_pipeline PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
