# processing/track: articulated ICP of the body model to per-frame point sets and the
# frame-to-frame tracker. nanoflann is header-only (Debian libnanoflann-dev).
swimcap_add_library(process_track
  SOURCES articulated_icp.cpp tracker.cpp track_stage.cpp track_commands.cpp
  PUBLIC_LIBS swimcap::common swimcap::body swimcap::process_io Eigen3::Eigen
  PRIVATE_LIBS Threads::Threads fmt::fmt CLI11::CLI11)

# Still labelled `slow`: under the Debug ASan preset (unoptimized Eigen) the whole test
# took 113 s CPU / 5 min 49 s wall on the shared machine (load ~12; clean), though release
# runs it in 1 s; the sanitizer presets leave it out (see CMakePresets.json).
swimcap_add_test(processing/track_icp SOURCES articulated_icp_test.cpp
  LIBS swimcap::process_track LABELS threads slow TIMEOUT 120)
swimcap_add_test(processing/track_icp_threads SOURCES articulated_icp_threads_test.cpp
  LIBS swimcap::process_track LABELS threads TIMEOUT 120)
# The basin table: 16 fits, minutes under unoptimized ASan, so labelled `slow` (the
# sanitizer presets leave it out, see CMakePresets.json).
swimcap_add_test(processing/track_icp_basin SOURCES articulated_icp_basin_test.cpp
  LIBS swimcap::process_track LABELS slow TIMEOUT 120)
swimcap_add_test(processing/track_tracker SOURCES tracker_test.cpp
  LIBS swimcap::process_track TIMEOUT 120)
# GCC 12 reports a false -Wnull-dereference inside std::vector construction once the
# threaded normal-equation lambdas are inlined (stl_construct.h); the code holds no raw
# pointers that can be null there.
set_source_files_properties(articulated_icp.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
# Stage test on sim hulls (pool6 rig, exact silhouettes, 1 cm carving; the hull test
# helpers render the silhouettes). Single-threaded; not re-run under sanitizers.
if(TARGET swimcap_sim)
  swimcap_add_test(processing/track_stage SOURCES track_stage_test.cpp ../hull/hull_test_scenes.cpp
    LIBS swimcap::process_track swimcap::process_kinematics swimcap::process_hull swimcap::sim TIMEOUT 180)
endif()
