# tests/fuzz/: libFuzzer targets of parsers whose readers live in libraries the fuzz preset
# (SWIMCAP_FUZZ_ONLY) does not build. Each target compiles just the sources its reader
# needs, from their modules, into the fuzzer (those modules' CMakeLists.txt stay as they
# are). Seeds: tests/fuzz/corpus/<name>/; run with tests/run_fuzzers.sh (make fuzz,
# make check-fuzz). docs/security.md lists every parser and its target.
set(src ${PROJECT_SOURCE_DIR})

# The node's clock-sync client (its clock_samples.csv reader and writer) and what the
# server daemon needs around LoadServerConfig.
set(rel_clocksync_sources ${src}/client/clocksync/local_clock.cpp ${src}/client/clocksync/udp_socket.cpp
    ${src}/client/clocksync/clock_sync_client.cpp)

# clock_samples.csv: the node's reader/writer and the processor's reader (frame_sets.cpp).
swimcap_add_fuzzer(clock_samples
  SOURCES clock_samples_fuzzer.cpp ${rel_clocksync_sources} ${src}/processing/timing/frame_sets.cpp
  LIBS swimcap::proto swimcap::clock swimcap::process_io swimcap::capture_sidecar fmt::fmt Threads::Threads)

# .trc (processing/kinematics/kinematics.cpp ParseTrc / EncodeTrc).
swimcap_add_fuzzer(trc
  SOURCES trc_fuzzer.cpp ${src}/processing/kinematics/kinematics.cpp
  LIBS swimcap::body swimcap::process_io Eigen3::Eigen fmt::fmt)
