# tests/fuzz/: libFuzzer targets of parsers whose readers live in libraries the fuzz preset
# (SWIMCAP_FUZZ_ONLY) does not build. Each target compiles just the sources its reader
# needs, from their modules, into the fuzzer (those modules' CMakeLists.txt stay as they
# are). Seeds: tests/fuzz/corpus/<name>/; run with tests/run_fuzzers.sh (make fuzz,
# make check-fuzz). docs/security.md lists every parser and its target.
set(src ${PROJECT_SOURCE_DIR})

# node.toml (client/node_config.cpp): CheckFolderName is in take_recorder.cpp, which needs
# the rest of capture/recording (FFmpeg) to link.
swimcap_add_fuzzer(node_config
  SOURCES node_config_fuzzer.cpp ${src}/client/node_config.cpp ${src}/capture/camera.cpp
          ${src}/capture/recording/clock_mapping.cpp ${src}/capture/recording/media_writer.cpp
          ${src}/capture/recording/camera_recorder.cpp ${src}/capture/recording/disk_space.cpp
          ${src}/capture/recording/take_recorder.cpp ${src}/capture/recording/take_reader.cpp
  LIBS swimcap::common swimcap::clock swimcap::capture_sidecar PkgConfig::LIBAV spdlog::spdlog)

# The node's clock-sync client (its clock_samples.csv reader and writer) and what the
# server daemon needs around LoadServerConfig.
set(rel_clocksync_sources ${src}/client/clocksync/local_clock.cpp ${src}/client/clocksync/udp_socket.cpp
    ${src}/client/clocksync/clock_sync_client.cpp)

# server.toml (server/session_server.cpp LoadServerConfig).
swimcap_add_fuzzer(server_config
  SOURCES server_config_fuzzer.cpp ${src}/server/session_server.cpp ${src}/server/control_channel.cpp
          ${src}/server/take_state.cpp ${src}/server/node_registry.cpp ${src}/server/clock_responder.cpp
          ${src}/capture/camera.cpp ${rel_clocksync_sources}
  LIBS swimcap::proto swimcap::clock nlohmann_json::nlohmann_json OpenSSL::Crypto Boost::boost
       toml11::toml11 fmt::fmt Threads::Threads)

# clock_samples.csv: the node's reader/writer and the processor's reader (frame_sets.cpp).
swimcap_add_fuzzer(clock_samples
  SOURCES clock_samples_fuzzer.cpp ${rel_clocksync_sources} ${src}/processing/timing/frame_sets.cpp
  LIBS swimcap::proto swimcap::clock swimcap::process_io swimcap::capture_sidecar fmt::fmt Threads::Threads)

# .trc (processing/kinematics/kinematics.cpp ParseTrc / EncodeTrc).
swimcap_add_fuzzer(trc
  SOURCES trc_fuzzer.cpp ${src}/processing/kinematics/kinematics.cpp
  LIBS swimcap::body swimcap::process_io Eigen3::Eigen fmt::fmt)

# The co-registration stage's marker map (TOML) and COREG.json
# (processing/kinematics/coregistration_files.cpp; CSV marker maps go through
# coregistration.cpp ReadFrameDefinitions, linked here too).
swimcap_add_fuzzer(coregistration
  SOURCES coregistration_fuzzer.cpp ${src}/processing/kinematics/coregistration_files.cpp
          ${src}/processing/kinematics/coregistration.cpp ${src}/processing/kinematics/kinematics.cpp
  LIBS swimcap::common swimcap::body swimcap::process_io nlohmann_json::nlohmann_json Eigen3::Eigen fmt::fmt)
# Calibration control points and observations (processing/calib/control_points.cpp).
swimcap_add_fuzzer(control_points
  SOURCES control_points_fuzzer.cpp ${src}/processing/calib/control_points.cpp
  LIBS swimcap::common swimcap::process_io Eigen3::Eigen fmt::fmt)

# The other modules' sources above are compiled here with clang only to link the readers;
# their own builds (GCC, -Werror) judge their warnings. A clang-only warning in a file
# someone is editing must not stop the fuzz build.
get_property(rel_targets DIRECTORY PROPERTY BUILDSYSTEM_TARGETS)
foreach(t ${rel_targets})
  get_target_property(rel_sources ${t} SOURCES)
  foreach(f ${rel_sources})
    if(IS_ABSOLUTE "${f}")
      set_source_files_properties(${f} TARGET_DIRECTORY ${t} PROPERTIES COMPILE_OPTIONS -Wno-error)
    endif()
  endforeach()
endforeach()

