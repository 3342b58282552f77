# processing/hull: visual hull carving (lookup tables, hierarchical blocks, threads),
# marching-cubes surfaces, phantom-volume report and the `swimcap-process hull` CLI.
swimcap_add_library(process_hull
  SOURCES carver.cpp surface.cpp phantom.cpp hull_stage.cpp hull_commands.cpp
  PUBLIC_LIBS swimcap::common swimcap::body swimcap::process_io Eigen3::Eigen opencv_core
  PRIVATE_LIBS opencv_imgproc opencv_imgcodecs fmt::fmt Threads::Threads CLI11::CLI11)

if(TARGET swimcap_sim)
  swimcap_add_test(processing/hull_carver SOURCES carver_test.cpp hull_test_scenes.cpp
    LIBS swimcap::process_hull swimcap::sim LABELS threads TIMEOUT 120)
endif()
if(TARGET swimcap_sim)
  swimcap_add_test(processing/hull_surface SOURCES surface_test.cpp hull_test_scenes.cpp
    LIBS swimcap::process_hull swimcap::sim TIMEOUT 120)
endif()
if(TARGET swimcap_sim)
  swimcap_add_test(processing/hull_surface_parallel SOURCES surface_parallel_test.cpp hull_test_scenes.cpp
    LIBS swimcap::process_hull swimcap::sim LABELS threads TIMEOUT 120)
endif()
if(TARGET swimcap_sim)
  # Not labelled threads: under TSan, OpenCV's imgcodecs reports a lock-order inversion
  # inside libgdal's own mutexes (main thread only; clean with deadlock:libgdal.so). The
  # carver's and the mesher's threads are covered by hull_carver and hull_surface_parallel.
  swimcap_add_test(processing/hull_stage SOURCES hull_stage_test.cpp hull_test_scenes.cpp
    LIBS swimcap::process_hull swimcap::sim fmt::fmt opencv_imgcodecs LABELS parser TIMEOUT 120)
endif()
if(TARGET swimcap-sim)
  swimcap_add_script_test(processing/hull_cli
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hull_cli_test.sh $<TARGET_FILE:swimcap-sim> $<TARGET_FILE:swimcap-process>
    TIMEOUT 300)
endif()
